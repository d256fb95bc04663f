"""The workspace W and the attention space V of docs/model.md 2, in the arm's frame and in arm lengths L0.

x runs forward along the straight arm, y up, the base at the origin. W is the set of static tips
reachable with admissible activations (every muscle in [0, 1] along the arm); V is W scaled by 2
about the base (the paper's "twice the workspace distance"): food in W can be reached, food in V
is observed.

How W is built (:func:`build_workspace`, deterministic from its seed):

1. :func:`~octobench.control.tip_sampling.sample_reachable_tips` solves the static map for a
   mixture of activation families that covers the reachable set, its extremes included; every
   other tip is reflected in y (LM1 <-> LM2 mirrors the arm).
2. The cells of a square grid (side ``cell`` L0) that contain a tip are marked, the grid is made
   exactly symmetric in y, closed morphologically with a disc of ``closing`` cells (bridging the
   gaps between sparse samples near the boundary) and its holes are filled.

So W is a union of grid cells, an outer approximation of the true set by at most about one cell.
The cell indices of a point are ``floor(x / cell)``, ``floor(y / cell)``; V shares the grid with a
cell twice as large, so ``V.contains(p) == W.contains(p / 2)`` holds bit for bit.

The shipped ``octobench/data/workspace.npz`` is rebuilt by ``build_workspace().save(path)`` (the
defaults are the shipped parameters). It records a hash of the :class:`ArmConfig` fields the static
map reads (:data:`STATIC_FIELDS`): changing the damping, the drag or ``dt`` keeps W, changing the
geometry, the stiffness or the muscles needs a rebuild, and loading then raises.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import json
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import numpy as np

from octobench.control.tip_sampling import sample_reachable_tips
from octobench.files import atomic_path, load_versioned
from octobench.sim import ArmConfig

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: The ArmConfig fields the static map depends on; the config hash covers exactly these.
STATIC_FIELDS = ("length", "n_elements", "base_radius", "tip_radius", "youngs_modulus",
                 "lm_max_force", "tm_max_force", "muscle_offset_ratio")
#: Build parameters of the shipped workspace (also the defaults of :func:`build_workspace`).
DEFAULT_SEED = 0
DEFAULT_N_SAMPLES = 500_000
DEFAULT_CELL = 0.01
DEFAULT_CLOSING = 2
_FORMAT_VERSION = 1


class WorkspaceFileError(ValueError):
    """A workspace file is unreadable or was built for another arm."""


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as f:
        return {name: f[name] for name in f.files}


def config_hash(config: ArmConfig) -> str:
    """sha256 (hex) of the :data:`STATIC_FIELDS` of ``config``."""
    return hashlib.sha256(_static_fields_json(config).encode()).hexdigest()


def _static_fields_json(config: ArmConfig) -> str:
    values = dataclasses.asdict(config)
    return json.dumps({name: repr(values[name]) for name in STATIC_FIELDS}, sort_keys=True)


# ---- sampling -------------------------------------------------------------------------------------
# ---- grid morphology (numpy only) -----------------------------------------------------------------
def _disc(radius: int) -> list[tuple[int, int]]:
    r = np.arange(-radius, radius + 1)
    return [(int(i), int(j)) for i in r for j in r if i * i + j * j <= radius * radius]


def _dilate(grid: np.ndarray, offsets: list[tuple[int, int]]) -> np.ndarray:
    """Binary dilation (cells beyond the border count as empty)."""
    r = max(max(abs(i), abs(j)) for i, j in offsets)
    padded = np.pad(grid, r)
    out = np.zeros_like(grid)
    nx, ny = grid.shape
    for i, j in offsets:
        out |= padded[r + i:r + i + nx, r + j:r + j + ny]
    return out


def _close(grid: np.ndarray, radius: int) -> np.ndarray:
    """Morphological closing (dilation then erosion) with a disc of ``radius`` cells."""
    if radius == 0:
        return grid
    disc = _disc(radius)
    return ~_dilate(~_dilate(grid, disc), disc)


def _fill_holes(grid: np.ndarray) -> np.ndarray:
    """Mark every empty region not connected (4-neighbours) to the border."""
    empty = ~grid
    outside = np.zeros_like(grid)
    outside[[0, -1], :] = empty[[0, -1], :]
    outside[:, [0, -1]] |= empty[:, [0, -1]]
    cross = [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)]
    while True:
        grown = _dilate(outside, cross) & empty
        if np.array_equal(grown, outside):
            return ~outside
        outside = grown


def occupancy_grid(tips: np.ndarray, cell: float, closing: int) -> tuple[np.ndarray, np.ndarray]:
    """(grid (nx, ny) bool, origin_index (2,) int) of the cells holding ``tips`` (L0), mirrored in
    y (rows j and ny - 1 - j), closed and hole-filled; cell (a, b) spans origin + (a, b) cells."""
    idx = np.floor(tips / cell).astype(np.int64)
    pad = closing + 2
    i0 = int(idx[:, 0].min()) - pad
    half = int(max(idx[:, 1].max() + 1, -idx[:, 1].min())) + pad
    nx = int(idx[:, 0].max()) + pad + 1 - i0
    grid = np.zeros((nx, 2 * half), dtype=bool)
    grid[idx[:, 0] - i0, idx[:, 1] + half] = True
    grid |= grid[:, ::-1]
    grid = _fill_holes(_close(grid, closing))
    return grid, np.array([i0, -half], dtype=np.int64)


# ---- the workspace --------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Workspace:
    """A region of the arm's plane (L0, arm frame) as a union of grid cells: W or V.

    Build with :func:`build_workspace`, load with :meth:`load` or :func:`default_workspace`.
    """

    grid: np.ndarray
    """(nx, ny) bool: cell (a, b) is inside; it spans [(i0 + a) cell, (i0 + a + 1) cell) in x and
    likewise in y, with (i0, j0) = ``origin_index``."""
    origin_index: np.ndarray
    """(2,) int64: integer cell coordinates of cell (0, 0)."""
    cell: float
    """Cell side (L0)."""
    config_hash: str
    """:func:`config_hash` of the arm it was built for."""
    config_fields: str = ""
    """JSON of the :data:`STATIC_FIELDS` it was built for (for error messages)."""
    seed: int = DEFAULT_SEED
    n_samples: int = DEFAULT_N_SAMPLES
    closing: int = DEFAULT_CLOSING
    scale: float = 1.0
    """1 for W; 2 for the attention space V (the same grid with cells twice as large)."""

    def __post_init__(self) -> None:
        grid = np.array(self.grid, dtype=bool)
        origin = np.array(self.origin_index, dtype=np.int64)
        if grid.ndim != 2 or origin.shape != (2,):
            raise ValueError(f"grid must be 2-D and origin_index (2,), got {grid.shape}, {origin.shape}")
        if not (np.isfinite(self.cell) and self.cell > 0):
            raise ValueError(f"cell = {self.cell!r} must be a finite number > 0")
        grid.flags.writeable = False
        origin.flags.writeable = False
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "origin_index", origin)

    # ---- queries ----
    def contains(self, points: np.ndarray) -> np.ndarray:
        """Bool array of shape (...) for points (..., 2) in L0 (arm frame)."""
        p = np.asarray(points, dtype=np.float64)
        if p.shape[-1:] != (2,):
            raise ValueError(f"points must have shape (..., 2), got {p.shape}")
        with np.errstate(invalid="ignore"):
            idx = np.floor(p / self.cell)
        ok = np.all(np.isfinite(idx), axis=-1)
        idx = np.clip(np.where(ok[..., None], idx, 0.0), -2.0**52, 2.0**52)  # no int overflow
        idx = idx.astype(np.int64) - self.origin_index
        nx, ny = self.grid.shape
        ok &= (idx[..., 0] >= 0) & (idx[..., 0] < nx) & (idx[..., 1] >= 0) & (idx[..., 1] < ny)
        a = np.where(ok, idx[..., 0], 0)
        b = np.where(ok, idx[..., 1], 0)
        return ok & self.grid[a, b]

    def attention(self) -> Workspace:
        """V: this region scaled by 2 about the base (``V.contains(p) == self.contains(p / 2)``)."""
        return dataclasses.replace(self, cell=2.0 * self.cell, scale=2.0 * self.scale)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) in L0 of the cells inside."""
        a, b = np.nonzero(self.grid)
        x = (self.origin_index[0] + np.array([a.min(), a.max() + 1])) * self.cell
        y = (self.origin_index[1] + np.array([b.min(), b.max() + 1])) * self.cell
        return float(x[0]), float(x[1]), float(y[0]), float(y[1])

    @property
    def area(self) -> float:
        """Area in L0^2."""
        return float(self.grid.sum()) * self.cell**2

    def sample_uniform(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, 2) points uniform over the region (L0): a cell uniformly among the inside cells,
        then a point uniformly in it (kept 1e-6 cell from its edges so it rounds into that cell).
        Exactly the rejection sampler's distribution, with a fixed number of draws."""
        cells = np.argwhere(self.grid)
        pick = cells[rng.integers(0, len(cells), n)] + self.origin_index
        u = 1e-6 + (1.0 - 2e-6) * rng.random((n, 2))
        return (pick + u) * self.cell

    def boundary(self) -> list[np.ndarray]:
        """Closed outlines (k, 2) in L0: the 0.5 contour of the grid sampled at the cell centres
        (within half a cell of the cell edges); for plotting."""
        import contourpy  # matplotlib's contouring engine

        z = np.pad(self.grid.astype(np.float64), 1)
        i = (self.origin_index[0] - 1 + np.arange(z.shape[0]) + 0.5) * self.cell
        j = (self.origin_index[1] - 1 + np.arange(z.shape[1]) + 0.5) * self.cell
        return [np.asarray(line) for line in
                contourpy.contour_generator(i, j, z.T, line_type="Separate").lines(0.5)]

    # ---- persistence ----
    def save(self, path: str | os.PathLike | BinaryIO) -> None:
        """Write W (``scale`` 1 only) to ``path`` as a compressed .npz with the bits packed
        (atomically)."""
        if self.scale != 1.0:
            raise ValueError("save the workspace W, not a scaled copy (attention() rebuilds V)")
        arrays = dict(format_version=_FORMAT_VERSION, grid_bits=np.packbits(self.grid),
                      grid_shape=np.array(self.grid.shape), origin_index=self.origin_index,
                      cell=self.cell, config_hash=self.config_hash,
                      config_fields=self.config_fields, seed=self.seed,
                      n_samples=self.n_samples, closing=self.closing)
        if hasattr(path, "write"):  # an open binary file
            np.savez_compressed(path, **arrays)
            return
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    @classmethod
    def load(cls, path: str | os.PathLike, config: ArmConfig | None = None) -> Workspace:
        """Read a file written by :meth:`save`, checking it was built for ``config`` (default
        ``ArmConfig()``); raises :class:`WorkspaceFileError` otherwise or if the file is missing
        or corrupt (rebuild it with ``build_workspace(...).save(path)``)."""
        config = config or ArmConfig()
        f = load_versioned(path, _read_npz, what="workspace file", version=_FORMAT_VERSION,
                           error=WorkspaceFileError)
        try:
            shape = tuple(int(v) for v in f["grid_shape"])
            grid = np.unpackbits(f["grid_bits"], count=shape[0] * shape[1]).reshape(shape)
            ws = cls(grid=grid.astype(bool), origin_index=f["origin_index"],
                     cell=float(f["cell"]), config_hash=str(f["config_hash"]),
                     config_fields=str(f["config_fields"]), seed=int(f["seed"]),
                     n_samples=int(f["n_samples"]), closing=int(f["closing"]))
        except (KeyError, ValueError, TypeError) as exc:
            raise WorkspaceFileError(
                f"workspace file {os.fspath(path)!r} is corrupt or not a workspace file: {exc}; "
                "rebuild it with build_workspace(...).save(path)") from exc
        wanted = config_hash(config)
        if ws.config_hash != wanted:
            raise WorkspaceFileError(
                f"workspace file {os.fspath(path)!r} was built for arm config hash "
                f"{ws.config_hash[:12]} ({ws.config_fields}) but the requested config has hash "
                f"{wanted[:12]} ({_static_fields_json(config)}); rebuild it with "
                "build_workspace(config).save(path)")
        return ws


def build_workspace(config: ArmConfig | None = None, seed: int = DEFAULT_SEED,
                    n_samples: int = DEFAULT_N_SAMPLES, cell: float = DEFAULT_CELL,
                    closing: int = DEFAULT_CLOSING) -> Workspace:
    """W of ``config`` (default ``ArmConfig()``), rebuilt deterministically; the defaults are the
    parameters of the shipped file (about 5 s of CPU: 500,000 static solves)."""
    config = config or ArmConfig()
    if not (np.isfinite(cell) and cell > 0):
        raise ValueError(f"cell = {cell!r} must be a finite number > 0 (L0)")
    if not (isinstance(closing, int) and closing >= 0):
        raise ValueError(f"closing = {closing!r} must be an integer >= 0 (cells)")
    tips = sample_reachable_tips(config, n_samples, seed)
    grid, origin = occupancy_grid(tips, cell, closing)
    return Workspace(grid=grid, origin_index=origin, cell=float(cell), config_hash=config_hash(config),
                     config_fields=_static_fields_json(config), seed=seed, n_samples=n_samples,
                     closing=closing)


def default_workspace_path() -> importlib.resources.abc.Traversable:
    """The shipped ``octobench/data/workspace.npz``."""
    return importlib.resources.files("octobench") / "data" / "workspace.npz"


@lru_cache(maxsize=1)
def default_workspace() -> Workspace:
    """W of the default arm, loaded from the shipped file (cached; the object is immutable)."""
    with importlib.resources.as_file(default_workspace_path()) as path:
        return Workspace.load(path)


# ---- plotting -------------------------------------------------------------------------------------
def plot_workspace(workspace: Workspace, ax: Axes | None = None,
                   samples: np.ndarray | None = None) -> Figure:
    """W and V outlines in L0 with the arm at rest from (0, 0) to (1, 0); ``samples`` (n, 2) L0
    (e.g. :func:`~octobench.control.tip_sampling.sample_reachable_tips`) are drawn as dots under them."""
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=(6.0, 5.0), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    blue, orange, grey = "#0173b2", "#de8f05", "#555555"  # seaborn "colorblind"
    if samples is not None:
        ax.scatter(samples[:, 0], samples[:, 1], s=0.2, color=grey, alpha=0.3, linewidths=0,
                   rasterized=True, label="sampled tips")
    for region, color, name in ((workspace, blue, "workspace W"),
                                (workspace.attention(), orange, "attention space V (2 W)")):
        for k, line in enumerate(region.boundary()):
            ax.plot(line[:, 0], line[:, 1], color=color, lw=1.5, label=name if k == 0 else None)
    ax.plot([0.0, 1.0], [0.0, 0.0], color="black", lw=4, solid_capstyle="round", label="arm at rest")
    ax.plot([0.0], [0.0], "o", color="black", ms=6)
    ax.set(xlabel="x (L0, forward)", ylabel="y (L0, up)", aspect="equal",
           title=f"workspace (cell {workspace.cell:g} L0, {workspace.n_samples:,} samples)")
    ax.grid(True, color="#e5e5e5", lw=0.6)
    ax.set_axisbelow(True)
    x_min, x_max, y_min, y_max = workspace.attention().extent
    pad = 0.05 * (x_max - x_min)
    ax.set(xlim=(x_min - pad, x_max + pad), ylim=(y_min - pad, y_max + 0.2 * (y_max - y_min)))
    ax.legend(loc="upper center", ncols=2, fontsize=8, frameon=False, markerscale=15)
    return fig
