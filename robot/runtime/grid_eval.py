"""Quality of the occupancy grid against the simulator's true map.

Truth is :func:`robot.sim.truth.true_occupancy` at the grid's resolution for
the band the robot can hit (floor to ``body.height``), people included.
Cells are compared at their centres; "within one cell" means the 3 x 3
neighbourhood.

- precision: of the grid's occupied cells inside the building, the fraction
  within one cell of a truly occupied cell. Occupied cells where the true map
  is unknown (outside the building, or beyond the true map) and not within
  one cell of a true obstacle are left out and counted separately
  (``grid_occupied_outside``): nothing can be known or driven there.
- seen: a true cell is *seen* when it lay in the true view of a sensor set:
  along a reference-camera column's ray from the camera, within the radial
  map's range limit (``perception.radial_map.max_range``), up to and
  including the first true obstacle surface in the collision band (half a
  cell into it), from the true pose. It is computed from the renderer's true
  depth every ``headless.truth_every`` sensor sets with the radial map's own
  rules (height band, range limit, robust column maximum) on noise-free
  disparities. Cells behind a surface, inside an obstacle or never in view
  are not seen.
- recall: of the seen truly occupied cells, the fraction within one cell of
  an occupied grid cell.
- missed obstacles: of the seen truly occupied cells, the fraction the grid
  marks free (the cell itself, no tolerance).

The robot builds its grid in the grid frame (the odometry frame corrected by
the wall model's heading and/or the scan matcher, see
:mod:`robot.mapping.occupancy`), the truth lives in the world frame; the two
coincide at the start and drift apart with what the corrections miss (the
simulator's odometry alone drifts by about 3.5 deg of heading per metre
driven). ``grid_precision``, ``grid_recall`` and ``grid_missed_obstacles``
score the robot's own grid as it stands and so include the drift. To
separate mapping quality from drift the evaluator builds a parallel grid from
the same radial maps at the true poses and reports it under the same names
with ``_true_pose`` appended.

Diagnostics (``grid_diagnostics``): a wall's face lies half its thickness
from its centre line, which need not be on a cell boundary: the cell a face
cuts by a centimetre or two is occupied in the true map though nearly all of
it is free floor the cameras see (the hallway's 12 cm walls on the cell
grid: 1 cm of each 5 cm cell along them), and the renderer draws door leaves
as planes on their centre lines, while the true map gives them their
thickness. The same scores against a true map with zero-thickness walls and
leaves (``thin_walls``) show the mapping without those cells.
``recall_by_view_m`` splits the true-pose recall by the nearest distance a
seen obstacle cell was viewed from. When the wall model runs, ``model_pose``
scores a third grid built at its corrected pose (the model frame equals the
odometry frame at the start); ``odometry_pose`` scores one built at the raw
odometry pose (what the grid would be without any correction).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.core.geometry import SE2
from robot.core.gridmap import GridMap
from robot.mapping.occupancy import OccupancyGrid, OccupancyMapper
from robot.mapping.walls import WallModel
from robot.perception.radial_map import RadialMap, RayTable, compute_radial_map
from robot.runtime.build import Assembly
from robot.runtime.snapshot import Snapshot
from robot.sim.world import World

_SHIFT = 4
"""Fractional bits of polygon vertices for cv2.fillPoly."""
_NEIGHBOURS = np.ones((3, 3), dtype=np.uint8)
"""Structuring element of "within one cell"."""
VIEW_BINS_M = (0.0, 2.0, 3.0, 4.0, 5.0, math.inf)
"""Nearest-view distance bins of ``recall_by_view_m``, m."""


@dataclasses.dataclass(frozen=True)
class GridScores:
    """Occupied-cell quality of one grid against the truth."""

    precision: float | None
    """Occupied grid cells inside the building within one cell of a true obstacle,
    fraction (None: no occupied cell)."""
    recall: float | None
    """Seen true obstacle cells within one cell of an occupied grid cell, fraction."""
    missed_obstacles: float | None
    """Seen true obstacle cells the grid marks free, fraction."""
    occupied_cells: int
    """Occupied grid cells."""
    occupied_outside: int
    """Occupied grid cells outside the building (true map unknown there, or beyond it)
    and not within one cell of a true obstacle: left out of the precision."""
    seen_obstacle_cells: int
    """Seen truly occupied cells."""


def grid_in_truth_frame(
    grid: OccupancyGrid, truth: GridMap
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """The grid's occupied and free masks at the centres of the truth's cells (H, W)."""
    h, w = truth.shape
    rows, cols = np.mgrid[0:h, 0:w]
    r, c = grid.world_to_cell(truth.cell_centers(rows.ravel(), cols.ravel()))
    gh, gw = grid.shape
    inside = (r >= 0) & (r < gh) & (c >= 0) & (c < gw)
    occ = np.zeros(h * w, dtype=bool)
    free = np.zeros(h * w, dtype=bool)
    occ[inside] = grid.occupied[r[inside], c[inside]]
    free[inside] = grid.free[r[inside], c[inside]]
    return occ.reshape(h, w), free.reshape(h, w)


def score_grid(grid: OccupancyGrid, truth: GridMap, seen: NDArray[np.bool_]) -> GridScores:
    """Precision, recall and missed obstacles of ``grid`` (see the module docstring).

    ``truth`` is the true occupancy (100 occupied, -1 outside), ``seen`` (H, W)
    its seen cells.
    """
    true_occ = truth.cells == 100
    near_true = cv2.dilate(true_occ.astype(np.uint8), _NEIGHBOURS).astype(bool)
    # Precision from the grid's side, so occupied cells beyond the true map count.
    rows, cols = np.nonzero(grid.occupied)
    n_occ = int(rows.size)
    res = grid.resolution
    centres = np.stack(
        [grid.origin[0] + (cols + 0.5) * res, grid.origin[1] + (rows + 0.5) * res], axis=-1
    )
    tr, tc = truth.world_to_cell(centres)
    inside = truth.inside(tr, tc)
    good = np.zeros(n_occ, dtype=bool)
    known = np.zeros(n_occ, dtype=bool)
    good[inside] = near_true[tr[inside], tc[inside]]
    known[inside] = truth.cells[tr[inside], tc[inside]] >= 0
    counted = good | known
    n_counted = int(counted.sum())
    precision = float(good.sum() / n_counted) if n_counted else None
    occ, free = grid_in_truth_frame(grid, truth)
    near_occ = cv2.dilate(occ.astype(np.uint8), _NEIGHBOURS).astype(bool)
    target = true_occ & seen
    n_seen = int(target.sum())
    recall = float((near_occ & target).sum() / n_seen) if n_seen else None
    missed = float((free & target).sum() / n_seen) if n_seen else None
    return GridScores(precision, recall, missed, n_occ, n_occ - n_counted, n_seen)


def recall_by_view(
    grid: OccupancyGrid, truth: GridMap, nearest_view: NDArray[np.float64]
) -> dict[str, float | None]:
    """Recall of seen obstacle cells split by the nearest distance they were seen from."""
    occ, _ = grid_in_truth_frame(grid, truth)
    near_occ = cv2.dilate(occ.astype(np.uint8), _NEIGHBOURS).astype(bool)
    target = (truth.cells == 100) & np.isfinite(nearest_view)
    out: dict[str, float | None] = {}
    for lo, hi in zip(VIEW_BINS_M[:-1], VIEW_BINS_M[1:], strict=True):
        sel = target & (nearest_view >= lo) & (nearest_view < hi)
        n = int(sel.sum())
        key = f"{lo:g}-{hi:g}" if math.isfinite(hi) else f">{lo:g}"
        out[key] = round(float((sel & near_occ).sum() / n), 4) if n else None
    return out


def thin_walls(world: World) -> World:
    """The world with zero-thickness walls and door leaves (planes on their centre lines)."""
    thin = 1e-3
    return dataclasses.replace(
        world,
        walls=tuple(dataclasses.replace(w, thickness=thin) for w in world.walls),
        doors=tuple(dataclasses.replace(d, thickness=thin) for d in world.doors),
    )


class SeenRaster:
    """The true cells in view, accumulated over sensor sets (world frame)."""

    def __init__(self, truth: GridMap) -> None:
        self.truth = truth
        self.nearest = np.full(truth.shape, np.inf)
        """(H, W) nearest distance from the camera each cell was seen from, m (inf: never)."""

    def add(self, view: RadialMap, pose: SE2) -> None:
        """Add the cells seen in ``view`` (a radial map of true depth) from the true ``pose``."""
        res = self.truth.resolution
        ox, oy, _ = self.truth.origin
        o = pose.apply(view.origin)
        ang = view.bearing + pose.theta
        reach = np.where(np.isfinite(view.range), view.range + 0.5 * res, view.free_range)
        px = np.concatenate([[o[0]], o[0] + reach * np.cos(ang)])
        py = np.concatenate([[o[1]], o[1] + reach * np.sin(ang)])
        gx, gy = (px - ox) / res - 0.5, (py - oy) / res - 0.5
        h, w = self.truth.shape
        j0, j1 = max(0, math.floor(gx.min()) - 1), min(w, math.ceil(gx.max()) + 2)
        i0, i1 = max(0, math.floor(gy.min()) - 1), min(h, math.ceil(gy.max()) + 2)
        if j0 >= j1 or i0 >= i1:
            return
        mask = np.zeros((i1 - i0, j1 - j0), dtype=np.uint8)
        pts = np.stack([gx - j0, gy - i0], axis=-1)
        cv2.fillPoly(mask, [np.rint(pts * (1 << _SHIFT)).astype(np.int32)], 1, cv2.LINE_8, _SHIFT)
        ii, jj = np.nonzero(mask)
        d = np.hypot(ox + (jj + j0 + 0.5) * res - o[0], oy + (ii + i0 + 0.5) * res - o[1])
        sub = self.nearest[i0:i1, j0:j1]
        sub[ii, jj] = np.minimum(sub[ii, jj], d)

    @property
    def seen(self) -> NDArray[np.bool_]:
        """(H, W) cells seen at least once."""
        return np.isfinite(self.nearest)


class GridEvaluator:
    """Evaluator (see robot.runtime.headless.Evaluator) of the 'grid' layer."""

    def __init__(self, assembly: Assembly) -> None:
        from robot.sim.truth import true_occupancy

        cfg = assembly.config
        world = assembly.world
        cameras = assembly.extras.get("sim_cameras")
        if world is None or cameras is None:
            raise ValueError("GridEvaluator needs the simulator's world and cameras")
        self._cameras = cameras
        self._head = assembly.rig.stereo
        self._rays = RayTable.from_head(self._head)
        self._radial_cfg = dataclasses.replace(cfg.perception.radial_map, disparity_noise=0.0)
        self._body_height = cfg.body.height
        self._every = cfg.headless.truth_every
        res = cfg.mapping.occupancy.resolution
        self.truth = true_occupancy(world, res, cfg.body.height)
        """True occupancy at the grid resolution (world frame)."""
        self.truth_thin_walls = true_occupancy(thin_walls(world), res, cfg.body.height)
        """The same with zero-thickness walls and door leaves."""
        self.seen = SeenRaster(self.truth)
        self.true_pose_mapper = OccupancyMapper(cfg.mapping.occupancy, self._head, localise=False)
        """The parallel grid built from the same radial maps at the true poses."""
        self.model_pose_mapper = OccupancyMapper(cfg.mapping.occupancy, self._head, localise=False)
        """A grid built at the wall model's corrected poses (when it runs)."""
        self.odometry_pose_mapper = OccupancyMapper(
            cfg.mapping.occupancy, self._head, localise=False
        )
        """A grid built at the raw odometry poses."""
        self._model_updates = 0
        self._last_radial: RadialMap | None = None
        self._grid: OccupancyGrid | None = None
        self._sets = 0

    def observe(self, snapshot: Snapshot, assembly: Assembly) -> None:
        grid = snapshot.layers.get("grid")
        if isinstance(grid, OccupancyGrid):
            self._grid = grid
        radial = snapshot.layers.get("radial")
        if not isinstance(radial, RadialMap) or radial is self._last_radial:
            return
        self._last_radial = radial
        pose = self._cameras.last_pose  # the true pose the images were rendered at
        if pose is None:
            return
        self.true_pose_mapper.update(radial, pose, radial.t)
        self.odometry_pose_mapper.update(radial, snapshot.base.odom, radial.t)
        walls = snapshot.layers.get("walls")
        if isinstance(walls, WallModel):
            self.model_pose_mapper.update(radial, walls.pose, radial.t)
            self._model_updates += 1
        if self._sets % self._every == 0:
            self.seen.add(self._true_view(), pose)
        self._sets += 1

    def _true_view(self) -> RadialMap:
        depth = self._cameras.truth_depth("ref")
        with np.errstate(divide="ignore", invalid="ignore"):
            disparity = np.where(np.isfinite(depth), self._rays.fb / depth, np.nan)
        return compute_radial_map(
            disparity.astype(np.float32),
            self._head,
            self._radial_cfg,
            self._body_height,
            rays=self._rays,
        )

    def metrics(self, assembly: Assembly) -> dict[str, Any]:
        if self._grid is None:
            return {}
        seen = self.seen.seen
        out: dict[str, Any] = _keys(score_grid(self._grid, self.truth, seen), "")
        true_grid = self.true_pose_mapper.grid
        diagnostics: dict[str, Any] = {}
        if true_grid is not None:
            out.update(_keys(score_grid(true_grid, self.truth, seen), "_true_pose"))
            thin = {
                **_keys(score_grid(self._grid, self.truth_thin_walls, seen), ""),
                **_keys(score_grid(true_grid, self.truth_thin_walls, seen), "_true_pose"),
            }
            diagnostics["thin_walls"] = thin
            diagnostics["recall_by_view_m"] = recall_by_view(
                true_grid, self.truth, self.seen.nearest
            )
            diagnostics["recall_by_view_m_thin_walls"] = recall_by_view(
                true_grid, self.truth_thin_walls, self.seen.nearest
            )
        model_grid = self.model_pose_mapper.grid
        if model_grid is not None and self._model_updates:
            diagnostics["model_pose"] = _keys(score_grid(model_grid, self.truth, seen), "")
        odom_grid = self.odometry_pose_mapper.grid
        if odom_grid is not None:
            diagnostics["odometry_pose"] = _keys(score_grid(odom_grid, self.truth, seen), "")
        times = assembly.robot.pipeline.timings_ms().get("grid", [])
        out["grid_update_ms_median"] = round(float(np.median(times)), 3) if times else None
        out["grid_diagnostics"] = diagnostics
        return out


def _keys(s: GridScores, suffix: str) -> dict[str, Any]:
    def r(v: float | None) -> float | None:
        return None if v is None else round(v, 4)

    return {
        f"grid_precision{suffix}": r(s.precision),
        f"grid_recall{suffix}": r(s.recall),
        f"grid_missed_obstacles{suffix}": r(s.missed_obstacles),
        f"grid_occupied_cells{suffix}": s.occupied_cells,
        f"grid_occupied_outside{suffix}": s.occupied_outside,
        f"grid_seen_obstacle_cells{suffix}": s.seen_obstacle_cells,
    }
