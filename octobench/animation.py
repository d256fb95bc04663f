"""Animations written to disk: RGB frames as a .gif (Pillow) or an .mp4 (matplotlib's ffmpeg
writer), atomically through :mod:`octobench.files`. Imports nothing heavy until it writes, so
every layer may use it (the episode renderer in bench, the reflex demo in validation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from octobench.files import atomic_path

SUFFIXES = (".gif", ".mp4")


def write_frames(out: Path, frames: list[np.ndarray], fps: float) -> None:
    """Write RGB ``frames`` as a .gif or .mp4 at ``out``, atomically (temporary file, rename)."""
    with atomic_path(out) as tmp:
        if out.suffix.lower() == ".gif":
            _write_gif(tmp, frames, fps)
        else:
            _write_mp4(tmp, frames, fps)


def _write_gif(path: Path, frames: list[np.ndarray], fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000.0 / fps), loop=0)


def _write_mp4(path: Path, frames: list[np.ndarray], fps: float) -> None:
    from matplotlib.animation import FFMpegWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    height, width = frames[0].shape[:2]
    dpi = 80
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    image = ax.imshow(frames[0], interpolation="none")
    writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    with writer.saving(fig, str(path), dpi):
        for frame in frames:
            image.set_data(frame)
            writer.grab_frame()
