"""The foraging step compiled (docs/protocol.md 5.3-5.5): one numba call per half of a step for
the whole batch, whatever B.

- :func:`reach_candidates`: the items each reaching arm goes for (5.3 step 1).
- :func:`step`: captures, crawl, arena and footprint tests, reward and episode end (5.3, 5.4);
  writes the task's state arrays in place.
- :func:`observe`: every arm's observation (5.5) except the elevations, which
  :meth:`~octobench.tasks.ForagingTask.observations` takes from the fixed-order ``arctan2`` of
  :mod:`octobench.fixed_order`, as the reference does (NumPy's differs between CPUs).

Arguments are the bundles of :mod:`octobench.tasks.bundles` (the task's own arrays, batch axis
first, and the config's numbers) and the records of :mod:`octobench.tasks.records`, each passed as
the plain tuple of its fields and rebuilt into its NamedTuple by the kernel's first line: numba's
dispatch types a plain tuple several times faster than a NamedTuple, whose type fingerprint spells
out its class and field names (docs/experiments.md). An unbounded arena is a polygon of shape
(0, 2) and an episode without obstacles has K = 0. Every kernel repeats the
floating-point operations of :mod:`octobench.tasks.reference` in its order, so the outputs are
bit for bit the reference's. **Decision**: the head and the nearest item's coordinates sum the
arm terms in arm order, where the reference lets BLAS do it; the two agree exactly when the
products are exact, as they are for grid-axis directions (every registered id), and may differ in
the last bit for other directions.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from octobench.tasks.bundles import GridArrays, TaskConstants, TaskState
from octobench.tasks.pointwise import (
    in_footprint,
    in_grid,
    inside_polygon,
    occluded,
    pairwise_sum,
    plane_section,
)
from octobench.tasks.records import CRAWL, ReachCandidates, ReachResult, StepOutput
from octobench.tasks.stats import (
    CRAWL_SLOT,
    ENCOUNTERS_SLOT,
    ENERGY_SLOT,
    FOOD_SLOT,
    OVERCOME_SLOT,
    RETURN_SLOT,
    STEPS_SLOT,
)


@njit(cache=True)
def head_of(counts, start, crawl_step, directions):
    """(x, z) of a head after ``counts`` (I,) crawls per arm: start + Delta_r sum_i c_i d_i."""
    acc0 = 0.0
    acc1 = 0.0
    for i in range(directions.shape[0]):
        acc0 += counts[i] * directions[i, 0]
        acc1 += counts[i] * directions[i, 1]
    return start[0] + crawl_step * acc0, start[1] + crawl_step * acc1


@njit(cache=True)
def reach_candidates(state, constants, workspace, reaching, within_workspace):
    """(env, arm, targets, food index, valid, sections) of every reaching arm ((B, I) bool), in
    (episode, arm) order (docs/protocol.md 5.3 step 1): the uncollected items of its plane (inside
    W, given as its cell grid ``workspace``, with ``within_workspace``) by index, padded to the
    most any arm has."""
    state, constants, workspace = TaskState(*state), TaskConstants(*constants), GridArrays(*workspace)
    food, alive, crawl_counts = state.food, state.alive, state.crawl_counts
    obstacle_shape, obstacle_centre, obstacle_half = (state.obstacle_shape, state.obstacle_centre,
                                                      state.obstacle_half)
    start, crawl_step, directions = constants.start, constants.crawl_step, constants.directions
    plane_tolerance = constants.plane_tolerance
    grid, origin, cell = workspace
    n_envs, n_food = alive.shape
    n_arms = directions.shape[0]
    n_obstacles = obstacle_shape.shape[1]
    n_reaching = 0
    for b in range(n_envs):
        for i in range(n_arms):
            n_reaching += reaching[b, i]
    env = np.empty(n_reaching, np.int64)
    arm = np.empty(n_reaching, np.int64)
    count = np.zeros(n_reaching, np.int64)
    first = np.zeros(n_reaching, np.int64)  # where each arm's items start in the flat lists
    item = np.empty(n_reaching * n_food, np.int64)  # filled in order: pages touched as used
    forward = np.empty(n_reaching * n_food)
    row_item = np.empty((n_arms, n_food), np.int64)  # one episode's lists, per arm
    row_forward = np.empty((n_arms, n_food))
    row_count = np.zeros(n_arms, np.int64)
    a = 0
    used = 0
    for b in range(n_envs):
        any_reaching = False
        for i in range(n_arms):
            row_count[i] = 0
            any_reaching |= reaching[b, i]
        if not any_reaching:
            continue
        head_x, head_z = head_of(crawl_counts[b], start, crawl_step, directions)
        for t in range(n_food):
            if not alive[b, t]:
                continue
            r0 = food[b, t, 0] - head_x
            r1 = food[b, t, 2] - head_z
            for i in range(n_arms):
                if not reaching[b, i]:
                    continue
                d0, d1 = directions[i, 0], directions[i, 1]
                f = 0.0 + r0 * d0 + r1 * d1
                lateral = r1 * d0 - r0 * d1
                if not (abs(lateral) <= plane_tolerance and f > plane_tolerance):
                    continue
                if within_workspace and not in_grid(grid, origin, cell, f, food[b, t, 1]):
                    continue
                row_item[i, row_count[i]] = t
                row_forward[i, row_count[i]] = f
                row_count[i] += 1
        for i in range(n_arms):
            if reaching[b, i]:
                env[a], arm[a], first[a], count[a] = b, i, used, row_count[i]
                for j in range(row_count[i]):
                    item[used] = row_item[i, j]
                    forward[used] = row_forward[i, j]
                    used += 1
                a += 1
    m = count.max() if n_reaching else 0
    targets = np.zeros((n_reaching, m, 2))
    index = np.full((n_reaching, m), -1, np.int64)
    valid = np.zeros((n_reaching, m), np.bool_)
    sections = np.zeros((n_reaching, n_obstacles, 5))
    for a in range(n_reaching):
        for j in range(count[a]):
            t = item[first[a] + j]
            targets[a, j, 0] = forward[first[a] + j]
            targets[a, j, 1] = food[env[a], t, 1]
            index[a, j] = t
            valid[a, j] = True
        if n_obstacles:
            b, i = env[a], arm[a]
            head_x, head_z = head_of(crawl_counts[b], start, crawl_step, directions)
            for k in range(n_obstacles):
                plane_section(obstacle_shape[b, k], obstacle_centre[b, k], obstacle_half[b, k],
                              head_x, head_z, directions[i, 0], directions[i, 1], sections[a, k])
    return env, arm, targets, index, valid, sections


@njit(cache=True)
def step(state, constants, actions, candidates, result, out):
    """One behavioural step of every row (docs/protocol.md 5.3, 5.4) given the reach outcome
    ``result`` (a ReachResult of arrays: ``captured`` (A, M) already masked by the candidates'
    ``valid``; ``energy`` (A,) float64; ``encounters`` and ``overcome`` (A,) float64, or empty
    when not reported; ``diverged`` unread). Updates the arrays of ``state`` but ``food`` and
    ``obstacles``; writes ``out``, the first nine fields of a StepOutput (``collected`` and
    ``energy`` zeroed by the caller)."""
    state, constants = TaskState(*state), TaskConstants(*constants)
    candidates, result, out = ReachCandidates(*candidates), ReachResult(*result), StepOutput(*out)
    alive, crawl_counts, steps = state.alive, state.crawl_counts, state.steps
    prev_actions, stats, arm_returns = state.prev_actions, state.stats, state.arm_returns
    obstacle_shape, obstacle_centre, obstacle_half = (state.obstacle_shape, state.obstacle_centre,
                                                      state.obstacle_half)
    env, arm, index = candidates.env, candidates.arm, candidates.food
    captured, reach_energy = result.captured, result.energy
    encounters, overcome = result.encounters, result.overcome
    start, crawl_step, directions = constants.start, constants.crawl_step, constants.directions
    polygon, crawl_energy, gamma, phi = (constants.arena, constants.crawl_energy,
                                         constants.gamma, constants.phi)
    footprints_block, max_steps = constants.footprints_block, constants.max_steps
    rewards, team, terminated, truncated = (out.rewards, out.team_reward, out.terminated,
                                            out.truncated)
    collected, energy, penalised = out.collected, out.energy, out.phi
    cancelled, blocked = out.cancelled, out.blocked
    n_envs, n_arms = actions.shape
    n_obstacles = obstacle_shape.shape[1]
    for a in range(captured.shape[0]):
        for m in range(captured.shape[1]):
            if captured[a, m]:
                alive[env[a], index[a, m]] = False
                collected[env[a], arm[a]] += 1
        energy[env[a], arm[a]] = reach_energy[a]
    counts = np.empty(n_arms, np.int64)
    ep_return, ep_food, ep_energy = stats[RETURN_SLOT], stats[FOOD_SLOT], stats[ENERGY_SLOT]
    ep_crawl_steps, ep_steps = stats[CRAWL_SLOT], stats[STEPS_SLOT]
    ep_encounters, ep_overcome = stats[ENCOUNTERS_SLOT], stats[OVERCOME_SLOT]
    for b in range(n_envs):
        any_crawl = False
        shift0 = 0.0
        shift1 = 0.0
        for i in range(n_arms):
            crawled = actions[b, i] == CRAWL
            any_crawl |= crawled
            if crawled:
                energy[b, i] = crawl_energy
                shift0 += directions[i, 0]
                shift1 += directions[i, 1]
            counts[i] = crawl_counts[b, i] + crawled
        cancelled_out = any_crawl and abs(shift0) < 1e-12 and abs(shift1) < 1e-12
        head_x, head_z = head_of(counts, start, crawl_step, directions)
        tried = any_crawl and not cancelled_out
        hit = tried and footprints_block and n_obstacles > 0 and in_footprint(
            obstacle_shape[b], obstacle_centre[b], obstacle_half[b], head_x, head_z)
        stopped = (tried and not inside_polygon(polygon, head_x, head_z)) or hit
        if tried and not stopped:
            crawl_counts[b] = counts
        n_collected = 0
        for i in range(n_arms):
            n_collected += collected[b, i]
        penalty = (not any_crawl and n_collected == 0) or stopped or cancelled_out
        share = (1.0 if penalty else 0.0) * phi / n_arms
        for i in range(n_arms):
            own = -crawl_energy if actions[b, i] == CRAWL else gamma * collected[b, i] - energy[b, i]
            rewards[b, i] = own - share
        team[b] = pairwise_sum(rewards[b])
        steps[b] += 1
        left = False
        for t in range(alive.shape[1]):
            left |= alive[b, t]
        terminated[b] = not left
        truncated[b] = left and steps[b] >= max_steps
        penalised[b], cancelled[b], blocked[b] = penalty, stopped, hit
        ep_return[b] += team[b]
        for i in range(n_arms):
            arm_returns[b, i] += rewards[b, i]
            prev_actions[b, i] = actions[b, i] == CRAWL
        ep_food[b] += n_collected
        ep_energy[b] += pairwise_sum(energy[b])
        ep_crawl_steps[b] += 1.0 if any_crawl else 0.0
        ep_steps[b] += 1
    for a in range(encounters.shape[0]):
        ep_encounters[env[a]] += encounters[a]
    for a in range(overcome.shape[0]):
        ep_overcome[env[a]] += overcome[a]


@njit(cache=True)
def observe(state, constants, attention, obs, heights, forwards):
    """Every arm's float32 observation (docs/protocol.md 5.5) into ``obs`` (B, I, size, zeros),
    in the layout of :class:`~octobench.tasks.ObservationLayout` with its elevation slots left
    0, and the (height, forward) into ``heights`` and ``forwards`` (B, I, F, zeros) of the items
    in its food slots, whose ``arctan2(height, forward) / pi`` fills them. V is given as its cell
    grid ``attention``. One pass over each row's food serves all its arms and the nearest item."""
    state, constants, attention = TaskState(*state), TaskConstants(*constants), GridArrays(*attention)
    food, alive = state.food, state.alive
    crawl_counts, prev_actions = state.crawl_counts, state.prev_actions
    obstacle_shape, obstacle_centre, obstacle_half = (state.obstacle_shape, state.obstacle_centre,
                                                      state.obstacle_half)
    start, crawl_step, directions = constants.start, constants.crawl_step, constants.directions
    plane_tolerance, polygon = constants.plane_tolerance, constants.arena
    footprints_block, hide_food = constants.footprints_block, constants.hide_food
    grid, origin, cell = attention
    n_envs, n_food = alive.shape
    n_arms = directions.shape[0]
    n_obstacles = obstacle_shape.shape[1]
    observed_food = heights.shape[2]
    wall = 2 * observed_food
    sections = np.zeros((n_arms, n_obstacles, 5))
    near = np.empty((n_arms, observed_food))
    near_index = np.empty((n_arms, observed_food), np.int64)
    count = np.zeros(n_arms, np.int64)
    for b in range(n_envs):
        head_x, head_z = head_of(crawl_counts[b], start, crawl_step, directions)
        for i in range(n_arms):
            count[i] = 0
            for k in range(n_obstacles):
                plane_section(obstacle_shape[b, k], obstacle_centre[b, k], obstacle_half[b, k],
                              head_x, head_z, directions[i, 0], directions[i, 1], sections[i, k])
        best = np.inf
        nearest = 0
        found = False
        for t in range(n_food):
            if not alive[b, t]:
                continue
            r0 = food[b, t, 0] - head_x
            r1 = food[b, t, 2] - head_z
            distance = math.hypot(r0, r1)
            if distance > plane_tolerance:  # off the head's grid point: may be the nearest
                found = True
                if distance < best:
                    best, nearest = distance, t
            h = food[b, t, 1]
            for i in range(n_arms):
                d0, d1 = directions[i, 0], directions[i, 1]
                f = 0.0 + r0 * d0 + r1 * d1
                lateral = r1 * d0 - r0 * d1
                if not (abs(lateral) <= plane_tolerance and f > plane_tolerance):
                    continue
                if not in_grid(grid, origin, cell, f, h):
                    continue
                if n_obstacles and hide_food and occluded(sections[i], f, h):
                    continue
                count[i] = insert_stable(near[i], near_index[i], forwards[b, i], count[i],
                                         math.hypot(f, h), t, f)
        for i in range(n_arms):
            for j in range(count[i]):
                obs[b, i, 2 * j] = near[i, j]
                heights[b, i, j] = food[b, near_index[i, j], 1]
            ahead_x = head_x + crawl_step * directions[i, 0]
            ahead_z = head_z + crawl_step * directions[i, 1]
            stopped = not inside_polygon(polygon, ahead_x, ahead_z) or (
                footprints_block and n_obstacles > 0 and (
                in_footprint(obstacle_shape[b], obstacle_centre[b], obstacle_half[b], ahead_x,
                             ahead_z)))
            obs[b, i, wall] = 1.0 if stopped else 0.0
            for j in range(n_arms):
                obs[b, i, wall + 1 + j] = float(prev_actions[b, j])
        # nearest: (food - head) x 1 or x 0, then (forward, lateral) in each arm's frame
        scale = 1.0 if found else 0.0
        r0 = (food[b, nearest, 0] - head_x) * scale
        r1 = (food[b, nearest, 2] - head_z) * scale
        for i in range(n_arms):
            d0, d1 = directions[i, 0], directions[i, 1]
            obs[b, i, wall + 1 + n_arms] = 0.0 + r0 * d0 + r1 * d1
            obs[b, i, wall + 2 + n_arms] = r1 * d0 - r0 * d1


@njit(cache=True)
def insert_stable(near, near_index, near_forward, n, distance, t, forward):
    """Keep the F closest items (F = ``near``'s length) of ``n`` so far sorted by distance, then
    index (NumPy's stable argsort; items come in index order); returns the new count."""
    f_max = near.shape[0]
    if n == f_max and distance >= near[n - 1]:
        return n  # an equal distance keeps the lower index
    j = min(n, f_max - 1)
    while j > 0 and near[j - 1] > distance:
        near[j] = near[j - 1]
        near_index[j] = near_index[j - 1]
        near_forward[j] = near_forward[j - 1]
        j -= 1
    near[j] = distance
    near_index[j] = t
    near_forward[j] = forward
    return min(n + 1, f_max)
