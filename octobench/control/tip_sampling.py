"""The static tips W is mapped from (docs/model.md 2): admissible activations drawn from a mixture
of families (uniform levels, ramps, bends localised at the base / middle / tip with extension (TM)
and co-contraction (LM1 + LM2), S-bends, random piecewise-constant and random smooth profiles) that
covers the reachable set, its extremes included, solved through the static map."""

from __future__ import annotations

import numpy as np

from octobench.sim import ArmConfig, rod_parameters, static_map
from octobench.sim.profiles import smooth_random_activations

#: Activation family -> share of the samples (see :func:`sample_reachable_tips`).
FAMILY_WEIGHTS = {"uniform": 0.05, "ramp": 0.1, "local_bend": 0.2, "extended_bend": 0.25,
                  "s_bend": 0.1, "piecewise": 0.25, "smooth": 0.05}
_CHUNK = 1 << 16  # samples per independently seeded chunk: the stream does not depend on n


def _levels(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Activation levels in [0, 1] with extra weight on the extremes: 30% full, 10% off."""
    u = rng.random(shape)
    level = rng.random(shape)
    return np.where(u < 0.3, 1.0, np.where(u < 0.4, 0.0, level))


def _windows(rng: np.random.Generator, m: int, s: np.ndarray) -> np.ndarray:
    """(m, n) indicator of one window per row, at the base, in the middle or at the tip."""
    kind = rng.integers(0, 3, m)[:, None]
    a, b = rng.random((2, m, 1))
    lo = np.where(kind == 0, 0.0, np.where(kind == 1, np.minimum(a, b), a))
    hi = np.where(kind == 0, a, np.where(kind == 1, np.maximum(a, b), 1.0))
    return ((s >= lo) & (s <= hi)).astype(np.float64)


def _background(rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Uniform TM (extension) and LM co-contraction (shortening) levels, each on half the rows."""
    tm = _levels(rng, (m, 1)) * (rng.random((m, 1)) < 0.5)
    co = _levels(rng, (m, 1)) * (rng.random((m, 1)) < 0.5)
    return tm, co


def _family(name: str, rng: np.random.Generator, m: int, s: np.ndarray) -> np.ndarray:
    """(m, 3, n) activations of one family; bends are on LM1 (the y-reflection covers LM2)."""
    n = s.size
    alpha = np.zeros((m, 3, n))
    if name == "uniform":
        alpha[:] = _levels(rng, (m, 3, 1))
    elif name == "ramp":
        start, end = _levels(rng, (2, m, 3, 1))
        alpha[:] = start + (end - start) * s
    elif name in ("local_bend", "s_bend"):
        tm, co = _background(rng, m)
        if name == "s_bend":  # LM1 up to a switch point, LM2 after it (or the reverse)
            up = (s <= rng.random((m, 1))).astype(np.float64)
            up = np.where(rng.random((m, 1)) < 0.5, 1.0 - up, up)
            levels = _levels(rng, (2, m, 1))
            bend, counter = levels[0] * up, levels[1] * (1.0 - up)
        else:
            bend, counter = _levels(rng, (m, 1)) * _windows(rng, m, s), np.zeros((m, n))
        alpha[:, 0] = np.minimum(bend + co, 1.0)
        alpha[:, 1] = np.minimum(counter + co, 1.0)
        alpha[:, 2] = tm
    elif name == "extended_bend":  # the outer boundary: (nearly) full TM, LM1 bend from the base
        tm = np.where(rng.random((m, 1)) < 0.6, 1.0, rng.uniform(0.7, 1.0, (m, 1)))
        plateau, end = np.sort(rng.random((m, 2)), axis=1).T[..., None]  # LM1 a trapezoid:
        fall = np.clip((end - s) / np.maximum(end - plateau, 1e-9), 0.0, 1.0)  # a up to plateau,
        level = np.where(rng.random((m, 1)) < 0.5, 1.0, rng.random((m, 1)))  # 0 from end on
        alpha[:, 0] = level * np.where(s <= plateau, 1.0, fall)
        alpha[:, 2] = tm
    elif name == "piecewise":
        k_max = 6
        cuts = np.sort(rng.random((m, k_max - 1)), axis=1)
        n_seg = rng.integers(1, k_max + 1, (m, 1))
        cuts = np.where(np.arange(k_max - 1) < n_seg - 1, cuts, 2.0)  # unused cuts beyond the tip
        segment = (s[None, :, None] > cuts[:, None, :]).sum(axis=2)  # (m, n) segment index
        levels = _levels(rng, (m, 3, k_max))
        one_sided = rng.random((m, 1, k_max)) < 0.5  # keep only one LM per segment
        lm1_wins = rng.random((m, 1, k_max)) < 0.5
        levels[:, 0:1] *= ~one_sided | lm1_wins
        levels[:, 1:2] *= ~one_sided | ~lm1_wins
        levels[:, 2:3] *= rng.random((m, 1, 1)) < 0.5
        alpha[:] = np.take_along_axis(levels, np.broadcast_to(segment[:, None], (m, 3, n)), axis=2)
    elif name == "smooth":
        alpha[:] = smooth_random_activations(rng, m, n)
    else:
        raise ValueError(f"unknown activation family {name!r}; known: {sorted(FAMILY_WEIGHTS)}")
    return alpha


def sample_activations(config: ArmConfig, n_samples: int, rng: np.random.Generator) -> np.ndarray:
    """(n_samples, 3, N-1) admissible activations, a mixture of the :data:`FAMILY_WEIGHTS` families
    in a fixed order (shuffle before taking a subset)."""
    s = np.linspace(0.0, 1.0, config.n_voronoi)
    names = list(FAMILY_WEIGHTS)
    counts = [int(FAMILY_WEIGHTS[f] * n_samples) for f in names[:-1]]
    counts.append(n_samples - sum(counts))
    return np.concatenate([_family(f, rng, m, s) for f, m in zip(names, counts, strict=True)])


def sample_reachable_tips(config: ArmConfig | None = None, n_samples: int = 500_000,
                          seed: int = 0) -> np.ndarray:
    """(n_samples, 2) static tips in L0 of admissible activations (:func:`sample_activations`),
    every other one reflected in y. Deterministic from ``seed``; the samples come in chunks of
    65536, each from its own child of ``SeedSequence(seed)``, so a longer run extends a shorter."""
    config = config or ArmConfig()
    if n_samples < 1:
        raise ValueError(f"n_samples = {n_samples} must be >= 1")
    params = rod_parameters(config)
    n_chunks = -(-n_samples // _CHUNK)
    tips = np.empty((n_samples, 2))
    for c, child in enumerate(np.random.SeedSequence(seed).spawn(n_chunks)):
        m = min(_CHUNK, n_samples - c * _CHUNK)
        alpha = sample_activations(config, m, np.random.default_rng(child))
        tips[c * _CHUNK:c * _CHUNK + m] = static_map(params, alpha).tip / config.length
    tips[1::2, 1] *= -1.0
    return tips
