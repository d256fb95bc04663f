"""`PaddedQuery`: the compiled NN-ES query equals the padded torch call bit for bit (docs/model.md 3.4)."""

import numpy as np
import pytest

from octobench.control import default_controller, default_workspace
from octobench.control.inference import (
    COMPILED_MAX_ROWS,
    MIN_QUERY_ROWS,
    PaddedQuery,
    row_stable,
)
from octobench.sim.profiles import smooth_random_activations


@pytest.fixture(scope="module")
def controller():
    return default_controller()


@pytest.fixture(scope="module")
def query(controller):
    return PaddedQuery(controller)


def _bits(a: np.ndarray) -> np.ndarray:
    return a.view(np.int64)


def _problems(rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Targets in W; starts straight, random smooth, or outside W's usual range (uniform)."""
    targets = default_workspace().sample_uniform(rng, n)
    alpha0 = smooth_random_activations(rng, n, 99)
    kind = rng.integers(0, 3, n)
    alpha0[kind == 0] = 0.0
    alpha0[kind == 2] = rng.uniform(0.0, 1.0, (int((kind == 2).sum()), 3, 99))
    return targets, alpha0


@pytest.fixture
def compiled(query):
    if not query.compiled:
        pytest.skip("the compiled route differs from torch on this CPU/BLAS, so torch answers")
    return query


@pytest.mark.parametrize("n", [*range(1, MIN_QUERY_ROWS + 5), 20, COMPILED_MAX_ROWS + 1, 100])
def test_the_compiled_route_equals_the_padded_torch_call_bit_for_bit(controller, compiled, n):
    rng = np.random.default_rng(n)
    for _ in range(max(1, 400 // n)):
        targets, alpha0 = _problems(rng, n)
        want = row_stable(controller.solve_torch, targets, alpha0)
        got = compiled.compiled_call(targets, alpha0)
        assert got.shape == want.shape == (n, 3, 99) and got.dtype == np.float64
        np.testing.assert_array_equal(_bits(got), _bits(want))


def test_chained_queries_equal_the_padded_torch_call(controller, compiled):
    """Reach after reach, each query from the previous answer (the greedy sequence's pattern)."""
    rng = np.random.default_rng(7)
    alpha = np.zeros((16, 3, 99))
    for _ in range(12):
        targets = default_workspace().sample_uniform(rng, 16)
        want = row_stable(controller.solve_torch, targets, alpha)
        np.testing.assert_array_equal(_bits(compiled.compiled_call(targets, alpha)), _bits(want))
        for k in range(16):  # one at a time too, as a lone arm asks
            np.testing.assert_array_equal(
                _bits(compiled.compiled_call(targets[k:k + 1], alpha[k:k + 1])), _bits(want[k:k + 1]))
        alpha = want


def test_every_answer_equals_torch_with_or_without_the_compiled_route(controller, query):
    rng = np.random.default_rng(3)
    targets, alpha0 = _problems(rng, 50)
    fallback = PaddedQuery(controller)
    fallback.compiled = False
    for n in (1, 5, 50):
        want = row_stable(controller.solve_torch, targets[:n], alpha0[:n])
        np.testing.assert_array_equal(_bits(query(targets[:n], alpha0[:n])), _bits(want))
        np.testing.assert_array_equal(_bits(fallback(targets[:n], alpha0[:n])), _bits(want))


def test_no_query_rows_gives_an_empty_answer(query):
    assert query(np.zeros((0, 2)), np.zeros((0, 3, 99))).shape == (0, 3, 99)
