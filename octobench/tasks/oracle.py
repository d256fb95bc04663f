"""Oracle plans: what a policy that knows every item could collect (docs/protocol.md 8.1).

**The relaxed model.** An item counts as collected when an arm that reaches has it in its
workspace W at the head (paper eq. state_dynamics_multiple with every attempt captured). Every
real capture is such an attempt (*reach all* attempts only items in W), so the relaxed optimum
bounds the food of any policy from above; NN-ES misses are what separate the two.

**The head lattice.** The head moves by sums of the crawling arms' unit directions times
Delta_r. The planners keep it on the integer lattice ``start + Delta_r (i, j)`` inside the
arena, moved by the crawl sets whose sum is a non-zero lattice vector (the grid-axis arms; the
diagonal arms of 8 arms only reach), each displacement by its fewest crawls.

- **Exact dynamic program** (1 and 2 arms: directions +x and +z, so every move is monotone).
  The visited nodes of a row form one run of x, those of a column one run of z, and a row's
  items are covered by the row's (+x) arm only, a column's by the +z arm only. The DP's state is
  (node, how it was entered, the start of the run that goes on), which is exactly enough to count
  each item once. It maximises items, then prefers the end node with fewest crawls (or, for the
  net-energy reference, gamma x items - E_c x crawls). Its plan's steps are checked against the
  horizon; it is exact (the relaxed optimum) when they fit.
- **Tour** (every other arm set, e.g. 4 and 8 arms): from the head, go to the nearest lattice node
  (fewest crawls, then most items) where some arm covers an uncollected item, reach there,
  repeat, within the horizon; a reach and the next crawl share a step when their arms differ. A
  best-known planner, not a bound: it is exact on an episode when it collects every item that
  some arm covers from some lattice node (``coverable``).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from octobench.tasks.config import ForagingConfig
from octobench.tasks.geometry import arm_frames, inside_polygon
from octobench.tasks.scenarios import Region

__all__ = ["OraclePlan", "coverage", "lattice", "plan", "relaxed_food"]

#: What :func:`plan` maximises.
OBJECTIVES = ("food", "net_energy")
#: Lattice coordinates within this distance of an integer are on the lattice.
LATTICE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class OraclePlan:
    """One episode's plan and what it collects in the relaxed model."""

    actions: np.ndarray
    """(S, I) int64, the plan's actions step by step (0 = reach all, 1 = crawl)."""
    food: int
    """Items the plan collects in the relaxed model."""
    coverable: int
    """Items some arm covers from some lattice node (any number of steps)."""
    exact: bool
    """``food`` is the relaxed optimum within the horizon."""
    method: str
    """``"dp"`` or ``"tour"``."""


@dataclass(frozen=True)
class Lattice:
    nodes: np.ndarray
    """(N, 2) int64 lattice coordinates (i, j); node 0 is the start."""
    heads: np.ndarray
    """(N, 2) head positions (x, z) in L0."""
    moves: tuple[tuple[tuple[int, int], np.ndarray], ...]
    """(displacement (di, dj), crawl mask (I,) bool) of each move, fewest crawls first."""

    def index(self) -> dict[tuple[int, int], int]:
        return {(int(i), int(j)): n for n, (i, j) in enumerate(self.nodes)}


def _unit_moves(config: ForagingConfig) -> tuple[tuple[tuple[int, int], np.ndarray], ...]:
    """The crawl sets with a non-zero lattice displacement, one (the fewest crawls) per
    displacement."""
    d = config.directions
    best: dict[tuple[int, int], np.ndarray] = {}
    for size in range(1, config.n_arms + 1):
        for subset in itertools.combinations(range(config.n_arms), size):
            move = d[list(subset)].sum(axis=0)
            rounded = np.round(move)
            if np.abs(move - rounded).max() > LATTICE_TOLERANCE or not rounded.any():
                continue
            key = (int(rounded[0]), int(rounded[1]))
            if key not in best:
                mask = np.zeros(config.n_arms, dtype=bool)
                mask[list(subset)] = True
                best[key] = mask
    if not best:
        raise ValueError(f"ForagingConfig.arm_directions_deg = {config.arm_directions_deg} has no "
                         "crawl that moves the head along the grid axes; the oracle needs one")
    return tuple(best.items())


def lattice(config: ForagingConfig, food: np.ndarray) -> Lattice:
    """The lattice nodes the head may occupy: inside the arena, or, without one (the 1-arm
    band), from the start to one step past the farthest item along the moves' directions."""
    moves = _unit_moves(config)
    start, step = np.asarray(config.start), config.crawl_step
    if config.arena is not None:
        poly = np.asarray(config.arena, dtype=np.float64)
        lo = np.floor((poly.min(axis=0) - start) / step - 1e-9).astype(int)
        hi = np.ceil((poly.max(axis=0) - start) / step + 1e-9).astype(int)
        ii, jj = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij")
        nodes = np.stack([ii.ravel(), jj.ravel()], axis=1)
        nodes = nodes[inside_polygon(start + step * nodes, poly)]
    else:
        displacement = np.array([m for m, _ in moves])
        if (displacement < 0).any():
            raise ValueError("the oracle supports an unbounded arena only with forward moves "
                             "(the 1-arm band)")
        far = int(np.ceil(np.abs(food[:, (0, 2)] - start).max() / step)) + 1
        ii, jj = np.meshgrid(np.arange(far + 1), np.arange(far + 1), indexing="ij")
        nodes = np.stack([ii.ravel(), jj.ravel()], axis=1)
        reachable = {(0, 0)}
        for node in sorted(map(tuple, nodes), key=sum):
            if node in reachable:
                reachable.update((node[0] + a, node[1] + b) for (a, b), _ in moves)
        nodes = np.array([n for n in map(tuple, nodes) if n in reachable])
    order = np.lexsort((nodes[:, 1], nodes[:, 0], np.abs(nodes).sum(axis=1)))
    nodes = nodes[order]
    if not (nodes[0] == 0).all():
        raise ValueError("the start is not inside the arena")
    return Lattice(nodes.astype(np.int64), start + step * nodes, moves)


def coverage(config: ForagingConfig, food: np.ndarray, workspace: Region, heads: np.ndarray
             ) -> np.ndarray:
    """(N, I, T) bool: item t lies in arm i's plane, ahead of its base and in W, with the head at
    ``heads`` (N, 2) (the test of ``ForagingTask.reachable``)."""
    forward, lateral = arm_frames(np.broadcast_to(food, (len(heads), *food.shape)), heads,
                                  config.directions)
    in_plane = (np.abs(lateral) <= config.plane_tolerance) & (forward > config.plane_tolerance)
    height = np.broadcast_to(food[None, None, :, 1], forward.shape)
    out = np.zeros(forward.shape, dtype=bool)
    out[in_plane] = workspace.contains(np.stack([forward[in_plane], height[in_plane]], axis=-1))
    return out


def relaxed_food(config: ForagingConfig, grid: Lattice, cover: np.ndarray, actions: np.ndarray
                 ) -> tuple[int, int]:
    """(items collected, steps taken) of ``actions`` (S, I) in the relaxed model, stopping when
    every item is collected (the episode terminates) or at the horizon."""
    where = grid.index()
    node, alive, steps = 0, np.ones(cover.shape[2], dtype=bool), 0
    for row in actions[:config.max_steps]:
        reach = row == 0
        alive &= ~cover[node][reach].any(axis=0)
        steps += 1
        if not alive.any():
            break
        move = np.round(config.directions[row == 1].sum(axis=0)).astype(int)
        node = where.get((int(grid.nodes[node][0] + move[0]), int(grid.nodes[node][1] + move[1])),
                         node)
    return int((~alive).sum()), steps


def _actions_along(grid: Lattice, cover: np.ndarray, path: list[int]) -> np.ndarray:
    """The actions that walk ``path`` (node indices): at each node the arms covering an
    uncollected item reach, sharing the step with the next crawl when their arms differ."""
    by_move = {m: mask for m, mask in grid.moves}
    alive = np.ones(cover.shape[2], dtype=bool)
    rows: list[np.ndarray] = []
    for k, node in enumerate(path):
        need = (cover[node] & alive).any(axis=1)
        alive &= ~cover[node].any(axis=0)
        if k + 1 == len(path):
            if need.any():
                rows.append(np.zeros(len(need), dtype=np.int64))
            break
        mask = by_move[tuple(int(v) for v in grid.nodes[path[k + 1]] - grid.nodes[node])]
        if (mask & need).any():
            rows.append(np.zeros(len(need), dtype=np.int64))
        rows.append(mask.astype(np.int64))
    return np.array(rows, dtype=np.int64).reshape(-1, cover.shape[1])


def _dp_path(grid: Lattice, cover: np.ndarray, row_arm: int | None, col_arm: int | None,
             item_value: float | None = None, crawl_cost: float = 1.0) -> list[int]:
    """The exact DP of the module docstring: the node path of most items, then fewest crawls;
    with ``item_value``, of most ``item_value`` x items - ``crawl_cost`` x crawls (the net
    energy without the reaches' muscle energy), then most items."""
    where = grid.index()
    empty = np.zeros(cover.shape[2], dtype=bool)

    def covered(arm: int | None, node: int) -> np.ndarray:
        return empty if arm is None else cover[node, arm]

    def run_before(arm: int | None, fixed: int, lo: int, hi: int, along_x: bool) -> np.ndarray:
        """Items that ``arm`` covers from the run's nodes lo..hi-1 (x run on row ``fixed`` or
        z run on column ``fixed``)."""
        seen = empty.copy()
        for v in range(lo, hi):
            n = where.get((v, fixed) if along_x else (fixed, v))
            if n is not None:
                seen |= covered(arm, n)
        return seen

    def rank(score: tuple[int, int]) -> tuple[float, ...]:
        items, minus_crawls = score
        if item_value is None:
            return (items, minus_crawls)
        return (item_value * items + crawl_cost * minus_crawls, items)

    # state: (node, kind, entry) with kind "h": row run from x = entry, column new;
    # "v": column run from z = entry, row new. value: (items, -crawls), back-pointer.
    best: dict[tuple[int, str, int], tuple[tuple[int, int], tuple | None]] = {}
    start = (0, "h", 0)
    gain0 = int((covered(row_arm, 0) | covered(col_arm, 0)).sum())
    best[start] = ((gain0, 0), None)
    for node in range(len(grid.nodes)):  # nodes are sorted by i + j: a topological order
        x, z = (int(v) for v in grid.nodes[node])
        for state in [s for s in best if s[0] == node]:
            (value, crawls), _ = best[state]
            kind, entry = state[1], state[2]
            row_entry = entry if kind == "h" else x
            col_entry = z if kind == "h" else entry
            for (dx, dz), _mask in grid.moves:
                target = where.get((x + dx, z + dz))
                if target is None:
                    continue
                if (dx, dz) == (1, 0):
                    new = (target, "h", row_entry)
                    gain = covered(row_arm, target) & ~run_before(row_arm, z, row_entry, x + 1, True)
                    gain = gain | covered(col_arm, target)
                elif (dx, dz) == (0, 1):
                    new = (target, "v", col_entry)
                    gain = covered(col_arm, target) & ~run_before(col_arm, x, col_entry, z + 1, False)
                    gain = gain | covered(row_arm, target)
                else:  # (1, 1): a new row and a new column
                    new = (target, "h", x + 1)
                    gain = covered(row_arm, target) | covered(col_arm, target)
                score = (value + int(gain.sum()), crawls - dx - dz)
                if new not in best or rank(score) > rank(best[new][0]):
                    best[new] = (score, state)
    state = max(best, key=lambda s: (rank(best[s][0]), -s[0]))
    path = []
    while state is not None:
        path.append(state[0])
        state = best[state][1]
    return path[::-1]


def _tour_path(config: ForagingConfig, grid: Lattice, cover: np.ndarray) -> np.ndarray:
    """The tour of the module docstring, as actions (S, I)."""
    where = grid.index()
    n_nodes, n_arms = len(grid.nodes), config.n_arms
    neighbours = [[(where.get((int(i + a), int(j + b))), mask) for (a, b), mask in grid.moves]
                  for i, j in grid.nodes]

    edges = [(n, m, float(mask.sum())) for n in range(n_nodes) for m, mask in neighbours[n]
             if m is not None]
    n_from, n_to, crawls = (np.array(c) for c in zip(*edges, strict=True))
    adjacency = csr_matrix((crawls, (n_from, n_to)), shape=(n_nodes, n_nodes))
    crawls_between = shortest_path(adjacency)  # (N, N) fewest crawls, inf where unreachable

    node, alive = 0, np.ones(cover.shape[2], dtype=bool)
    rows: list[np.ndarray] = []
    while len(rows) < config.max_steps and alive.any():
        need = (cover[node] & alive).any(axis=1)
        after = alive & ~cover[node][need].any(axis=0)
        worth = (cover[:, :, after]).any(axis=(1, 2))
        worth[node] = False
        dist = crawls_between[node]
        candidates = np.flatnonzero(worth & (dist > 0) & np.isfinite(dist))
        if not candidates.size and not need.any():
            break
        step, moved_to = np.zeros(n_arms, dtype=np.int64), node
        if candidates.size:
            items = cover[candidates][:, :, after].any(axis=1).sum(axis=1)
            target = candidates[np.lexsort((-items, dist[candidates]))[0]]
            back = crawls_between[:, target]
            on_path = [(-int(mask.sum()), k) for k, (m, mask) in enumerate(neighbours[node])
                       if m is not None and np.isclose(mask.sum() + back[m], back[node])]
            free = [option for option in on_path if not (neighbours[node][option[1]][1] & need).any()]
            if free or not need.any():
                k = min(free or on_path)[1]  # the most crawls in one step: fewest steps
                step = neighbours[node][k][1].astype(np.int64)
                moved_to = neighbours[node][k][0]
        alive &= ~cover[node][step == 0].any(axis=0)
        rows.append(step)
        node = moved_to
    return np.array(rows, dtype=np.int64).reshape(-1, n_arms)


def plan(config: ForagingConfig, food: np.ndarray, workspace: Region, objective: str = "food"
         ) -> OraclePlan:
    """The oracle plan of one episode with ``food`` (T, 3) (module docstring). ``objective``
    ``"food"``: most items; ``"net_energy"``: the DP maximises gamma x items - E_c x crawls
    instead (its ``exact`` still says whether its items are the relaxed food optimum); the
    tour is the same for both."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective = {objective!r} is invalid: expected one of {OBJECTIVES}")
    grid = lattice(config, food)
    cover = coverage(config, food, workspace, grid.heads)
    coverable = int(cover.any(axis=(0, 1)).sum())
    axes = [tuple(np.round(d).astype(int)) for d in config.directions]
    if set(axes) <= {(1, 0), (0, 1)} and np.allclose(config.directions, np.round(config.directions)):
        row_arm = axes.index((1, 0)) if (1, 0) in axes else None
        col_arm = axes.index((0, 1)) if (0, 1) in axes else None
        value = None if objective == "food" else config.gamma
        path = _dp_path(grid, cover, row_arm, col_arm, value, config.crawl_energy)
        actions = _actions_along(grid, cover, path)
        food_count, _ = relaxed_food(config, grid, cover, actions)
        exact = len(actions) <= config.max_steps
        if objective != "food":
            exact = exact and food_count == plan(config, food, workspace).food
        return OraclePlan(actions[:config.max_steps], food_count, coverable, exact, "dp")
    actions = _tour_path(config, grid, cover)
    food_count, _ = relaxed_food(config, grid, cover, actions)
    return OraclePlan(actions, food_count, coverable, food_count == coverable, "tour")
