"""Physical invariants of the simulator (GUIDE "Tests"): no motion without load, energy decay with
damping (and rough conservation without), LM1 <-> LM2 mirror symmetry, rigid-motion equivariance
of the static map and the dynamics, and the tip clamp of a crawl (docs/model.md 4.2).

Tolerances are stated next to each check with the maximum measured when the test was written.
"""

from __future__ import annotations

import numpy as np
import pytest

from octobench.sim import ArmBatch, ArmConfig, RodState, SimulationDivergedError, static_map

L0 = ArmConfig().length
N = ArmConfig().n_elements


def activations(lm1: float = 0.0, lm2: float = 0.0, tm: float = 0.0, n: int = N) -> np.ndarray:
    """(3, n-1) uniform activations."""
    return np.array([lm1, lm2, tm])[:, None] * np.ones((3, n - 1))


def smooth_activations(rng: np.random.Generator, n_arms: int, n: int = N) -> np.ndarray:
    """(n_arms, 3, n-1) random smooth activations in [0, 1]."""
    s = np.linspace(0.0, 1.0, n - 1)
    k = np.arange(1, 4)
    coeff = rng.uniform(-0.4, 0.4, (n_arms, 3, 3)) / k
    phase = rng.uniform(0.0, 2 * np.pi, (n_arms, 3, 3))
    offset = rng.uniform(0.0, 1.0, (n_arms, 3, 1))
    modes = np.cos(np.pi * k[None, None, :, None] * s + phase[..., None])
    return np.clip(offset + np.einsum("bmk,bmks->bms", coeff, modes), 0.0, 1.0)


def rotation(angle: np.ndarray) -> np.ndarray:
    """(B, 2, 2) rotation matrices."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def energy_series(arms: ArmBatch, duration: float, every: float) -> np.ndarray:
    """Total energy of arm 0 at t = 0, every, 2 every, ..., duration."""
    out = [arms.energies()["total"][0]]
    for _ in range(int(round(duration / every))):
        arms.advance(every)
        out.append(arms.energies()["total"][0])
    return np.array(out)


# ---- (a) no motion without load ----------------------------------------------------------------
@pytest.mark.parametrize("end", ["base", "tip"])
def test_straight_arm_at_rest_stays_exactly_at_rest(end):
    """With exactly representable rest lengths (L0 = 0.25 m, N = 8: l0 = 2^-5 m) every strain is
    exactly zero, so nothing moves, bit for bit, over 1 s."""
    config = ArmConfig(length=0.25, n_elements=8)
    arms = ArmBatch(config)
    arms.set_clamped_end(end)
    start = arms.state
    arms.advance(1.0)
    for name, before, after in zip(RodState._fields, start, arms.state, strict=True):
        assert np.array_equal(before, after), f"{name} changed"
    assert np.all(arms.velocities == 0.0)


@pytest.mark.parametrize("base_angle", [0.0, 0.7])
def test_default_straight_arm_stays_at_rest(base_angle):
    """The default arm's reset nodes are a cumulative sum of l0 = 0.002 m, so its element lengths
    are l0 to within an ulp and it holds still to rounding: 1e-12 L0 and 1e-9 L0/s
    (measured: 2.3e-14 L0 and 3e-11 L0/s)."""
    arms = ArmBatch(ArmConfig(), base_position=np.array([0.1, -0.3]), base_angle=base_angle)
    start = arms.centrelines
    arms.advance(1.0)
    assert np.abs(arms.centrelines - start).max() <= 1e-12 * L0
    assert np.abs(arms.velocities).max() <= 1e-9 * L0


@pytest.mark.parametrize("end", ["base", "tip"])
def test_static_equilibrium_stays_put(end):
    """The static map is the exact equilibrium of the dynamic model: arms placed in it stay
    within 1e-9 L0 over 1 s (measured: 6.4e-15 L0)."""
    rng = np.random.default_rng(11)
    alpha = np.concatenate([
        np.stack([activations(lm1=1.0), activations(lm2=1.0, tm=0.5), activations(tm=1.0),
                  activations(lm1=1.0, lm2=1.0)]),
        smooth_activations(rng, 4),
    ])
    arms = ArmBatch(ArmConfig(), n_arms=len(alpha), base_angle=rng.uniform(-1, 1, len(alpha)))
    arms.set_activations(alpha)
    arms.set_static_equilibrium()
    arms.set_clamped_end(end)
    start = arms.centrelines
    arms.advance(1.0)
    assert np.abs(arms.centrelines - start).max() <= 1e-9 * L0


# ---- (b) energy --------------------------------------------------------------------------------
def _released_arm(config: ArmConfig, alpha: np.ndarray) -> ArmBatch:
    """An arm at rest in the static shape of ``alpha`` whose muscles are then switched off."""
    arms = ArmBatch(config)
    arms.set_activations(alpha)
    arms.set_static_equilibrium()
    arms.set_activations(np.zeros_like(alpha))
    return arms


def _kicked_arm(config: ArmConfig) -> ArmBatch:
    """A straight unactivated arm given a smooth velocity and angular-velocity field."""
    arms = ArmBatch(config)
    s = np.linspace(0.0, 1.0, config.n_nodes)
    velocity = np.stack([0.02 * np.sin(np.pi * s), 0.05 * s * np.sin(2 * np.pi * s)])
    omega = 0.5 * np.sin(3 * np.pi * np.linspace(0.0, 1.0, config.n_elements))
    velocity[:, 0] = 0.0
    omega[0] = 0.0
    state = arms.state
    arms.set_state(RodState(state.position, velocity[None], state.theta, omega[None]))
    return arms


@pytest.mark.parametrize("start", ["release", "kick"])
def test_energy_decays_with_damping(start):
    """With no load (muscles off as a step, no tip force), the total energy sampled every 0.05 s
    decreases at every sample and ends below 1e-4 of its start after 3 s (measured: strictly
    decreasing even every 2 ms; final ratios 1.1e-6 (release) and 1.1e-7 (kick))."""
    config = ArmConfig(activation_ramp_time=0.0)
    arms = (_released_arm(config, activations(lm1=0.6, tm=0.3)) if start == "release"
            else _kicked_arm(config))
    energy = energy_series(arms, duration=3.0, every=0.05)
    assert energy[0] > 0
    assert np.all(np.diff(energy) < 0), f"energy rose in windows {np.flatnonzero(np.diff(energy) >= 0)}"
    assert energy[-1] < 1e-4 * energy[0]


def test_energy_roughly_conserved_without_damping():
    """Undamped, a gentle release (LM1 6 %, TM 3 %) keeps the total energy within 3e-4 of its
    start over 0.5 s (measured 8.7e-5 at dt = 2e-4 s). Part of that residual is the model's,
    not the integrator's: PyElastica's constitutive law (forces S sigma / e, couples
    B kappa / e_v^3, rotational inertia J / e) is not the gradient of the quadratic energies that
    ``ArmBatch.energies`` reports, so the residual does not vanish as dt -> 0; the part that does
    shrinks as dt^2 (position Verlet is second order), which is checked by halving dt twice."""
    alpha = activations(lm1=0.06, tm=0.03)
    series = {}
    for dt in (2e-4, 1e-4, 5e-5):
        config = ArmConfig(damping_rate=0.0, activation_ramp_time=0.0, dt=dt)
        energy = energy_series(_released_arm(config, alpha), duration=0.5, every=0.005)
        series[dt] = energy / energy[0] - 1.0
    assert np.abs(series[2e-4]).max() < 3e-4
    coarse = np.abs(series[2e-4] - series[1e-4]).max()
    fine = np.abs(series[1e-4] - series[5e-5]).max()
    assert 3.0 < coarse / fine < 6.0, f"energy error ratio {coarse / fine:.2f}, expected ~4"


# ---- (c) mirror symmetry LM1 <-> LM2 -----------------------------------------------------------
MIRROR = np.array([1.0, -1.0])[:, None]  # y -> -y on (2, ...) arrays


def test_static_map_mirror_symmetry():
    """Swapping LM1 and LM2 mirrors the static shape in y (measured: bit for bit); LM1 alone
    curls the arm towards +y (docs/model.md 1.2 sign check)."""
    rng = np.random.default_rng(5)
    alpha = np.concatenate([smooth_activations(rng, 4), rng.uniform(0, 1, (4, 3, N - 1)),
                            activations(lm1=1.0)[None]])
    shape = static_map(ArmConfig(), alpha)
    mirrored = static_map(ArmConfig(), alpha[:, [1, 0, 2]])
    assert np.abs(mirrored.centreline - MIRROR * shape.centreline).max() <= 1e-14 * L0
    assert np.abs(mirrored.theta + shape.theta).max() <= 1e-14
    assert shape.tip[-1, 1] > 0.2 * L0  # 0.24 L0


def test_dynamics_mirror_symmetry():
    """Arms driven by swapped LM1/LM2 activations and y-mirrored tip forces from rest stay
    y-mirrored images of each other (within 1e-12 L0; measured: bit for bit) over 0.5 s."""
    rng = np.random.default_rng(6)
    alpha = np.concatenate([smooth_activations(rng, 3), rng.uniform(0, 1, (3, 3, N - 1))])
    force = rng.normal(0.0, 1e-3, (len(alpha), 2))
    arms = ArmBatch(ArmConfig(drag=True), n_arms=2 * len(alpha))
    arms.set_activations(np.concatenate([alpha, alpha[:, [1, 0, 2]]]))
    arms.set_tip_force(np.concatenate([force, force * MIRROR[:, 0]]))
    arms.advance(0.5)
    x, theta = arms.centrelines, arms.state.theta
    half = len(alpha)
    assert np.abs(x[:half, 1]).max() > 0.02 * L0  # the arms did bend
    assert np.abs(x[half:] - MIRROR * x[:half]).max() <= 1e-12 * L0
    assert np.abs(theta[half:] + theta[:half]).max() <= 1e-12


# ---- (d) rigid-motion equivariance -------------------------------------------------------------
def test_static_map_base_equivariance():
    """Moving the base by p and turning it by phi moves the static shape rigidly:
    x(p, phi) = p + R(phi) x(0, 0) and theta(phi) = theta(0) + phi (within 1e-12 L0 and 1e-12
    rad; measured 3e-15)."""
    rng = np.random.default_rng(8)
    alpha = np.concatenate([smooth_activations(rng, 6), rng.uniform(0, 1, (2, 3, N - 1))])
    position = rng.normal(0.0, 0.3, (len(alpha), 2))
    angle = rng.uniform(-np.pi, np.pi, len(alpha))
    plain = static_map(ArmConfig(), alpha)
    moved = static_map(ArmConfig(), alpha, base_position=position, base_angle=angle)
    expected = position[:, :, None] + np.einsum("bij,bjk->bik", rotation(angle), plain.centreline)
    assert np.abs(moved.centreline - expected).max() <= 1e-12 * L0
    assert np.abs(moved.theta - (plain.theta + angle[:, None])).max() <= 1e-12
    np.testing.assert_array_equal(moved.dilatation, plain.dilatation)
    np.testing.assert_array_equal(moved.curvature, plain.curvature)


def test_dynamics_base_equivariance():
    """The same holds for the dynamics: arms based at p, turned by phi, with rotated tip forces
    follow the rigidly moved trajectory of the plain arms (within 1e-9 L0 over 0.5 s; measured
    3e-14 L0)."""
    rng = np.random.default_rng(9)
    alpha = smooth_activations(rng, 4)
    force = rng.normal(0.0, 1e-3, (4, 2))
    position = rng.normal(0.0, 0.3, (4, 2))
    angle = rng.uniform(-np.pi, np.pi, 4)
    plain = ArmBatch(ArmConfig(), n_arms=4)
    moved = ArmBatch(ArmConfig(), n_arms=4, base_position=position, base_angle=angle)
    plain.set_activations(alpha)
    moved.set_activations(alpha)
    plain.set_tip_force(force)
    moved.set_tip_force(np.einsum("bij,bj->bi", rotation(angle), force))
    plain.advance(0.5)
    moved.advance(0.5)
    expected = position[:, :, None] + np.einsum("bij,bjk->bik", rotation(angle), plain.centrelines)
    assert np.abs(moved.centrelines - expected).max() <= 1e-9 * L0


# ---- (e) the tip clamp -------------------------------------------------------------------------
def test_crawl_tip_stays_fixed_while_base_is_pulled_forward():
    """docs/model.md 4.2 crawl: TM = 1 extends the base-clamped arm to 1.2806 L0; then the tip holds and
    the muscles relax, pulling the base forward by Delta_r = 0.2806 L0. While the tip is clamped
    its node and element angle do not change at all (bit for bit), and the base ends within
    2e-3 L0 of Delta_r (measured 4e-6 L0).

    Uses a 0.5 s activation ramp: with the default 0.1 s ramp this release diverges (see
    ``test_default_crawl_release_diverges``)."""
    config = ArmConfig(activation_ramp_time=0.5)
    arms = ArmBatch(config)
    arms.set_activations(activations(tm=1.0))
    arms.advance(1.5)
    extended = arms.tip_positions[0, 0]
    assert extended == pytest.approx(1.2806 * L0, abs=2e-3 * L0)

    arms.set_clamped_end("tip")
    arms.set_activations(activations())
    tip, tip_angle = arms.tip_positions, arms.state.theta[0, -1]
    bases = []
    for _ in range(15):
        arms.advance(0.1)
        assert np.array_equal(arms.tip_positions, tip)
        assert arms.state.theta[0, -1] == tip_angle
        bases.append(arms.centrelines[0, :, 0].copy())
    assert bases[-1][0] == pytest.approx(extended - L0, abs=2e-3 * L0)
    assert abs(bases[-1][1]) < 1e-6 * L0
    assert bases[0][0] < bases[-1][0]  # the base travelled forward


def test_tip_clamped_bent_arm_swings_its_base():
    """A bent arm (LM1 = 0.2, with and without TM = 0.5) clamped at the tip and switched to
    LM2 = 0.2 (default ramp) swings its base through a large arc while the tip node stays exactly
    where it was (a tip force on the clamped node does nothing).

    Kept gentle on purpose: the clamped tip element must carry the whole body's inertial load,
    and its shear and stretch forces saturate at alpha_c G A and E A of a 1 mm radius (about
    0.01 N and 0.03 N); the same swing at LM 0.5 diverges unless the ramp is about 1 s."""
    arms = ArmBatch(ArmConfig(), n_arms=2)
    arms.set_activations(np.stack([activations(lm1=0.2), activations(lm1=0.2, tm=0.5)]))
    arms.set_static_equilibrium()
    arms.set_clamped_end("tip")
    arms.set_tip_force(np.array([[0.0, 1e-3], [1e-3, 0.0]]))
    arms.set_activations(np.stack([activations(lm2=0.2), activations(lm2=0.2, tm=0.5)]))
    tip, tip_angle, base = arms.tip_positions, arms.state.theta[:, -1], arms.centrelines[:, :, 0]
    arms.advance(1.5)
    assert np.array_equal(arms.tip_positions, tip)
    assert np.array_equal(arms.state.theta[:, -1], tip_angle)
    assert np.all(np.linalg.norm(arms.centrelines[:, :, 0] - base, axis=1) > 0.1 * L0)


def test_a_fast_crawl_release_is_reported_as_divergence_not_silent_nan():
    """Known model limit (see ArmBatch.set_clamped_end): relaxing a TM = 1 extension with the tip
    clamped over the default 0.1 s ramp stretches the thin clamped tip element without bound, at
    any dt. The simulator must name it, restore the batch, and hold with a slower release."""
    arms = ArmBatch(ArmConfig())
    arms.set_activations(activations(tm=1.0))
    arms.set_static_equilibrium()
    arms.set_clamped_end("tip")
    arms.set_activations(activations())
    before = arms.state
    with pytest.raises(SimulationDivergedError, match="arm 0 at t = ") as info:
        arms.advance(1.0)
    assert info.value.quantity in ("dilatation", "shear strain", "rotation per step (rad)")
    np.testing.assert_array_equal(arms.state.position, before.position)
    arms.set_activations(activations(), ramp_time=0.5)
    arms.advance(2.0)
