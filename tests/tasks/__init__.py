"""Shared helpers of the task tests."""

import numpy as np


class Box:
    """A rectangle [x0, x1] x [y0, y1] of the arm's plane (L0): a stand-in for W or V."""

    def __init__(self, x0, x1, y0, y1):
        self.extent = (x0, x1, y0, y1)

    def contains(self, points):
        p = np.asarray(points)
        x0, x1, y0, y1 = self.extent
        return (p[..., 0] >= x0) & (p[..., 0] <= x1) & (p[..., 1] >= y0) & (p[..., 1] <= y1)
