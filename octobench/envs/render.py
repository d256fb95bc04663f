"""`Renderer`: frames of one episode row of a :class:`~octobench.envs.core.ForagingBatch`.

Layout (all lengths in L0):

- left, a top view of the horizontal plane (x to the right, z up): the arena polygon (or, when
  the arena is unbounded, a window that follows the head in steps of 1 L0), the head, each arm
  as a segment from the head along d_i as long as the forward extent of its current shape (a
  crawling arm appears extended by Delta_r), the uncollected food coloured by height and the
  collected food faded;
- right, one side view per arm of its own vertical plane (forward, height), base at (0, 0): its
  centreline after the last step, the workspace W (solid) and attention space V (dashed)
  outlines, and the uncollected food of that plane coloured by height. The view spans W's
  heights (food never lies higher) and V's forward range; its caption gives the arm's last
  action and how many items lie in its plane and in V. Side views sit in 2 columns (1 for one
  arm); every 4 arms beyond the first 4 add a row of figure height.

The title gives the step, the food collected and the return so far (``task.episode``).

The figure is built once with a fixed size (10 x 4 in at 80 dpi, 800 x 320 pixels, per 4 arms),
so every frame of an env has the same shape. Frames are drawn with matplotlib's Agg canvas,
outside pyplot's global state, by blitting: the static parts (axes, ticks, outlines, arena) are
drawn once and cached; a frame restores them and draws only the changing artists. The cache is
redrawn when the top-view window moves (unbounded arena). ``human=True`` also shows every frame
in a pyplot window; on a non-interactive backend (Agg, headless) that display is a no-op.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PatchCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from octobench.tasks import CIRCLE, NO_SECTION
from octobench.tasks.obstacles import SPHERE

if TYPE_CHECKING:
    from octobench.envs.core import ForagingBatch

#: Figure size (inches) per 4 arms and resolution: 800 x 320 pixels per 4 arms.
FIGSIZE = (10.0, 4.0)
DPI = 80
#: Arms per figure row of height ``FIGSIZE[1]``.
ARMS_PER_ROW = 4
#: Half-width (L0) of the top-view window around the head when the arena is unbounded.
WINDOW_HALF_WIDTH = 3.0
#: The window's centre is the head rounded to a multiple of this (L0), so the window (and the
#: cached background with its ticks) moves only every few crawls.
WINDOW_SNAP = 1.0
#: Margin (L0) around the arena polygon and around the side views' range.
MARGIN = 0.3
SIDE_MARGIN = 0.15
FOOD_CMAP = "viridis"
#: seaborn "colorblind" colours, one per arm.
ARM_COLOURS = ("#0173b2", "#de8f05", "#029e73", "#cc78bc", "#d55e00", "#ca9161", "#fbafe4", "#949494")
W_COLOUR, V_COLOUR = "#555555", "#999999"
ACTION_NAMES = ("reach all", "crawl")
OBSTACLE_COLOUR = "#9a9a9a"


class Renderer:
    """Draws episode row ``row`` of ``batch`` as an (H, W, 3) uint8 RGB frame.

    Args:
        batch: the episodes to draw (read only).
        human: also show each frame in a pyplot window.
    """

    def __init__(self, batch: ForagingBatch, human: bool = False) -> None:
        self.batch = batch
        self.human = human
        cfg = batch.config
        self.n_arms = cfg.n_arms
        self.directions = cfg.directions
        self.fig_rows = -(-self.n_arms // ARMS_PER_ROW)
        self.figure = Figure(figsize=(FIGSIZE[0], FIGSIZE[1] * self.fig_rows), dpi=DPI)
        self.canvas = FigureCanvasAgg(self.figure)
        self.norm = Normalize(0.0, batch.workspace.extent[3])
        self._arena = None if cfg.arena is None else np.asarray(cfg.arena, dtype=np.float64)
        self._dynamic: list[Artist] = []
        self._background = None
        self._window = None  # human mode: (pyplot figure, its image)
        self._build_top_view()
        self._build_side_views()

    # ---- construction (once) ---------------------------------------------------------------
    def _animated(self, artist: Artist) -> Artist:
        """Mark ``artist`` as changing per frame: left out of the cached background."""
        artist.set_animated(True)
        self._dynamic.append(artist)
        return artist

    def _build_top_view(self) -> None:
        fig, rows = self.figure, self.fig_rows
        self._grid = fig.add_gridspec(1, 2, width_ratios=(4.2, 5.8), left=0.055, right=0.99,
                                      bottom=0.11 / rows, top=1.0 - 0.13 / rows, wspace=0.22)
        ax = fig.add_subplot(self._grid[0, 0])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (L0)", fontsize=8, labelpad=1)
        ax.set_ylabel("z (L0)", fontsize=8, labelpad=1)
        ax.tick_params(labelsize=7, pad=1)
        ax.grid(True, lw=0.3, alpha=0.4)
        if self._arena is not None:
            closed = np.vstack([self._arena, self._arena[:1]])
            ax.plot(closed[:, 0], closed[:, 1], color="black", lw=1.2)
            lo, hi = self._arena.min(axis=0) - MARGIN, self._arena.max(axis=0) + MARGIN
            half, centre = 0.5 * float(np.max(hi - lo)), 0.5 * (lo + hi)
            ax.set_xlim(centre[0] - half, centre[0] + half)
            ax.set_ylim(centre[1] - half, centre[1] + half)
        self.footprints = self._obstacle_artist(ax)
        none = np.zeros(0)  # the changing artists are drawn in creation order: arms under food
        self.arms = [self._animated(ax.plot([], [], color=self._colour(i), lw=2.5, zorder=2,
                                            solid_capstyle="round")[0])
                     for i in range(self.n_arms)]
        self.eaten = self._animated(ax.scatter(none, none, s=10, color="#bbbbbb", alpha=0.5,
                                               linewidths=0, zorder=3))
        self.food = self._animated(ax.scatter(none, none, s=16, c=none, cmap=FOOD_CMAP,
                                              norm=self.norm, edgecolors="black", linewidths=0.3,
                                              zorder=4))
        self.head = self._animated(ax.plot([], [], "o", color="black", ms=7, zorder=5)[0])
        bar = fig.colorbar(self.food, ax=ax, fraction=0.045, pad=0.02)
        bar.set_label("food height (L0)", fontsize=7, labelpad=1)
        bar.ax.tick_params(labelsize=6, pad=1)
        self.top = ax
        self.title = self._animated(fig.text(0.5, 1.0 - 0.02 / rows, "", ha="center", va="top",
                                             fontsize=10))

    def _build_side_views(self) -> None:
        batch = self.batch
        cols = 1 if self.n_arms == 1 else 2
        rows = -(-self.n_arms // cols)
        sub = self._grid[0, 1].subgridspec(rows, cols, wspace=0.1, hspace=0.45)
        w, v = batch.workspace.extent, batch.attention.extent
        xlim = (w[0] - SIDE_MARGIN, v[1] + SIDE_MARGIN)
        ylim = (w[2] - SIDE_MARGIN, w[3] + SIDE_MARGIN)
        w_lines = [line[::2] for line in batch.workspace.boundary()]
        v_lines = [line[::2] for line in batch.attention.boundary()]
        self.sides, self.shapes, self.side_food, self.captions = [], [], [], []
        self.side_obstacles: list[PatchCollection | None] = []
        for i in range(self.n_arms):
            r, c = divmod(i, cols)
            ax = self.figure.add_subplot(sub[r, c])
            for line in w_lines:
                ax.plot(line[:, 0], line[:, 1], color=W_COLOUR, lw=0.8)
            for line in v_lines:
                ax.plot(line[:, 0], line[:, 1], color=V_COLOUR, lw=0.8, ls="--")
            ax.axhline(0.0, color="#dddddd", lw=0.5, zorder=0)
            ax.plot([0.0], [0.0], "s", color="black", ms=4, zorder=4)
            ax.set(xlim=xlim, ylim=ylim)
            ax.set_aspect("equal", adjustable="box")
            ax.tick_params(labelsize=6, pad=1)
            if r == rows - 1:
                ax.set_xlabel("forward (L0)", fontsize=7, labelpad=1)
            if c == 0:
                ax.set_ylabel("height (L0)", fontsize=7, labelpad=1)
            self.side_obstacles.append(self._obstacle_artist(ax))
            self.side_food.append(self._animated(ax.scatter(
                np.zeros(0), np.zeros(0), s=14, c=np.zeros(0), cmap=FOOD_CMAP, norm=self.norm,
                edgecolors="black", linewidths=0.3, zorder=3)))
            self.shapes.append(self._animated(ax.plot([], [], color=self._colour(i), lw=2.0,
                                                      zorder=5)[0]))
            self.captions.append(self._animated(ax.text(0.0, 1.03, "", transform=ax.transAxes,
                                                        fontsize=7, va="bottom", ha="left")))
            self.sides.append(ax)

    def _obstacle_artist(self, ax) -> PatchCollection | None:
        """Obstacle envs: a grey patch collection updated per frame (footprints or sections)."""
        if not self.batch.config.n_obstacles:
            return None
        return self._animated(ax.add_collection(PatchCollection([], color=OBSTACLE_COLOUR,
                                                                zorder=1)))

    def _colour(self, i: int) -> str:
        return ARM_COLOURS[i % len(ARM_COLOURS)]

    # ---- a frame -----------------------------------------------------------------------------
    def draw(self, row: int = 0) -> np.ndarray:
        """Update the artists to episode ``row`` and return the frame, (H, W, 3) uint8."""
        batch = self.batch
        if not (isinstance(row, (int, np.integer)) and 0 <= row < batch.num_envs):
            raise IndexError(f"row = {row!r} is invalid: expected an integer in [0, {batch.num_envs})")
        self._update_top_view(row)
        self._update_side_views(row)
        task, total = batch.task, batch.task.food.shape[1]
        self.title.set_text(
            f"step {task.steps[row]}/{task.config.max_steps}    "
            f"food {total - int(task.alive[row].sum())}/{total}    "
            f"return {task.episode['return'][row]:.2f}")
        frame = self._blit()
        if self.human:
            self._show(frame)
        return frame

    def _update_top_view(self, row: int) -> None:
        task = self.batch.task
        head = task.head[row]
        food, alive = task.food[row], task.alive[row]
        tips = self.batch.shapes[row, :, 0, -1]
        self.head.set_data([head[0]], [head[1]])
        for i, line in enumerate(self.arms):
            end = head + tips[i] * self.directions[i]
            line.set_data([head[0], end[0]], [head[1], end[1]])
        self.food.set_offsets(food[alive][:, (0, 2)])
        self.food.set_array(food[alive, 1])
        self.eaten.set_offsets(food[~alive][:, (0, 2)])
        if self.footprints is not None:
            obstacles = task.obstacles
            self.footprints.set_paths([
                Circle((c[0], c[2]), h[0]) if kind == SPHERE else
                Rectangle((c[0] - h[0], c[2] - h[2]), 2 * h[0], 2 * h[2])
                for kind, c, h in zip(obstacles.shape[row], obstacles.centre[row],
                                      obstacles.half_size[row], strict=True)])
        if self._arena is None:  # centred on the head snapped to WINDOW_SNAP: fewer redraws
            centre = WINDOW_SNAP * np.round(head / WINDOW_SNAP)
            xlim = (centre[0] - WINDOW_HALF_WIDTH, centre[0] + WINDOW_HALF_WIDTH)
            ylim = (centre[1] - WINDOW_HALF_WIDTH, centre[1] + WINDOW_HALF_WIDTH)
            if not (np.allclose(self.top.get_xlim(), xlim) and np.allclose(self.top.get_ylim(), ylim)):
                self.top.set(xlim=xlim, ylim=ylim)
                self._background = None  # the ticks moved: redraw the static parts

    def _update_side_views(self, row: int) -> None:
        batch, task = self.batch, self.batch.task
        forward, height, in_plane = task.arm_coordinates()
        started = task.steps[row] > 0
        sections = task.sections()[row] if self.batch.config.n_obstacles else None
        for i in range(self.n_arms):
            if sections is not None:
                self.side_obstacles[i].set_paths([
                    Circle((p[1], p[2]), p[3]) if p[0] == CIRCLE else
                    Rectangle((p[1], p[3]), p[2] - p[1], p[4] - p[3])
                    for p in sections[i] if p[0] != NO_SECTION])
            shape = batch.shapes[row, i]
            self.shapes[i].set_data(shape[0], shape[1])
            mask = in_plane[row, i]
            points = np.stack([forward[row, i, mask], height[row, i, mask]], axis=-1)
            self.side_food[i].set_offsets(points)
            self.side_food[i].set_array(points[:, 1])
            seen = int(batch.attention.contains(points).sum())
            action = ACTION_NAMES[int(task.prev_actions[row, i])] if started else "start"
            self.captions[i].set_text(
                f"arm_{i} ({batch.config.arm_directions_deg[i]:g}\N{DEGREE SIGN}): {action}; "
                f"{int(mask.sum())} in plane, {seen} in V")

    def _blit(self) -> np.ndarray:
        """Restore the cached static parts (drawing them first if stale), draw the changing
        artists over them and return the RGB buffer."""
        if self._background is None:
            self.canvas.draw()  # animated artists are left out
            self._background = self.canvas.copy_from_bbox(self.figure.bbox)
        else:
            self.canvas.restore_region(self._background)
        renderer = self.canvas.get_renderer()
        for artist in self._dynamic:
            artist.draw(renderer)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def _show(self, frame: np.ndarray) -> None:
        """Show ``frame`` in a pyplot window (only interactive backends pause to paint it)."""
        import matplotlib
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            fig = plt.figure("octobench", figsize=self.figure.get_size_inches(), dpi=DPI)
            ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
            ax.set_axis_off()
            self._window = (fig, ax.imshow(frame))
        fig, image = self._window
        image.set_data(frame)
        fig.canvas.draw_idle()
        if _interactive(matplotlib.get_backend()):
            plt.pause(0.001)

    def close(self) -> None:
        """Close the pyplot window, if any (the renderer can still draw afterwards)."""
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None


def _interactive(backend: str) -> bool:
    """Whether pyplot can show windows with ``backend`` (False for Agg, PDF, SVG, ...)."""
    try:
        from matplotlib.backends import BackendFilter, backend_registry
    except ImportError:  # matplotlib < 3.9
        from matplotlib import rcsetup

        return backend.lower() not in [b.lower() for b in rcsetup.non_interactive_bk]
    return backend.lower() not in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)
