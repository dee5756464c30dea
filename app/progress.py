"""Exploration progress for the status panel: explored area and coverage.

The explored area is the merged free space's area. Coverage (simulator
only) is the fraction of the floor the robot's footprint can reach from the
start (``robot.sim.truth.reachable_floor``, computed once when the page
starts) that lies inside the merged free space, by the same rule as the
headless report (``robot.runtime.explore_eval``): each reachable cell's
centre is looked up in the free-space raster. The free space is in the
model frame, which equals the odometry frame at the start; the reachable
cells are moved into it with the display's world-from-odometry pose (the
identity for the simulator, whose odometry starts at the true pose).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robot.core.geometry import SE2
from robot.mapping.free_space import FreeSpace
from robot.runtime.snapshot import Snapshot
from robot.sim import truth
from robot.sim.world import World


@dataclass(frozen=True)
class Progress:
    """How far the exploration has got."""

    area_m2: float
    """Area of the merged free space, m^2."""
    coverage: float | None
    """Fraction of the reachable floor inside the merged free space, 0..1
    (None without ground truth: on hardware)."""
    reachable_m2: float | None
    """Area of the reachable floor, m^2 (None on hardware)."""

    def text(self) -> str:
        """One line for the status panel."""
        line = f"{self.area_m2:.1f} m² explored"
        if self.coverage is not None and self.reachable_m2 is not None:
            line += (
                f", coverage {100.0 * self.coverage:.1f} % "
                f"of {self.reachable_m2:.0f} m² reachable floor"
            )
        return line


def lookup_free(free: FreeSpace, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each model-frame point (K, 2) lies in the merged free space."""
    h, w = free.shape
    j = np.floor((xy[:, 0] - free.origin[0]) / free.resolution).astype(np.int64)
    i = np.floor((xy[:, 1] - free.origin[1]) / free.resolution).astype(np.int64)
    ok = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    out = np.zeros(len(xy), dtype=bool)
    out[ok] = free.free[i[ok], j[ok]]
    return out


class ExploreProgress:
    """Measures the newest free space; one measurement per free-space output."""

    stage = "free_space"
    """Layer name of the merged free space."""

    def __init__(
        self, world: World | None, radius: float, resolution: float, body_height: float
    ) -> None:
        self._world_xy: NDArray[np.float64] | None = None
        self._cell_m2 = 0.0
        self.reachable_m2: float | None = None
        if world is not None:
            reach = truth.reachable_floor(world, radius, resolution, body_height)
            mask = np.asarray(reach.cells) == 0
            i, j = np.nonzero(mask)
            ox, oy = reach.origin[0], reach.origin[1]
            self._world_xy = np.column_stack(
                [ox + (j + 0.5) * reach.resolution, oy + (i + 0.5) * reach.resolution]
            )
            self._cell_m2 = reach.resolution**2
            self.reachable_m2 = float(len(i)) * self._cell_m2
        self._frame: SE2 | None = None
        self._model_xy: NDArray[np.float64] | None = None
        self._free: FreeSpace | None = None
        self._last: Progress | None = None

    def measure(self, free: FreeSpace, world_from_model: SE2) -> Progress:
        """Explored area (and coverage in the simulator) of ``free``."""
        if free is self._free and self._last is not None and world_from_model == self._frame:
            return self._last
        coverage = None
        if self._world_xy is not None and self.reachable_m2:
            if world_from_model != self._frame or self._model_xy is None:
                self._model_xy = world_from_model.inverse().apply(self._world_xy)
                self._frame = world_from_model
            inside = lookup_free(free, self._model_xy)
            coverage = float(np.count_nonzero(inside)) * self._cell_m2 / self.reachable_m2
        self._free = free
        self._last = Progress(free.area_m2, coverage, self.reachable_m2)
        return self._last

    def line(self, snap: Snapshot | None, world_from_model: SE2 | None) -> str:
        """The status line for ``snap`` ('' when it has no free space)."""
        if snap is None:
            return ""
        free = snap.layers.get(self.stage)
        if not isinstance(free, FreeSpace):
            return ""
        return self.measure(free, world_from_model or SE2()).text()
