"""Water at a clearance from land (:class:`ClearanceWater`), for plans a real vehicle can fly near a coast."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy import ndimage

from auv_current_env import checks

__all__ = ["ClearanceWater"]


class ClearanceWater:
    """``valid(x, y)`` eroded by a clearance: water at least ``margin`` [m] from land, for planning a route a
    real vehicle can fly near a coast (the policies' plans; the reference t* keeps the exact coast).

    The distance to land is the Euclidean distance transform of ``valid`` sampled on a raster over ``box``
    (x_min, x_max, y_min, y_max) [m] with cells of ``resolution`` [m] (default ``margin / 4``, at most 2,048
    cells along a side), interpolated bilinearly; it is accurate to about one cell. A point is water when
    ``valid`` says so and its distance to land exceeds the clearance required there,
    ``min(margin, |p - start| + c_start, |p - goal| + c_goal)``, where ``c_start`` and ``c_goal`` are half the
    start's and the goal's own distance to land: the requirement tapers to the end points so that a start (or
    a goal) closer to land than ``margin`` stays valid and the route leaves it away from the coast. Outside
    ``box`` only ``valid`` applies. :meth:`from_start` gives the same raster with another start (a re-plan).
    """

    def __init__(self, valid: Callable, box, margin: float, start, goal, resolution: float | None = None):
        margin = checks.positive("clearance", margin, "m")
        x0, x1, y0, y1 = (float(v) for v in box)
        if not (x0 < x1 and y0 < y1):
            raise ValueError(f"box must be (x_min, x_max, y_min, y_max) with x_min < x_max, y_min < y_max, got {box!r}")
        self.valid = valid
        self.margin = margin
        h = 0.25 * self.margin if resolution is None else float(resolution)
        h = max(h, max(x1 - x0, y1 - y0) / 2048.0)
        self.h = h
        self.x0 = x0 - self.margin
        self.y0 = y0 - self.margin
        nx = int(math.ceil((x1 - x0 + 2 * self.margin) / h)) + 1
        ny = int(math.ceil((y1 - y0 + 2 * self.margin) / h)) + 1
        X, Y = np.meshgrid(self.x0 + h * np.arange(nx), self.y0 + h * np.arange(ny))
        water = np.asarray(valid(X, Y), dtype=bool)
        self.distance = (ndimage.distance_transform_edt(water) * h if not water.all()
                         else np.full(water.shape, np.inf))
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self._ends()

    def _ends(self) -> None:
        self.c_start = 0.5 * float(self.distance_to_land(self.start[None, 0], self.start[None, 1])[0])
        self.c_goal = 0.5 * float(self.distance_to_land(self.goal[None, 0], self.goal[None, 1])[0])

    def from_start(self, start) -> ClearanceWater:
        """The same clearance (and raster) for a route from ``start``."""
        out = object.__new__(ClearanceWater)
        out.__dict__.update(self.__dict__)
        out.start = np.asarray(start, dtype=float)
        out._ends()
        return out

    def distance_to_land(self, x, y) -> np.ndarray:
        """Distance [m] to land, bilinear on the raster (inf off the raster)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        D = self.distance
        fx = (x - self.x0) / self.h
        fy = (y - self.y0) / self.h
        inside = (fx >= 0) & (fy >= 0) & (fx <= D.shape[1] - 1) & (fy <= D.shape[0] - 1)
        i = np.clip(np.floor(fx).astype(int), 0, D.shape[1] - 2)
        j = np.clip(np.floor(fy).astype(int), 0, D.shape[0] - 2)
        ax = np.clip(fx - i, 0.0, 1.0)
        ay = np.clip(fy - j, 0.0, 1.0)
        with np.errstate(invalid="ignore"):
            d = (1 - ay) * ((1 - ax) * D[j, i] + ax * D[j, i + 1]) \
                + ay * ((1 - ax) * D[j + 1, i] + ax * D[j + 1, i + 1])
        return np.where(inside, d, np.inf)

    def __call__(self, x, y) -> np.ndarray:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        need = np.minimum(self.margin, np.minimum(np.hypot(x - self.start[0], y - self.start[1]) + self.c_start,
                                                  np.hypot(x - self.goal[0], y - self.goal[1]) + self.c_goal))
        d = self.distance_to_land(x, y)
        return np.asarray(self.valid(x, y), dtype=bool) & ((d > need) | (need <= 0.0))
