"""The compiled kernels against the plain-numpy reference of ``tests/sim/reference.py``.

The reference is an independent transcription of the discrete model (it recomputes the rod arrays
and muscle loads from ``ArmConfig`` and uses cos/sin(theta) for the directors), so agreement here
means ``ArmBatch.advance`` and ``static_map`` integrate the equations their docstrings state.

Tolerance (``REL_TOL = 1e-10``): each state field is compared through its change over the run,
max |kernel - reference| / max |reference change|. Both sides evaluate the same formulas in a
different order, and the kernel rotates its director cache with an 11th-order Taylor series
instead of calling cos/sin, so they differ by rounding only: measured maxima over the 20 random
cases are 2.3e-14 after 1 step and 9.8e-14 after 50 (9.4e-14 for the activation ramp). A wrong
term shows up at 1e-5 or more (the smallest, the unsteady-dilatation torque, changes the 1-step
result by at least 3e-5 relative on these states; drag, tip force, muscles and damping are
checked in ``test_comparison_resolves_each_load``), far above the tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest

from octobench.sim import ArmBatch, ArmConfig, RodState, static_map
from tests.sim import reference as ref

REL_TOL = 1e-10
N_CASES = 20


# ---- random inputs -----------------------------------------------------------------------------
def smooth_field(rng: np.random.Generator, n: int, amplitude: float) -> np.ndarray:
    """(n,) a few random sine modes along the arm, of size ~amplitude."""
    s = np.linspace(0.0, 1.0, n)
    out = np.zeros(n)
    for k in range(1, 4):
        out += rng.normal() * np.sin(k * np.pi * s + rng.uniform(0, 2 * np.pi)) / k
    return amplitude * out


def random_state(rng: np.random.Generator, config: ArmConfig, clamped_end: str):
    """A smoothly perturbed moving arm: bent, stretched by a few %, slightly sheared, with
    node velocities ~0.3 m/s and angular velocities ~5 rad/s (zero at the clamped end)."""
    n = config.n_elements
    theta = rng.uniform(-np.pi, np.pi) + np.cumsum(smooth_field(rng, n, 0.3))
    stretch = 1.0 + smooth_field(rng, n, 0.05)
    shear_angle = smooth_field(rng, n, 0.03)
    steps = stretch * config.element_rest_length * np.stack(
        [np.cos(theta + shear_angle), np.sin(theta + shear_angle)])
    x = rng.normal(0.0, 0.05, (2, 1)) + np.hstack([np.zeros((2, 1)), np.cumsum(steps, axis=1)])
    v = np.stack([smooth_field(rng, n + 1, 0.3), smooth_field(rng, n + 1, 0.3)])
    omega = smooth_field(rng, n, 5.0)
    node, element = (0, 0) if clamped_end == "base" else (n, n - 1)
    v[:, node] = 0.0
    omega[element] = 0.0
    return x, v, theta, omega


def random_case(seed: int):
    """Config (N = 4..10, drag on for odd seeds, dt in [0.5, 2] e-4 s, no activation ramp),
    state, activations in [0, 1], tip force and clamped end (alternating in pairs of seeds)."""
    rng = np.random.default_rng(seed)
    config = ArmConfig(n_elements=int(rng.integers(4, 11)), drag=bool(seed % 2),
                       dt=float(rng.uniform(0.5e-4, 2e-4)), activation_ramp_time=0.0)
    clamped_end = "tip" if (seed // 2) % 2 else "base"
    state = random_state(rng, config, clamped_end)
    activations = rng.uniform(0.0, 1.0, (3, config.n_elements - 1))
    tip_force = rng.normal(0.0, 0.02, 2)
    return config, state, activations, tip_force, clamped_end


def kernel_run(config, state, activations, tip_force, clamped_end, n_steps):
    """Advance one arm through ArmBatch by n_steps steps in one call; returns its state and dt."""
    arms = ArmBatch(config)
    arms.set_state(RodState(*(np.asarray(s)[None] for s in state)))
    arms.set_activations(activations[None])
    arms.set_tip_force(tip_force[None])
    arms.set_clamped_end(clamped_end)
    duration = n_steps * config.dt
    arms.advance(duration)
    dt = duration / n_steps  # what ArmBatch.advance uses (may differ from config.dt by an ulp)
    return tuple(a[0] for a in arms.state), dt


def relative_errors(kernel_state, reference_state, start_state) -> np.ndarray:
    """Per field (x, v, theta, omega): max |kernel - ref| / max |ref - start|."""
    return np.array([np.abs(k - r).max() / np.abs(r - s).max()
                     for k, r, s in zip(kernel_state, reference_state, start_state, strict=True)])


# ---- dynamics ----------------------------------------------------------------------------------
@pytest.mark.parametrize("n_steps", [1, 50])
@pytest.mark.parametrize("seed", range(N_CASES))
def test_advance_matches_reference(seed, n_steps):
    config, state, alpha, force, end = random_case(seed)
    got, dt = kernel_run(config, state, alpha, force, end, n_steps)
    want = ref.reference_steps(config, state, alpha, force, end, dt, n_steps)
    errors = relative_errors(got, want, state)
    assert np.all(errors < REL_TOL), f"relative errors (x, v, theta, omega) = {errors}"


@pytest.mark.parametrize("seed", [1, 5, 9, 13])
def test_comparison_resolves_each_load(seed):
    """Dropping any one load from the reference moves its 1-step result by far more than
    REL_TOL, so the comparison above would see a kernel that gets that load wrong.
    (Base-clamped drag cases: with the tip clamped the tip force does nothing, correctly.)"""
    config, state, alpha, force, end = random_case(seed)
    assert config.drag and end == "base"
    want = ref.reference_step(config, state, alpha, force, end, config.dt)
    variants = {
        "drag": (config.replace(drag=False), alpha, force),
        "tip force": (config, alpha, np.zeros(2)),
        "muscles": (config, np.zeros_like(alpha), force),
        "damping": (config.replace(damping_rate=0.0), alpha, force),
    }
    for name, (cfg, a, f) in variants.items():
        other = ref.reference_step(cfg, state, a, f, end, config.dt)
        change = relative_errors(other, want, state).max()
        assert change > 1e-6, f"dropping {name} changes the result by only {change:.2e}"


def test_activation_ramp_matches_reference():
    """With ``activation_ramp_time`` > 0 the muscle loads move linearly from the present to the
    commanded activation, evaluated at each step's midpoint; the loads are linear in the
    activations, so the reference is fed the blended activations step by step. The ramp ends
    inside the 50-step run (at 30.3 dt) to cover the switch to the held target too."""
    config, state, alpha, force, end = random_case(4)
    config = config.replace(activation_ramp_time=30.3 * config.dt)
    got, dt = kernel_run(config, state, alpha, force, end, 50)
    want = state
    rod = ref.reference_rod(config)
    for step in range(50):
        fraction = min(1.0, (step + 0.5) * dt / config.activation_ramp_time)
        want = ref.reference_step(rod, want, fraction * alpha, force, end, dt)
    errors = relative_errors(got, want, state)
    assert np.all(errors < REL_TOL), f"relative errors (x, v, theta, omega) = {errors}"


@pytest.mark.parametrize("drag", [False, True])
def test_batch_equals_arms_advanced_alone(drag):
    """Arms with different states, activations, tip forces and clamped ends, advanced together,
    equal each arm advanced alone, bit for bit (the batch axis couples nothing)."""
    rng = np.random.default_rng(100 + drag)
    config = ArmConfig(n_elements=9, drag=drag)
    n_arms = 5
    ends = ["base", "tip", "base", "tip", "base"]
    states = [random_state(rng, config, end) for end in ends]
    alphas = rng.uniform(0.0, 1.0, (n_arms, 3, config.n_voronoi))
    forces = rng.normal(0.0, 0.01, (n_arms, 2))

    batch = ArmBatch(config, n_arms=n_arms)
    batch.set_state(RodState(*(np.stack([s[f] for s in states]) for f in range(4))))
    batch.set_activations(alphas)  # ramps (default activation_ramp_time) from zero
    batch.set_tip_force(forces)
    for b, end in enumerate(ends):
        batch.set_clamped_end(end, indices=[b])
    batch.advance(0.01)
    batch.set_activations(alphas[::-1][:2].copy(), indices=[0, 1])  # a second, per-arm ramp
    batch.advance(0.01)
    together = batch.state

    for b in range(n_arms):
        alone = ArmBatch(config)
        alone.set_state(RodState(*(np.asarray(f)[None] for f in states[b])))
        alone.set_activations(alphas[b])
        alone.set_tip_force(forces[b])
        alone.set_clamped_end(ends[b])
        alone.advance(0.01)
        if b < 2:
            alone.set_activations(alphas[::-1][b])
        alone.advance(0.01)
        for name, a, t in zip(RodState._fields, alone.state, together, strict=True):
            assert np.array_equal(a[0], t[b]), f"arm {b}: {name} differs from the batch"


# ---- static map --------------------------------------------------------------------------------
STATIC_TOL = 1e-12  # measured maximum over the cases below: 2.2e-15 L0 (rounding only)


def _static_cases(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random activations, full activations of each muscle, all zero and all one."""
    cases = [rng.uniform(0.0, 1.0, (3, n - 1)) for _ in range(4)]
    for m in range(3):
        one = np.zeros((3, n - 1))
        one[m] = 1.0
        cases.append(one)
    cases += [np.zeros((3, n - 1)), np.ones((3, n - 1))]
    return np.stack(cases)


@pytest.mark.parametrize("n_elements", [4, 7, 10, 100])
def test_static_map_matches_reference(n_elements):
    rng = np.random.default_rng(n_elements)
    config = ArmConfig(n_elements=n_elements)
    alpha = _static_cases(rng, n_elements)
    base_position = rng.normal(0.0, 0.1, (len(alpha), 2))
    base_angle = rng.uniform(-np.pi, np.pi, len(alpha))
    shape = static_map(config, alpha, base_position, base_angle)
    for b in range(len(alpha)):
        centreline = ref.reference_static(config, alpha[b], base_position[b], base_angle[b])
        e, kappa, theta = ref.reference_static_strains(config, alpha[b], base_angle[b])
        assert np.abs(shape.centreline[b] - centreline).max() <= STATIC_TOL * config.length
        assert np.abs(shape.theta[b] - theta).max() <= STATIC_TOL
        assert np.abs(shape.dilatation[b] - e).max() <= STATIC_TOL
        scale = max(np.abs(kappa).max(), 1.0 / config.length)
        assert np.abs(shape.curvature[b] - kappa).max() <= STATIC_TOL * scale


def test_reference_static_reproduces_spec_figures():
    """docs/model.md 1.4: TM = 1 extends the default arm to 1.2806 L0, LM1 = LM2 = 1 shortens it to
    0.8206 L0 (checks the reference itself against the spec)."""
    config = ArmConfig()
    tm = np.zeros((3, config.n_voronoi))
    tm[2] = 1.0
    lm = np.zeros((3, config.n_voronoi))
    lm[:2] = 1.0
    assert ref.reference_static(config, tm)[0, -1] / config.length == pytest.approx(1.2806, abs=5e-5)
    assert ref.reference_static(config, lm)[0, -1] / config.length == pytest.approx(0.8206, abs=5e-5)


@pytest.mark.parametrize("n_elements", [5, 100])
def test_reference_static_is_an_equilibrium_of_reference_step(n_elements):
    """The two halves of the reference agree: every internal load vanishes at the static shape
    (to rounding, relative to the muscle loads that are being balanced)."""
    rng = np.random.default_rng(7)
    config = ArmConfig(n_elements=n_elements)
    rod = ref.reference_rod(config)
    for alpha in _static_cases(rng, n_elements):
        x = ref.reference_static(rod, alpha, (0.03, -0.02), 0.4)
        _, _, theta = ref.reference_static_strains(rod, alpha, 0.4)
        tension, couple = ref.muscle_tension_and_couple(rod, alpha)
        zero_v, zero_omega = np.zeros_like(x), np.zeros(n_elements)
        force, torque, _ = ref.internal_loads(rod, x, zero_v, theta, zero_omega, tension, couple)
        assert np.abs(force).max() <= 1e-12 * config.tm_max_force
        assert np.abs(torque).max() <= 1e-12 * config.lm_max_force * config.base_radius
