"""Ground-truth evaluation of the edge pipeline and of exploration (headless report).

:class:`ExploreEvaluator` watches a headless run and adds these report keys:

- ``explored_area_m2``: area of the merged free space at the end, m^2.
- ``coverage``: fraction of the reachable floor (``truth.reachable_floor``:
  the floor the robot's footprint can cover from the start) that lies inside
  the merged free space. The free space is in the model frame (the
  odometry corrected by the wall model), which equals the world frame at the
  start; it is compared with the world as it is, cell by cell, so every
  error of the robot's belief about its pose counts against it.
- ``time_to_coverage_80_s``: simulated time when the coverage first reached
  0.8 (null if never), sampled every ``headless.truth_every`` sensor sets.
- ``free_space_false_m2``: area of the merged free space that is actually
  occupied (``truth.true_occupancy`` up to the body height), m^2.
- ``edge_match_precision``: fraction of the matches whose disparity is
  within 1 pixel of the truth, over the sampled sensor sets, by the rule of
  ``robot.bench.edges.correct_matches`` (any surface seen within one column
  of the edge in the averaged band may agree; restated in
  :func:`correct_matches` because the runtime may not import the benchmarks);
  ``matches_per_frame``: mean matches per sensor set (all sets).
- ``spine_error_cm_median``: median distance of the found spines from the
  true wall planes: the faces of ``truth.true_walls`` (the renderer draws
  walls at their faces, half the thickness from the centre line; a spine is
  the face the robot sees). Per spine, the distance from the mid-point of
  its observed extent to the nearest face of the same direction (within 5
  degrees) whose extent it overlaps; a spine with none within 1 m counts as
  100 cm. Null in map worlds (no walls).
- ``door_precision`` / ``door_recall``: found doors (any door kind) against
  ``truth.true_doors``, matched one to one by the distance of their centres
  within ``DOOR_TOLERANCE_M``. Recall counts the true doors that were in view
  at a sampled sensor set: both jambs inside the reference camera's field of
  view, within ``DOOR_VIEW_RANGE_M`` and not hidden (the true depth at each
  jamb's column is the jamb's own).
- ``model_pose_error_m``: distance between the wall model's pose and the true
  pose at the end (``odometry_drift_m`` is the raw odometry's);
  ``model_pose_error_m_median`` and ``_max`` over the sampled sensor sets,
  and ``model_heading_error_deg_max``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robot.core.geometry import SE2
from robot.mapping.free_space import FreeSpace
from robot.mapping.walls import WallModel
from robot.perception.edge_stereo import EdgeMatches
from robot.perception.edges import band_rows
from robot.runtime.build import Assembly
from robot.runtime.snapshot import Snapshot
from robot.sim import truth

DOOR_TOLERANCE_M = 0.3
"""A found door matches a true door when their centres are this close, m."""
DOOR_VIEW_RANGE_M = 5.0
"""A true door counts as seen when both jambs were in view within this range, m."""
SPINE_SEARCH_M = 1.0
"""Spines farther than this from every true wall count as this far, m."""
COVERAGE_BAR = 0.8
"""The coverage whose first time is reported as time_to_coverage_80_s."""


class ExploreEvaluator:
    """Measures edge matches, the wall model, free space and coverage against truth."""

    def __init__(self, assembly: Assembly) -> None:
        world = assembly.world
        if world is None:
            raise ValueError("ExploreEvaluator needs a simulated world")
        cfg = assembly.config
        self._every = cfg.headless.truth_every
        self._cameras = assembly.extras.get("sim_cameras")
        head = assembly.rig.stereo
        self._head = head
        k = head.intrinsics
        self._band = band_rows(
            k.height, head.reference.horizon_row(), cfg.perception.edges.band_rows
        )
        res = cfg.mapping.free_space.resolution
        reach = truth.reachable_floor(world, cfg.body.radius, res, cfg.body.height)
        occ = truth.true_occupancy(world, res, cfg.body.height)
        self._reach = reach.cells == 0
        self._reach_xy = _centres(reach.origin, reach.resolution, self._reach)
        occupied = occ.cells == 100
        self._occ_xy = _centres(occ.origin, occ.resolution, occupied)
        self._cell_area = res * res
        self._floor_m2 = float(np.count_nonzero(self._reach)) * reach.resolution**2
        self._walls = wall_faces(world)
        self._doors = truth.true_doors(world)
        self._doors_seen: set[str] = set()
        self._sets = 0
        self._matches_total = 0
        self._checked = 0
        self._correct = 0
        self._curve: list[tuple[float, float]] = []
        self._pose_err: list[tuple[float, float]] = []
        """(position error m, heading error deg) of the wall model at the samples."""
        self._t80: float | None = None
        self._last: Snapshot | None = None

    # ------------------------------------------------------------------ per tick

    def observe(self, snapshot: Snapshot, assembly: Assembly) -> None:
        self._last = snapshot
        if snapshot.stats.sensor_sets == self._sets:
            return
        self._sets = snapshot.stats.sensor_sets
        matches = snapshot.layers.get("matches")
        if isinstance(matches, EdgeMatches):
            self._matches_total += len(matches)
        if self._sets % self._every:
            return
        if isinstance(matches, EdgeMatches) and self._cameras is not None and len(matches):
            depth = self._cameras.truth_depth("ref")[self._band[0] : self._band[1]]
            ok = correct_matches(matches, np.asarray(depth, dtype=np.float64), self._head)
            self._checked += len(matches)
            self._correct += int(np.count_nonzero(ok))
        if self._cameras is not None and snapshot.truth_pose is not None:
            self._look_for_doors(snapshot.truth_pose)
        walls = snapshot.layers.get("walls")
        if isinstance(walls, WallModel) and snapshot.truth_pose is not None:
            self._pose_err.append(_pose_error(walls.pose, snapshot.truth_pose))
        free = snapshot.layers.get("free_space")
        if isinstance(free, FreeSpace):
            cov = self._coverage(free)
            self._curve.append((snapshot.t, cov))
            if self._t80 is None and cov >= COVERAGE_BAR:
                self._t80 = snapshot.t

    def _look_for_doors(self, pose: SE2) -> None:
        cam = self._head.reference
        k = cam.intrinsics
        depth = self._cameras.truth_depth("ref")
        row = int(round(min(max(cam.horizon_row(), 0), k.height - 1)))
        for door in self._doors:
            if door.name in self._doors_seen:
                continue
            jambs = np.array(door.jambs)
            local = pose.apply_inverse(jambs)
            pts = np.column_stack([local, np.full(2, cam.mount.z)])
            opt = cam.from_robot(pts)
            if np.any(opt[:, 2] <= 0.1) or np.any(opt[:, 2] > DOOR_VIEW_RANGE_M):
                continue
            uv, _ = k.project(opt)
            u = np.rint(uv[:, 0]).astype(int)
            if np.any(u < 0) or np.any(u >= k.width):
                continue
            seen = np.abs(depth[row, u] - opt[:, 2]) <= 0.25
            if bool(np.all(seen)):
                self._doors_seen.add(door.name)

    def _coverage(self, free: FreeSpace) -> float:
        if self._floor_m2 <= 0:
            return 0.0
        inside = _lookup(free, self._reach_xy)
        return float(np.count_nonzero(inside)) * self._cell_area / self._floor_m2

    # ------------------------------------------------------------------ report

    def metrics(self, assembly: Assembly) -> dict[str, Any]:
        s = self._last
        out: dict[str, Any] = {}
        if s is None:
            return out
        free = s.layers.get("free_space")
        walls = s.layers.get("walls")
        if isinstance(free, FreeSpace):
            cov = self._coverage(free)
            false_cells = int(np.count_nonzero(_lookup(free, self._occ_xy)))
            out["explored_area_m2"] = round(free.area_m2, 3)
            out["seen_area_m2"] = round(free.seen_area_m2, 3)
            out["reachable_floor_m2"] = round(self._floor_m2, 3)
            out["coverage"] = round(cov, 4)
            out["time_to_coverage_80_s"] = None if self._t80 is None else round(self._t80, 2)
            out["free_space_false_m2"] = round(false_cells * self._cell_area, 4)
            out["coverage_curve"] = [[round(t, 1), round(c, 4)] for t, c in self._curve[::4]]
        out["edge_match_precision"] = (
            round(self._correct / self._checked, 4) if self._checked else None
        )
        out["matches_per_frame"] = round(self._matches_total / self._sets, 2) if self._sets else 0.0
        if isinstance(walls, WallModel):
            out.update(self._wall_metrics(walls))
            if s.truth_pose is not None:
                pos, head = _pose_error(walls.pose, s.truth_pose)
                out["model_pose_error_m"] = round(pos, 4)
                out["model_heading_error_deg"] = round(head, 3)
            if self._pose_err:
                err = np.array(self._pose_err)
                out["model_pose_error_m_median"] = round(float(np.median(err[:, 0])), 4)
                out["model_pose_error_m_max"] = round(float(err[:, 0].max()), 4)
                out["model_heading_error_deg_max"] = round(float(err[:, 1].max()), 3)
        return out

    def _wall_metrics(self, walls: WallModel) -> dict[str, Any]:
        out: dict[str, Any] = {"spines": walls.n_spines}
        if self._walls and walls.n_spines:
            errs = spine_errors(walls, self._walls)
            out["spine_error_cm_median"] = round(100.0 * float(np.median(errs)), 2)
        else:
            out["spine_error_cm_median"] = None
        centres, kinds = walls.doors()
        out["doors_found"] = int(centres.shape[0])
        if self._doors:
            true_c = np.array([d.center for d in self._doors])
            pairs = match_points(centres, true_c, DOOR_TOLERANCE_M)
            matched_true = {j for _, j in pairs}
            seen = [j for j, d in enumerate(self._doors) if d.name in self._doors_seen]
            out["doors_in_view"] = len(seen)
            out["door_precision"] = (
                round(len(pairs) / centres.shape[0], 4) if centres.shape[0] else None
            )
            out["door_recall"] = (
                round(len(matched_true & set(seen)) / len(seen), 4) if seen else None
            )
        else:
            out["door_precision"] = None
            out["door_recall"] = None
        return out


def _pose_error(pose: SE2, truth_pose: SE2) -> tuple[float, float]:
    """Position error (m) and absolute heading error (degrees) of ``pose``."""
    head = abs(math.remainder(pose.theta - truth_pose.theta, 2 * math.pi))
    return pose.distance_to(truth_pose), math.degrees(head)


def correct_matches(
    matches: EdgeMatches, depth: NDArray[np.float64], head: Any, tol: float = 1.0
) -> NDArray[np.bool_]:
    """Which matches (N,) have a disparity within ``tol`` pixels of the truth.

    ``depth`` is the true depth (R, W) of the rows the edge detector
    averages, m; the truth of an edge is every surface seen within one column
    of it in the band (the same rule as ``robot.bench.edges.correct_matches``).
    """
    d2 = np.atleast_2d(depth)
    w = d2.shape[1]
    u = np.rint(matches.u_ref).astype(np.intp)
    cols = np.clip(u[:, None] + np.arange(-1, 2)[None, :], 0, w - 1)
    true_d = head.disparity_from_depth(d2[:, cols])
    err = np.abs(true_d - matches.disparity[None, :, None])
    return np.any(err <= tol, axis=(0, 2))


def wall_faces(world: Any) -> list[truth.TrueWall]:
    """Both faces of every true wall segment (the renderer draws walls at their
    faces, half the thickness either side of the centre line)."""
    out: list[truth.TrueWall] = []
    for tw in truth.true_walls(world):
        half = 0.5 * world.wall(tw.wall).thickness
        a, b = np.array(tw.start), np.array(tw.end)
        length = float(np.linalg.norm(b - a))
        if length <= 0.0:
            continue
        n = np.array([-(b - a)[1], (b - a)[0]]) / length
        for side in (1.0, -1.0):
            fa, fb = a + side * half * n, b + side * half * n
            out.append(
                truth.TrueWall(
                    tw.wall,
                    tw.segment,
                    (float(fa[0]), float(fa[1])),
                    (float(fb[0]), float(fb[1])),
                    tw.height,
                )
            )
    return out


def spine_errors(walls: WallModel, true_walls: list[truth.TrueWall]) -> NDArray[np.float64]:
    """Distance of each found spine from the nearest parallel true wall (S,), m.

    Per spine: the distance from the mid-point of its observed extent to the
    line of each true wall segment within 5 degrees of its direction whose
    extent the spine's overlaps; the least of them, capped at SPINE_SEARCH_M.
    """
    ends = walls.spine_endpoints()
    out = np.full(walls.n_spines, SPINE_SEARCH_M)
    for k in range(walls.n_spines):
        a, b = ends[k]
        finite = bool(np.all(np.isfinite(ends[k])))
        phi = walls.spine_direction[k]
        d = np.array([math.cos(phi), math.sin(phi)])
        mid = 0.5 * (a + b) if finite else np.array([-d[1], d[0]]) * walls.spine_offset[k]
        for tw in true_walls:
            if abs(math.remainder(tw.direction - phi, math.pi)) > math.radians(5.0):
                continue
            s0, s1 = np.array(tw.start), np.array(tw.end)
            length = float(np.linalg.norm(s1 - s0))
            if length <= 0.0:
                continue
            u = (s1 - s0) / length
            if finite:
                ta, tb = sorted((float(u @ (a - s0)), float(u @ (b - s0))))
                if tb < 0.0 or ta > length:
                    continue
            n_true = np.array([-u[1], u[0]])
            out[k] = min(out[k], abs(float(n_true @ (mid - s0))))
    return out


def match_points(
    found: NDArray[np.float64], true: NDArray[np.float64], tol: float
) -> list[tuple[int, int]]:
    """Greedy one-to-one matching of points by distance within ``tol``:
    (found index, true index) pairs, nearest first."""
    if found.shape[0] == 0 or true.shape[0] == 0:
        return []
    d = np.linalg.norm(found[:, None, :] - true[None, :, :], axis=-1)
    fi, ti = np.nonzero(d <= tol)
    order = np.argsort(d[fi, ti], kind="stable")
    used_f: set[int] = set()
    used_t: set[int] = set()
    out = []
    for m in order:
        f, t = int(fi[m]), int(ti[m])
        if f in used_f or t in used_t:
            continue
        used_f.add(f)
        used_t.add(t)
        out.append((f, t))
    return out


def _centres(
    origin: tuple[float, float, float], res: float, mask: NDArray[np.bool_]
) -> NDArray[np.float64]:
    i, j = np.nonzero(mask)
    return np.stack([origin[0] + (j + 0.5) * res, origin[1] + (i + 0.5) * res], axis=-1)


def _lookup(free: FreeSpace, xy: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each world point (K, 2) lies in the merged free space (the
    model frame read as the world frame)."""
    h, w = free.shape
    j = np.floor((xy[:, 0] - free.origin[0]) / free.resolution).astype(np.int64)
    i = np.floor((xy[:, 1] - free.origin[1]) / free.resolution).astype(np.int64)
    ok = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    out = np.zeros(xy.shape[0], dtype=bool)
    out[ok] = free.free[i[ok], j[ok]]
    return out
