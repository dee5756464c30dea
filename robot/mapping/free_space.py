"""Visual free space from edge matches (Mobi, Triendl and Kriegman 1987).

Free space is the floor area known to be free of obstacles. Per view
(:func:`view_polygon`): the rays from both cameras to every match go through
free space if the match is right, and every ribbon between neighbouring
matches is taken as solid (to be on the safe side), so the hull of the
lines between neighbouring matches and the rays from each camera to the
outermost matches is the view's visual free space. It lies inside the
cameras' field of view by construction (only matched edges bound it).
Built here with safety margins the paper leaves implicit:

- each match is pulled towards the camera by ``depth_sigmas`` times its
  depth uncertainty and to at most ``max_range``; a match far behind both
  neighbours within a narrow angle (a spike: a mismatch or a glimpse through
  a narrow gap) is pulled back to its neighbours' range;
- a ribbon whose ends are occluding edges with the near surface between them
  is a convex object (a pillar) whose front bulges towards the camera; its
  chord is replaced by two segments through a point half a chord nearer;
- a ribbon whose far end lies more than ``jump_ratio`` times as far as its
  near end is a depth jump; its chord may cut a wall corner whose edge was
  not matched, so the boundary keeps to the near range up to the far end's
  ray;
- the rasterised polygon is shrunk by ``wall_margin`` (the thickness in
  front of a wall's visible plane, the rasteriser's half cell), except
  within ``min_range - wall_margin`` of the reference camera, where no
  match bounds it (only the field of view's edges do): a body whose cameras
  sit near its rim (a Create 2's 34 cm) would otherwise see no floor
  beside it, and find no room to move.

Merging (:class:`FreeSpaceMapper`), as the paper says: the new view plus the
previous free space shrunk by the motion uncertainty plus the area swept by
the robot. The merged free space is a raster in the model frame (the wall
model's odometry frame; ``mapping.free_space.resolution``). The motion
uncertainty accumulates with the distance driven and the angle turned
(``erosion_per_m``, ``erosion_per_rad``); every time it has grown by a cell
the old free space is eroded by one cell, so a region is shrunk by the
uncertainty accumulated since it was last seen. Matches seen again carve
their surroundings out of the free space (a later view corrects an earlier
wrong one), and so do the closing ribbons between them, but not
everywhere alike. Floor seen free in ``strong_free_views`` views, and
floor the robot's body has covered, is strongly free: solid evidence takes
it only when the cell has been marked solid in ``confirm_views`` views
since it was last seen free (a mismatch is rarely repeated; a real object
is matched in every view), and a closing ribbon, an assumption between two
matches, never takes floor the body has covered (a match seen again does:
someone standing there). Otherwise one view's stray match and its ribbons
cut a corridor for good, and the ribbon across a doorway seen from inside
a room (the plain wall across the corridor) shuts the way the robot came
in.

Every well localised match also clears the free space ``carve_depth`` behind
it along its ray: behind a seen surface lies its solid body (a wall's
thickness), not the free space an earlier view from a less well known pose
may have put there.

Low furniture (tables, chairs, benches) stands below the horizon band and
does not stop the horizon rays. A second band of the same edge stereo, lower
in the image (:func:`floor_band_matches`: it looks at the floor
``low_band_ranges`` ahead), sees what stands on the floor nearer than that;
its well localised matches higher than ``low_min_height`` above the floor
(:func:`low_obstacles`) are low obstacles, and so are the ribbons between
neighbouring ones that are too narrow for the robot or look alike in both
images (a doorway between two jambs stays open). Those not clearly nearer
than the view's boundary on their bearing are dropped
(:func:`_under_horizon`: a wall's foot is the horizon's, and a doorway keeps
its width). A cell hit in ``low_min_views`` views (a mismatch rarely
repeats) is marked ``LOW`` and kept out of the merged free space from then
on; a solid ribbon's object is taken as ``low_depth`` deep behind its face.
The floor behind a low obstacle is hidden from the view (the horizon rays
pass over it, nothing sees the floor there): it is not added, and a view
over a known low obstacle removes earlier free space up to
``low_shadow_depth`` behind it (what a view from afar, before the obstacle
was known, freed).

The raster also keeps, for the planner, what has ever been seen (``SEEN``:
free in some view, not eroded) and the solid evidence (``OBSTACLE``: the
matches and the ribbons that close the view: walls alike in both images and
gaps too narrow for the robot; ``RIBBON`` too where only such a ribbon, no
match, marked the cell; ``CONFIRMED`` where matches marked it in
``confirm_views`` views). Seen cells next to cells that are neither are the
frontier to unexplored space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.core.camera import TrinocularHead
from robot.core.config import EdgeConfig, EdgeStereoConfig, FreeSpaceConfig
from robot.core.errors import check_stage_input, check_stage_time
from robot.core.geometry import SE2, polygon_area
from robot.core.gridmap import FREE as GRID_FREE
from robot.core.gridmap import OCCUPIED as GRID_OCCUPIED
from robot.core.gridmap import UNKNOWN as GRID_UNKNOWN
from robot.core.gridmap import GridMap
from robot.perception.edge_stereo import EdgeMatches, match_edges
from robot.perception.edges import detect_image_edges

FREE = np.uint8(1)
"""Cell flag: inside the merged (eroded) free space."""
SEEN = np.uint8(2)
"""Cell flag: seen free in some view (never eroded)."""
OBSTACLE = np.uint8(4)
"""Cell flag: solid evidence (a match, a closing ribbon)."""
LOW = np.uint8(8)
"""Cell flag: a low obstacle seen in the floor band (kept out of the free space
for good: the horizon rays pass over it)."""
RIBBON = np.uint8(16)
"""Cell flag, with OBSTACLE: the solid evidence there is only a view's closing
ribbon (a plain stretch between two matches, taken as solid for safety), no
match. Seen from inside a room, the ribbon between a doorway's jambs is the
plain wall across the corridor: the planner's doorway passages let it give
way (matches and low obstacles never do)."""
CONFIRMED = np.uint8(32)
"""Cell flag, with OBSTACLE: matches within ``confirm_range`` marked the cell
in ``confirm_views`` views and no view has seen it free since (a stray match,
or a far one off by the heading's error, is not confirmed)."""

_SHIFT = 4
"""Fractional bits of the vertices given to cv2.fillPoly (1/16 cell)."""
_SHADOW_BINS = 4096
"""Bearing bins of the shadows behind low obstacles (0.09 degrees each)."""


# --------------------------------------------------------------------------- message


@dataclass(frozen=True)
class FreeSpace:
    """The visual free space at one instant, in the model frame (see walls.py).

    Layout as :class:`robot.core.gridmap.GridMap`: ``cells[i, j]`` is the cell
    whose lower-left corner is at ``origin + (j, i) * resolution``.
    """

    t: float
    """Time of the last view integrated, s."""
    polygon: NDArray[np.float64]
    """The current view's free-space polygon (N, 2), model frame, m (empty if none)."""
    cells: NDArray[np.uint8]
    """(H, W) flags per cell: FREE | SEEN | OBSTACLE | LOW | RIBBON | CONFIRMED;
    row i along +y."""
    origin: tuple[float, float]
    """Model-frame position (x, y) of the lower-left corner of cell (0, 0), m."""
    resolution: float
    """Cell size, m."""
    pose: SE2
    """Robot pose in the model frame at ``t``."""
    erosion: float
    """Motion uncertainty accumulated since the start, m (what never-revisited
    free space has been shrunk by)."""

    def __post_init__(self) -> None:
        self.cells.flags.writeable = False

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.cells.shape[0]), int(self.cells.shape[1]))

    @cached_property
    def free(self) -> NDArray[np.bool_]:
        """(H, W) merged free space."""
        return (self.cells & FREE) > 0

    @cached_property
    def seen(self) -> NDArray[np.bool_]:
        """(H, W) ever seen free."""
        return (self.cells & SEEN) > 0

    @cached_property
    def obstacle(self) -> NDArray[np.bool_]:
        """(H, W) solid evidence (low obstacles included)."""
        return (self.cells & (OBSTACLE | LOW)) > 0

    @cached_property
    def low(self) -> NDArray[np.bool_]:
        """(H, W) low obstacles seen in the floor band."""
        return (self.cells & LOW) > 0

    @property
    def area_m2(self) -> float:
        """Area of the merged free space, m^2."""
        return float(np.count_nonzero(self.free)) * self.resolution**2

    @property
    def seen_area_m2(self) -> float:
        """Area ever seen free, m^2."""
        return float(np.count_nonzero(self.seen)) * self.resolution**2

    @property
    def polygon_area_m2(self) -> float:
        """Area of the current view's polygon, m^2."""
        return abs(polygon_area(self.polygon))

    def cell_centers(self, rows: NDArray[np.int64], cols: NDArray[np.int64]) -> NDArray[np.float64]:
        """Model-frame centres (N, 2) of the given cells, m."""
        r = np.asarray(rows, dtype=np.float64)
        c = np.asarray(cols, dtype=np.float64)
        return np.stack(
            [
                self.origin[0] + (c + 0.5) * self.resolution,
                self.origin[1] + (r + 0.5) * self.resolution,
            ],
            axis=-1,
        )

    def to_gridmap(self) -> GridMap:
        """The merged free space as a GridMap: free 0, obstacle evidence 100, else -1."""
        out = np.full(self.shape, GRID_UNKNOWN, dtype=np.int8)
        out[self.obstacle] = GRID_OCCUPIED
        out[self.free] = GRID_FREE
        return GridMap(out, self.resolution, (self.origin[0], self.origin[1], 0.0))


# --------------------------------------------------------------------------- one view


@dataclass(frozen=True)
class ViewPolygon:
    """The free-space polygon of one view, robot frame."""

    vertices: NDArray[np.float64]
    """(N, 2) polygon: reference camera, the pulled matches (and bulge points)
    left to right, right camera, m."""
    chain: NDArray[np.float64]
    """(K, 2) the pulled matches and bulge points only, left to right, m."""
    closed: NDArray[np.bool_]
    """(K-1,) the chain segment lies on solid evidence (a wall-like ribbon or
    a gap too narrow for the robot); the others border unexplored space."""
    solid: NDArray[np.float64]
    """(M, 2, 2) the solid evidence as segments (start, end), m: the closed
    chain segments, and the chord between the two pulled matches of a
    closed ribbon across a depth jump that is too narrow for the robot.

    A wider depth jump is no evidence: its chain steps along the near range
    (a bound of the free space, not a surface), and its chord, alike in both
    images, is as often the plain background between a near edge and a far
    one (a jamb and the free end of an open door's leaf seen square-on) as a
    slanted wall. Marked solid, either would close the doorway and cut the
    room's free space seen through it; a slanted wall is seen again from
    elsewhere without the jump."""
    solid_pair: NDArray[np.intp]
    """(M,) for each ``solid`` segment, the index k of the match pair (k, k+1)
    whose ribbon it belongs to."""


def view_polygon(
    matches: EdgeMatches, head: TrinocularHead, cfg: FreeSpaceConfig, pass_width: float
) -> ViewPolygon | None:
    """The visual free space of one view (robot frame), or None with fewer
    than two matches."""
    n = len(matches)
    if n < 2:
        return None
    ref, right = head.reference.mount, head.right.mount
    cam_l = np.array([ref.x, ref.y])
    cam_r = np.array([right.x, right.y])
    p = matches.points[:, :2]
    ray = p - cam_l
    rng = np.linalg.norm(ray, axis=1)
    unit = ray / np.maximum(rng, 1e-9)[:, None]
    cos_b = np.maximum(unit[:, 0], 0.2)
    sigma_r = matches.depth_sigma / cos_b
    pulled_r = np.minimum(rng - cfg.depth_sigmas * sigma_r, cfg.max_range)
    # A match far behind both neighbours over a narrow angle is a spike (a
    # mismatch, or a glimpse through a gap too narrow to trust): cut it back.
    bearing = np.arctan2(unit[:, 1], unit[:, 0])
    left_r = np.concatenate([[-np.inf], pulled_r[:-1]])
    right_r = np.concatenate([pulled_r[1:], [-np.inf]])
    left_b = np.concatenate([[bearing[0]], bearing[:-1]])
    right_b = np.concatenate([bearing[1:], [bearing[-1]]])
    neighbour = np.maximum(left_r, right_r)
    narrow = np.abs(left_b - right_b) < math.radians(cfg.spike_angle_deg)
    spike = narrow & (pulled_r > neighbour + cfg.spike_depth)
    pulled_r = np.where(spike, neighbour, pulled_r)
    pulled_r = np.maximum(pulled_r, cfg.min_range)
    v = cam_l + unit * pulled_r[:, None]

    # Ribbons: solid evidence where both ends are well localised and not cut
    # back to max_range (beyond them lies what the view did not reach), and
    # the bulge of convex objects.
    length = np.linalg.norm(p[1:] - p[:-1], axis=1)
    alike = matches.ribbon_similarity >= cfg.closed_similarity
    sure = (matches.depth_sigma <= cfg.carve_max_sigma) & (rng <= cfg.max_range)
    closed = (alike | (length < pass_width)) & sure[:-1] & sure[1:]
    occ = matches.occluding
    convex = (occ[:-1] > 0) | (occ[1:] < 0)
    chain: list[NDArray[np.float64]] = [v[0:1]]
    shut: list[bool] = []
    pair: list[int] = []
    jumps: list[int] = []
    for k in range(n - 1):
        near, far = sorted((float(pulled_r[k]), float(pulled_r[k + 1])))
        jump = far > cfg.jump_ratio * near
        if jump:
            # A depth jump: the chord may cut a corner whose edge was not
            # matched; keep to the nearer range up to the farther match's ray.
            if pulled_r[k] < pulled_r[k + 1]:
                step = cam_l + unit[k + 1] * near
            else:
                step = cam_l + unit[k] * near
            chain.append(step[None])
            shut.append(False)
            pair.append(k)
            if closed[k] and length[k] < pass_width:
                jumps.append(k)
        elif convex[k]:
            mid = 0.5 * (v[k] + v[k + 1])
            towards = cam_l - mid
            dist = float(np.linalg.norm(towards))
            depth = min(
                0.5 * float(np.linalg.norm(v[k + 1] - v[k])), max(0.0, dist - cfg.min_range)
            )
            bulge = mid + towards / max(dist, 1e-9) * depth
            chain.append(bulge[None])
            shut.append(bool(closed[k]))
            pair.append(k)
        chain.append(v[k + 1 : k + 2])
        shut.append(bool(closed[k]) and not jump)
        pair.append(k)
    pts = np.concatenate(chain)
    vertices = np.concatenate([cam_l[None], pts, cam_r[None]])
    shut_a = np.array(shut, dtype=bool)
    segs = [np.stack([pts[:-1][shut_a], pts[1:][shut_a]], axis=1)]
    pairs = [np.array(pair, dtype=np.intp)[shut_a]]
    if jumps:
        j = np.array(jumps, dtype=np.intp)
        segs.append(np.stack([v[j], v[j + 1]], axis=1))
        pairs.append(j)
    return ViewPolygon(vertices, pts, shut_a, np.concatenate(segs), np.concatenate(pairs))


# --------------------------------------------------------------------------- parallax


@dataclass(frozen=True)
class MatchView:
    """The well localised matches of one past view, kept for the parallax check."""

    camera: NDArray[np.float64]
    """(2,) the reference camera's position, model frame, m."""
    points: NDArray[np.float64]
    """(K, 2) the matches' points, model frame, m."""
    sigma: NDArray[np.float64]
    """(K,) their depth sigmas, m."""
    sign: NDArray[np.int8]
    """(K,) their edge signs (+1 dark-to-bright, -1 bright-to-dark)."""


def parallax_verified(
    now: MatchView, history: list[MatchView], cfg: FreeSpaceConfig
) -> NDArray[np.bool_]:
    """Which matches (K,) of ``now`` a past view from at least
    ``verify_baseline`` away also saw, within the tolerance, with the same sign.

    Where a far edge meets a near occluder (a jamb) in one image and the
    occluder's edge in the other, the pair is a false edge between the two;
    it moves along the rays as the cameras move, a real edge stays put. Seen
    from nearly the same place both repeat: only a shifted viewpoint tells
    them apart.
    """
    k = now.points.shape[0]
    ok = np.zeros(k, dtype=bool)
    if k == 0:
        return ok
    for old in history:
        if old.points.shape[0] == 0:
            continue
        if float(np.hypot(*(old.camera - now.camera))) < cfg.verify_baseline:
            continue
        todo = np.flatnonzero(~ok)
        if todo.shape[0] == 0:
            break
        d = np.hypot(
            now.points[todo, None, 0] - old.points[None, :, 0],
            now.points[todo, None, 1] - old.points[None, :, 1],
        )
        tol = cfg.verify_tolerance + cfg.verify_sigmas * np.hypot(
            now.sigma[todo, None], old.sigma[None, :]
        )
        same = now.sign[todo, None] == old.sign[None, :]
        ok[todo] = np.any((d <= tol) & same, axis=1)
    return ok


# --------------------------------------------------------------------------- floor band


def floor_band_row(head: TrinocularHead, floor_range: float) -> float:
    """Image row of the reference camera that sees the floor ``floor_range``
    ahead (along the optical axis), pixels."""
    cam = head.reference
    k = cam.intrinsics
    return cam.horizon_row() + k.fy * cam.mount.z / floor_range


def floor_band_matches(
    ref: NDArray[np.uint8],
    right: NDArray[np.uint8],
    row: float,
    edge_cfg: EdgeConfig,
    stereo_cfg: EdgeStereoConfig,
    head: TrinocularHead,
    t: float = 0.0,
) -> EdgeMatches:
    """Edge stereo on the band of rows around ``row`` instead of the horizon.

    The matches' ``points`` and depths hold for a level camera whatever the
    row (their height is that of the horizon; :func:`low_obstacles` gives
    the real one).
    """
    left = detect_image_edges(ref, row, edge_cfg)
    rgt = detect_image_edges(right, row, edge_cfg)
    return match_edges(left, rgt, stereo_cfg, head, t)


def low_obstacles(
    matches: EdgeMatches, row: float, head: TrinocularHead, cfg: FreeSpaceConfig
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Matches of a floor band that stand above the floor, robot frame.

    A match at depth Z in band ``row`` lies at height
    ``z_cam - (row - cy) * Z / fy``; with its depth ``depth_sigmas``
    sigmas larger (the lowest it can be) it must still be ``low_min_height``
    above the floor, and its depth sigma at most ``carve_max_sigma``.
    Returns the obstacle points (M, 2) and, for the M-1 consecutive pairs,
    whether the ribbon between them is solid too (both obstacles, neighbours,
    and either closer than ``low_narrow_gap``, a gap the robot does not fit
    through, or closer than ``low_join`` with a ribbon alike in both images: a
    surface, not the floor between two objects nor a doorway between its
    jambs).
    """
    if len(matches) == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=bool)
    cam = head.reference
    k = cam.intrinsics
    drop = (row - k.cy) / k.fy
    z_low = matches.depth + cfg.depth_sigmas * matches.depth_sigma
    height = cam.mount.z - drop * z_low
    # Only well localised matches: a scattered one marks cells a doorway needs.
    above = (height >= cfg.low_min_height) & (matches.depth_sigma <= cfg.carve_max_sigma)
    idx = np.flatnonzero(above)
    pts = matches.points[idx, :2]
    if idx.shape[0] < 2:
        return pts, np.zeros(max(0, idx.shape[0] - 1), dtype=bool)
    gap = np.linalg.norm(pts[1:] - pts[:-1], axis=1)
    alike = matches.ribbon_similarity[idx[:-1]] >= cfg.closed_similarity
    joined = (np.diff(idx) == 1) & ((gap <= cfg.low_narrow_gap) | (alike & (gap <= cfg.low_join)))
    return pts, joined


def _under_horizon(
    pts: NDArray[np.float64],
    joined: NDArray[np.bool_],
    view: ViewPolygon,
    head: TrinocularHead,
    gap: float,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The low obstacles (robot frame) the horizon rays pass over: those at least
    ``gap`` nearer than the view's boundary on their bearing. The others lie on
    the surface the horizon band sees there (a wall, a jamb, a door leaf: the
    horizon's matches already bound the free space) or behind it; they are
    dropped, with the ribbons that reach them."""
    if pts.shape[0] == 0 or view.chain.shape[0] < 2:
        return pts, joined
    ref = head.reference.mount
    cam = np.array([ref.x, ref.y])
    d = view.chain - cam
    bearing = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    rng = np.hypot(d[:, 0], d[:, 1])
    order = np.argsort(bearing, kind="stable")
    bearing, rng = bearing[order], rng[order]
    p = pts - cam
    b = np.arctan2(p[:, 1], p[:, 0])
    b = b + 2.0 * math.pi * np.round((bearing.mean() - b) / (2.0 * math.pi))
    r = np.hypot(p[:, 0], p[:, 1])
    within = (b >= bearing[0]) & (b <= bearing[-1])
    bound = np.interp(b, bearing, rng)
    keep = ~within | (r <= bound - gap)
    if np.all(keep):
        return pts, joined
    idx = np.flatnonzero(keep)
    link = joined[idx[:-1]] & (np.diff(idx) == 1) if idx.shape[0] > 1 else np.zeros(0, bool)
    return pts[idx], link


def _along(pts: NDArray[np.float64], joined: NDArray[np.bool_], step: float) -> NDArray[np.float64]:
    """The points (M, 2) plus samples at most ``step`` apart along the joined
    ribbons between consecutive ones."""
    out = [pts]
    for m in np.flatnonzero(joined):
        a, b = pts[m], pts[m + 1]
        k = max(1, int(math.ceil(float(np.linalg.norm(b - a)) / step)))
        f = np.linspace(0.0, 1.0, k + 1)[1:-1, None]
        out.append(a[None] * (1.0 - f) + b[None] * f)
    return np.concatenate(out)


# --------------------------------------------------------------------------- stage


class FreeSpaceMapper:
    """Merges the views' free space in the model frame (stateful stage).

    ``update(matches, pose, t)``: ``pose`` is the robot's pose in the model
    frame when the pair was taken (the wall model's pose). ``body_radius``
    is the robot's footprint, always free where the robot has been.
    """

    def __init__(self, cfg: FreeSpaceConfig, head: TrinocularHead, body_radius: float) -> None:
        if not body_radius > 0:
            raise ValueError(f"FreeSpaceMapper: body_radius must be > 0, got {body_radius}")
        if cfg.min_range >= cfg.max_range:
            raise ValueError(
                "FreeSpaceMapper: mapping.free_space.min_range must be below max_range, got "
                f"{cfg.min_range} >= {cfg.max_range}"
            )
        self.cfg = cfg
        self.head = head
        self.body_radius = float(body_radius)
        self._pass_width = 2.0 * body_radius + 2.0 * cfg.wall_margin
        r = max(1, int(round(cfg.wall_margin / cfg.resolution)))
        self._margin_kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        self._cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
        self.reset()

    def reset(self) -> None:
        """Forget the merged free space."""
        self._cells: NDArray[np.uint8] | None = None
        self._low_hits: NDArray[np.uint8] | None = None
        self._match_hits: NDArray[np.uint8] | None = None
        self._free_views: NDArray[np.uint8] | None = None
        self._traversed: NDArray[np.uint8] | None = None
        self._solid_hits: NDArray[np.uint8] | None = None
        self._view_solid = np.zeros(0, dtype=np.int64)
        self._view_trusted = np.zeros(0, dtype=bool)
        self._views: list[MatchView] = []
        self._low_pose: SE2 | None = None
        self._origin = (0.0, 0.0)
        self._last: SE2 | None = None
        self._pending = 0.0
        self._erosion = 0.0
        self._erosions = 0
        self._t = 0.0
        self._polygon = np.zeros((0, 2))

    def update(
        self,
        matches: EdgeMatches,
        pose: SE2,
        t: float,
        low: tuple[NDArray[np.float64], NDArray[np.bool_]] | None = None,
        odom: SE2 | None = None,
    ) -> FreeSpace:
        """Integrate one view seen from ``pose`` (model frame) at time ``t``;
        ``low`` are the view's low obstacles (:func:`low_obstacles`), robot
        frame; ``odom`` is the same pose in the odometry frame, where the
        parallax check compares views (it has no jumps where the model's pose
        is corrected; None: ``pose``)."""
        check_stage_input("FreeSpaceMapper.update", "matches", matches, EdgeMatches)
        check_stage_input("FreeSpaceMapper.update", "pose", pose, SE2, "an SE2")
        if odom is not None:
            check_stage_input("FreeSpaceMapper.update", "odom", odom, SE2, "an SE2")
        check_stage_time("FreeSpaceMapper.update", t)
        cfg = self.cfg
        self._t = float(t)
        view = view_polygon(matches, self.head, cfg, self._pass_width)
        poly = pose.apply(view.vertices) if view is not None else np.zeros((0, 2))
        reach = poly if poly.shape[0] else np.zeros((0, 2))
        self._ensure(np.concatenate([reach, pose.translation[None]]), 2.0 * self.body_radius)
        self._erode_for_motion(pose)
        low_pts = np.zeros((0, 2))
        if low is not None and view is not None:
            low = _under_horizon(low[0], low[1], view, self.head, cfg.low_horizon_gap)
        if low is not None and low[0].shape[0]:
            low_pts = pose.apply(low[0])
            if self._new_low_view(pose):
                ref = self.head.reference.mount
                self._add_low(low_pts, low[1], pose.apply(np.array([[ref.x, ref.y]]))[0])
            low_pts = _along(low_pts, low[1], cfg.resolution)
        self._view_solid = np.zeros(0, dtype=np.int64)
        self._view_trusted = np.zeros(0, dtype=bool)
        verified = self._verify(matches, pose if odom is None else odom)
        if view is not None:
            ref = self.head.reference.mount
            cam = pose.apply(np.array([[ref.x, ref.y]]))[0]
            solid = pose.apply(view.solid.reshape(-1, 2)).reshape(-1, 2, 2)
            trusted = verified[view.solid_pair] & verified[view.solid_pair + 1]
            self._add_view(poly, solid, trusted, cam, low_pts)
            self._carve(matches, pose, verified)
        self._add_footprint(pose)
        self._polygon = poly
        return self._message(pose)

    def _verify(self, matches: EdgeMatches, pose: SE2) -> NDArray[np.bool_]:
        """Which matches (N,) count as solid evidence on strong free floor:
        the well localised ones a shifted earlier view confirms
        (:func:`parallax_verified`, views compared at ``pose``, odometry
        frame); all of them with ``verify_baseline`` 0."""
        cfg = self.cfg
        n = len(matches)
        if cfg.verify_baseline <= 0.0:
            return np.ones(n, dtype=bool)
        good = matches.depth_sigma <= cfg.carve_max_sigma
        ref = self.head.reference.mount
        now = MatchView(
            camera=pose.apply(np.array([[ref.x, ref.y]]))[0],
            points=pose.apply(matches.points[good, :2]) if np.any(good) else np.zeros((0, 2)),
            sigma=matches.depth_sigma[good],
            sign=matches.sign[good],
        )
        out = np.zeros(n, dtype=bool)
        out[good] = parallax_verified(now, self._views, cfg)
        self._views.append(now)
        del self._views[: -cfg.verify_views]
        return out

    # ------------------------------------------------------------------ raster

    def _ensure(self, pts: NDArray[np.float64], pad: float) -> None:
        """Grow the raster so that ``pts`` (M, 2) plus ``pad`` lie inside."""
        cfg = self.cfg
        res = cfg.resolution
        lo = pts.min(axis=0) - pad
        hi = pts.max(axis=0) + pad
        if self._cells is None:
            half = 0.5 * cfg.initial_size
            c = 0.5 * (lo + hi)
            lo = np.minimum(lo, c - half)
            hi = np.maximum(hi, c + half)
            ox = math.floor(lo[0] / res) * res
            oy = math.floor(lo[1] / res) * res
            w = int(math.ceil((hi[0] - ox) / res))
            h = int(math.ceil((hi[1] - oy) / res))
            self._origin = (ox, oy)
            self._cells = np.zeros((h, w), dtype=np.uint8)
            self._low_hits = np.zeros((h, w), dtype=np.uint8)
            self._match_hits = np.zeros((h, w), dtype=np.uint8)
            self._free_views = np.zeros((h, w), dtype=np.uint8)
            self._traversed = np.zeros((h, w), dtype=np.uint8)
            self._solid_hits = np.zeros((h, w), dtype=np.uint8)
            return
        h, w = self._cells.shape
        ox, oy = self._origin
        j0 = math.floor((lo[0] - ox) / res)
        i0 = math.floor((lo[1] - oy) / res)
        j1 = math.ceil((hi[0] - ox) / res)
        i1 = math.ceil((hi[1] - oy) / res)
        if j0 >= 0 and i0 >= 0 and j1 <= w and i1 <= h:
            return
        grow = int(math.ceil(cfg.grow_margin / res))
        limit = int(math.ceil(cfg.max_size / res))
        left = grow if j0 < 0 else 0
        left = max(left, -j0) if j0 < 0 else 0
        below = max(grow, -i0) if i0 < 0 else 0
        rightw = max(grow, j1 - w) if j1 > w else 0
        above = max(grow, i1 - h) if i1 > h else 0
        # Never beyond max_size on a side: clip the growth.
        left = min(left, max(0, limit - w))
        rightw = min(rightw, max(0, limit - w - left))
        below = min(below, max(0, limit - h))
        above = min(above, max(0, limit - h - below))
        if left == rightw == below == above == 0:
            return
        assert self._low_hits is not None and self._match_hits is not None
        assert self._free_views is not None

        def grow_(old: NDArray[np.uint8]) -> NDArray[np.uint8]:
            out = np.zeros((h + below + above, w + left + rightw), dtype=np.uint8)
            out[below : below + h, left : left + w] = old
            return out

        self._cells = grow_(self._cells)
        self._low_hits = grow_(self._low_hits)
        self._match_hits = grow_(self._match_hits)
        self._free_views = grow_(self._free_views)
        self._traversed = grow_(self._traversed)
        self._solid_hits = grow_(self._solid_hits)
        self._origin = (ox - left * res, oy - below * res)

    def _to_cells(self, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        """Model-frame points (M, 2) -> raster coordinates (column, row), cell units."""
        res = self.cfg.resolution
        return np.stack(
            [(pts[:, 0] - self._origin[0]) / res - 0.5, (pts[:, 1] - self._origin[1]) / res - 0.5],
            axis=-1,
        )

    def _erode_for_motion(self, pose: SE2) -> None:
        cfg = self.cfg
        if self._last is not None:
            step = self._last.between(pose)
            grow = cfg.erosion_per_m * math.hypot(step.x, step.y) + cfg.erosion_per_rad * abs(
                step.theta
            )
            self._pending += grow
            self._erosion += grow
        self._last = pose
        assert self._cells is not None
        while self._pending >= cfg.resolution:
            self._pending -= cfg.resolution
            free = (self._cells & FREE).astype(np.uint8)
            # Alternate a cross and a square: an octagon, close to a disc.
            kernel = self._cross if self._erosions % 2 == 0 else np.ones((3, 3), np.uint8)
            kept = cv2.erode(free, kernel, borderValue=0)
            self._cells &= ~FREE
            self._cells |= kept
            self._erosions += 1

    def _add_view(
        self,
        poly: NDArray[np.float64],
        solid: NDArray[np.float64],
        trusted: NDArray[np.bool_],
        cam: NDArray[np.float64],
        low_pts: NDArray[np.float64],
    ) -> None:
        assert self._cells is not None
        cfg = self.cfg
        h, w = self._cells.shape
        c = self._to_cells(poly)
        j0 = max(0, int(math.floor(c[:, 0].min())) - 3)
        i0 = max(0, int(math.floor(c[:, 1].min())) - 3)
        j1 = min(w, int(math.ceil(c[:, 0].max())) + 4)
        i1 = min(h, int(math.ceil(c[:, 1].max())) + 4)
        if j1 <= j0 or i1 <= i0:
            return
        local = np.zeros((i1 - i0, j1 - j0), dtype=np.uint8)
        fixed = np.round((c - [j0, i0]) * (1 << _SHIFT)).astype(np.int32)
        cv2.fillPoly(local, [fixed.reshape(-1, 1, 2)], 1, lineType=cv2.LINE_8, shift=_SHIFT)
        seen = local.astype(bool)
        free = cv2.erode(local, self._margin_kernel, borderValue=0).astype(bool)
        # Near the cameras the view is bounded by its field of view, not by
        # matches (none lies nearer than min_range): no wall to keep the
        # margin from. Eroded, a small body whose cameras sit near its rim
        # would see no floor beside it.
        near = (cfg.min_range - cfg.wall_margin) / cfg.resolution
        if near > 0.0:
            cc = self._to_cells(cam[None])[0]
            n = int(math.ceil(near)) + 1
            a0, a1 = max(i0, int(cc[1]) - n), min(i1, int(cc[1]) + n + 2)
            b0, b1 = max(j0, int(cc[0]) - n), min(j1, int(cc[0]) + n + 2)
            if a1 > a0 and b1 > b0:
                ci, cj = np.mgrid[a0:a1, b0:b1]
                disc = np.hypot(cj - cc[0], ci - cc[1]) <= near
                box = (slice(a0 - i0, a1 - i0), slice(b0 - j0, b1 - j0))
                free[box] |= seen[box] & disc
        window = self._cells[i0:i1, j0:j1]
        shadow = self._shadows(window, seen, (i0, j0), cam, low_pts, poly[1:-1])
        if shadow is not None:
            hidden, stale = shadow
            window[stale] &= ~FREE
            seen &= ~hidden
            free &= ~hidden
        # The view's solid segments (closing ribbons) are obstacle evidence.
        ribbon = np.zeros(0, dtype=np.int64)
        ribbon_trusted = np.zeros(0, dtype=bool)
        if solid.shape[0]:
            cc = self._to_cells(solid.reshape(-1, 2)).reshape(-1, 2, 2)
            fc = np.round(cc * (1 << _SHIFT)).astype(np.int32)
            per = [self._ribbon_cells(a, b) for a, b in fc]
            ribbon = np.unique(np.concatenate(per))
            sure = [c for c, t in zip(per, trusted, strict=True) if t]
            ribbon_trusted = (
                np.isin(ribbon, np.concatenate(sure)) if sure else np.zeros(ribbon.shape, bool)
            )
        window[seen] = (window[seen] | SEEN) & ~(OBSTACLE | RIBBON | CONFIRMED)
        assert self._match_hits is not None and self._solid_hits is not None
        assert self._free_views is not None
        self._match_hits[i0:i1, j0:j1][seen] = 0
        # The ribbons lie on the view's own boundary: seen, but not seen free.
        keep = self._solid_hits.reshape(-1)[ribbon]
        self._solid_hits[i0:i1, j0:j1][seen] = 0
        self._solid_hits.reshape(-1)[ribbon] = keep
        # A view that marks a cell with its own ribbon has not seen it free.
        counted = free.copy()
        ri, rj = np.divmod(ribbon, self._cells.shape[1])
        mine = (ri >= i0) & (ri < i1) & (rj >= j0) & (rj < j1)
        counted[ri[mine] - i0, rj[mine] - j0] = False
        views = self._free_views[i0:i1, j0:j1]
        views[counted] = np.minimum(views[counted], 254) + 1
        window[free] |= FREE
        window[(window & LOW) > 0] &= ~FREE
        cells = self._cells.reshape(-1)
        cells[ribbon[(cells[ribbon] & OBSTACLE) == 0]] |= RIBBON
        cells[ribbon] |= OBSTACLE
        self._view_solid = ribbon
        self._view_trusted = ribbon_trusted

    def _shadows(
        self,
        window: NDArray[np.uint8],
        inside: NDArray[np.bool_],
        corner: tuple[int, int],
        cam: NDArray[np.float64],
        low_pts: NDArray[np.float64],
        bounds: NDArray[np.float64],
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]] | None:
        """What low obstacles hide of a view (window cells, bool).

        The horizon rays pass over a low obstacle, so the floor behind it (seen
        from ``cam``, model frame) is not seen free: ``hidden``, behind the
        view's low obstacles (``low_pts``, model frame) or the known ones (LOW
        cells) inside the view. ``stale``: merged free space up to
        ``low_shadow_depth`` behind a known low obstacle inside the view, which
        an earlier view that did not see the obstacle may have freed. None when
        nothing is hidden.

        A known LOW cell within ``low_radius`` (and a cell) of one of the
        view's bounding matches (``bounds``, model frame) is the foot of what
        the horizon band sees there, not an object it passes over: seen
        through a doorway, a jamb's inflated foot would otherwise shadow a
        sliver of the corridor behind it."""
        cfg = self.cfg
        res = cfg.resolution
        i0, j0 = corner
        li, lj = np.nonzero(inside & ((window & LOW) > 0))
        if li.shape[0] == 0 and low_pts.shape[0] == 0:
            return None
        known = np.stack(
            [self._origin[0] + (j0 + lj + 0.5) * res, self._origin[1] + (i0 + li + 0.5) * res],
            axis=-1,
        )
        if known.shape[0] and bounds.shape[0]:
            d = known[:, None, :] - bounds[None, :, :]
            foot = np.min(np.hypot(d[..., 0], d[..., 1]), axis=1) <= cfg.low_radius + res
            known = known[~foot]
        n_bins = _SHADOW_BINS
        width = 2.0 * math.pi / n_bins

        def nearest(pts: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
            """Range of the nearest occluder per bearing bin (inf where none)."""
            out = np.full(n_bins, np.inf)
            if pts.shape[0] == 0:
                return out
            d = pts - cam
            r = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-3)
            b = np.arctan2(d[:, 1], d[:, 0])
            half = np.arcsin(np.minimum(1.0, radius / r))
            lo = np.floor((b - half + math.pi) / width).astype(np.int64)
            hi = np.floor((b + half + math.pi) / width).astype(np.int64)
            span = hi - lo + 1
            start = np.repeat(lo - np.concatenate([[0], np.cumsum(span)[:-1]]), span)
            idx = (start + np.arange(int(span.sum()))) % n_bins
            np.minimum.at(out, idx, np.repeat(r, span))
            return out

        cell_half = 0.5 * math.sqrt(2.0) * res
        near_known = nearest(known, cell_half)
        near_all = np.minimum(near_known, nearest(low_pts, max(cfg.low_radius, cell_half)))
        ci, cj = np.nonzero(inside)
        dx = self._origin[0] + (j0 + cj + 0.5) * res - cam[0]
        dy = self._origin[1] + (i0 + ci + 0.5) * res - cam[1]
        r = np.hypot(dx, dy)
        k = np.floor((np.arctan2(dy, dx) + math.pi) / width).astype(np.int64) % n_bins
        hidden = np.zeros(inside.shape, dtype=bool)
        stale = np.zeros(inside.shape, dtype=bool)
        hidden[ci, cj] = r > near_all[k]
        stale[ci, cj] = (r > near_known[k]) & (r <= near_known[k] + cfg.low_shadow_depth)
        return hidden, stale

    def _ribbon_cells(self, a: NDArray[np.int32], b: NDArray[np.int32]) -> NDArray[np.int64]:
        """Flat raster indices of the cells along a closing ribbon (fixed-point
        cell coordinates), two cells wide."""
        assert self._cells is not None
        h, w = self._cells.shape
        x0, y0 = int(min(a[0], b[0])) >> _SHIFT, int(min(a[1], b[1])) >> _SHIFT
        x1, y1 = int(max(a[0], b[0])) >> _SHIFT, int(max(a[1], b[1])) >> _SHIFT
        j0, i0 = max(0, x0 - 2), max(0, y0 - 2)
        j1, i1 = min(w, x1 + 3), min(h, y1 + 3)
        if j1 <= j0 or i1 <= i0:
            return np.zeros(0, dtype=np.int64)
        mask = np.zeros((i1 - i0, j1 - j0), dtype=np.uint8)
        off = np.array([j0 << _SHIFT, i0 << _SHIFT], dtype=np.int32)
        pa, pb = a - off, b - off
        cv2.line(mask, (int(pa[0]), int(pa[1])), (int(pb[0]), int(pb[1])), 1, 2, cv2.LINE_8, _SHIFT)
        hi, hj = np.nonzero(mask)
        return (hi + i0).astype(np.int64) * w + (hj + j0)

    def _new_low_view(self, pose: SE2) -> bool:
        """Low obstacles count once per viewpoint: the same view repeats its
        mismatches, so hits add up only after the robot moved
        ``low_view_spacing`` (or turned a tenth of a radian per 0.1 m of it)."""
        last = self._low_pose
        if last is not None:
            step = last.between(pose)
            moved = math.hypot(step.x, step.y) + abs(step.theta)
            if moved < self.cfg.low_view_spacing:
                return False
        self._low_pose = pose
        return True

    def _add_low(
        self, pts: NDArray[np.float64], joined: NDArray[np.bool_], cam: NDArray[np.float64]
    ) -> None:
        """Mark low obstacles (model frame points and the solid ribbons between
        them, seen from ``cam``), each ribbon ``low_depth`` deep behind its face."""
        assert self._cells is not None
        cfg = self.cfg
        h, w = self._cells.shape
        c = self._to_cells(pts)
        # The radius to 1/16 cell (a doorway keeps the width the robot needs).
        r = max(1 << _SHIFT, int(round(cfg.low_radius / cfg.resolution * (1 << _SHIFT))))
        thick = max(1, int(round(2.0 * cfg.low_radius / cfg.resolution)))
        mask = np.zeros((h, w), dtype=np.uint8)
        fc = np.round(c * (1 << _SHIFT)).astype(np.int32)
        for m in range(fc.shape[0]):
            cv2.circle(mask, (int(fc[m, 0]), int(fc[m, 1])), r, 1, -1, cv2.LINE_8, _SHIFT)
        for m in np.flatnonzero(joined):
            cv2.line(
                mask,
                (int(fc[m, 0]), int(fc[m, 1])),
                (int(fc[m + 1, 0]), int(fc[m + 1, 1])),
                1,
                thick,
                cv2.LINE_8,
                _SHIFT,
            )
        if cfg.low_depth > 0.0 and np.any(joined):
            # A face (a solid ribbon) is seen, the body behind it is not: the
            # object is taken as low_depth deep along the rays. (A lone match
            # may be a jamb's foot: no depth, so doorways stay open.)
            ray = pts - cam
            unit = ray / np.maximum(np.linalg.norm(ray, axis=1), 1e-9)[:, None]
            back = np.round(self._to_cells(pts + unit * cfg.low_depth) * (1 << _SHIFT))
            bc = back.astype(np.int32)
            for m in np.flatnonzero(joined):
                quad = np.stack([fc[m], fc[m + 1], bc[m + 1], bc[m]]).reshape(-1, 1, 2)
                cv2.fillConvexPoly(mask, quad, 1, cv2.LINE_8, _SHIFT)
        assert self._low_hits is not None
        hit = mask.astype(bool)
        self._low_hits[hit] = np.minimum(self._low_hits[hit], 254) + 1
        low = hit & (self._low_hits >= cfg.low_min_views)
        self._cells[low] = (self._cells[low] | LOW) & ~FREE

    def _carve(self, matches: EdgeMatches, pose: SE2, verified: NDArray[np.bool_]) -> None:
        """Matches are solid: mark the cells around the well localised ones, and
        take their free space (and behind them) where it yields (:meth:`_yields`),
        with the view's closing ribbons; only ``verified`` matches (N,) and
        trusted ribbons count towards repeated evidence."""
        assert self._cells is not None and self._match_hits is not None
        assert self._free_views is not None
        cfg = self.cfg
        good = matches.depth_sigma <= cfg.carve_max_sigma
        if not np.any(good):
            self._take(self._view_solid, self._view_trusted, ribbon=True)
            return
        pts = pose.apply(matches.points[good, :2])
        c = self._to_cells(pts)
        r = cfg.carve_radius / cfg.resolution
        h, w = self._cells.shape
        rr = int(math.ceil(r))
        offs = np.arange(-rr, rr + 1)
        dj, di = np.meshgrid(offs, offs)
        disc = (dj**2 + di**2) <= r * r + 1e-9
        dj, di = dj[disc], di[disc]
        ci = np.rint(c[:, 1]).astype(np.int64)[:, None] + di[None, :]
        cj = np.rint(c[:, 0]).astype(np.int64)[:, None] + dj[None, :]
        inside = (ci >= 0) & (ci < h) & (cj >= 0) & (cj < w)
        ref = self.head.reference.mount
        rng = np.hypot(matches.points[good, 0] - ref.x, matches.points[good, 1] - ref.y)
        near = np.broadcast_to((rng <= cfg.confirm_range)[:, None], inside.shape)[inside]
        sure = np.broadcast_to(verified[good][:, None], inside.shape)[inside]
        owner = np.broadcast_to(np.arange(pts.shape[0])[:, None], inside.shape)[inside]
        flat_all = ci[inside] * w + cj[inside]
        cells = self._cells.reshape(-1)
        # Near matches confirm, once per view however many cover a cell (far
        # ones move with the heading's error: 1 degree is 5 cm at 3 m). All of
        # them, verified or not: the planner's doorway passages give way to
        # what is not confirmed, and someone may be standing there.
        flat = np.unique(flat_all[near])
        hits = self._match_hits.reshape(-1)
        hits[flat] = np.minimum(hits[flat], 254) + 1
        cells[flat[hits[flat] >= cfg.confirm_views]] |= CONFIRMED
        cells[flat_all] = (cells[flat_all] & ~RIBBON) | OBSTACLE
        # Matches of every range and the closing ribbons count once per view
        # towards taking free space many views saw.
        mine = np.unique(flat_all)
        gave = self._take(mine, np.isin(mine, flat_all[sure]))
        rib = ~np.isin(self._view_solid, flat_all)
        self._take(self._view_solid[rib], self._view_trusted[rib], ribbon=True)
        yields = gave[np.searchsorted(mine, flat_all)]
        if cfg.carve_depth <= 0.0:
            return
        # Behind a seen surface lies its solid body, not free space (what an
        # earlier view from a less well known pose may have put there): behind
        # the matches whose own cells gave way.
        carved = np.zeros(pts.shape[0], dtype=bool)
        carved[owner[yields]] = True
        if not np.any(carved):
            return
        pts = pts[carved]
        cam = pose.apply(np.array([[ref.x, ref.y]]))[0]
        ray = pts - cam
        unit = ray / np.maximum(np.linalg.norm(ray, axis=1), 1e-9)[:, None]
        s = np.arange(0.5 * cfg.resolution, cfg.carve_depth + 1e-9, 0.5 * cfg.resolution)
        behind = pts[:, None, :] + unit[:, None, :] * s[None, :, None]
        cb = self._to_cells(behind.reshape(-1, 2))
        bi, bj = np.rint(cb[:, 1]).astype(np.int64), np.rint(cb[:, 0]).astype(np.int64)
        ok = (bi >= 0) & (bi < h) & (bj >= 0) & (bj < w)
        back = bi[ok] * w + bj[ok]
        cells[back] &= ~FREE
        self._free_views.reshape(-1)[back] = 0

    def _take(
        self, flat: NDArray[np.int64], counted: NDArray[np.bool_], ribbon: bool = False
    ) -> NDArray[np.bool_]:
        """This view marked these cells (flat indices, unique) solid, by a
        match or (``ribbon``) by a closing ribbon only: count it where the
        evidence is verified (``counted``, per cell), and take their free
        space where they yield (:meth:`_yields`; a ribbon, an assumption
        between two matches, never where the body has been). Returns which
        cells (like ``flat``) gave way."""
        assert self._cells is not None and self._solid_hits is not None
        assert self._free_views is not None
        hits = self._solid_hits.reshape(-1)
        c = flat[counted]
        hits[c] = np.minimum(hits[c], 254) + 1
        yields = self._yields(flat)
        if ribbon:
            assert self._traversed is not None
            yields &= self._traversed.reshape(-1)[flat] == 0
        gone = flat[yields]
        self._cells.reshape(-1)[gone] &= ~FREE
        self._free_views.reshape(-1)[gone] = 0
        return yields

    def _weak(self, flat: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Which raster cells (flat indices) were seen free in fewer than
        ``strong_free_views`` views (all of them when that is 0)."""
        assert self._free_views is not None
        n = self.cfg.strong_free_views
        if n <= 0:
            return np.ones(flat.shape, dtype=bool)
        return self._free_views.reshape(-1)[flat] < n

    def _yields(self, flat: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Which raster cells (flat indices) give their free space to a match:
        the weak ones (:meth:`_weak`), and those marked solid (by a match or a
        closing ribbon) in ``confirm_views`` views since last seen free."""
        assert self._solid_hits is not None
        repeated = self._solid_hits.reshape(-1)[flat] >= self.cfg.confirm_views
        return self._weak(flat) | repeated

    def _add_footprint(self, pose: SE2) -> None:
        assert self._cells is not None
        c = self._to_cells(pose.translation[None])[0]
        r = self.body_radius / self.cfg.resolution
        h, w = self._cells.shape
        rr = int(math.ceil(r))
        i0, i1 = max(0, int(c[1]) - rr - 1), min(h, int(c[1]) + rr + 2)
        j0, j1 = max(0, int(c[0]) - rr - 1), min(w, int(c[0]) + rr + 2)
        if i1 <= i0 or j1 <= j0:
            return
        ii, jj = np.mgrid[i0:i1, j0:j1]
        # Cells entirely inside the footprint: their far corner within the radius.
        far = np.hypot(np.abs(jj - c[0]) + 0.5, np.abs(ii - c[1]) + 0.5) <= r
        window = self._cells[i0:i1, j0:j1]
        window[far] = (window[far] | FREE | SEEN) & ~(OBSTACLE | LOW | RIBBON | CONFIRMED)
        assert self._match_hits is not None and self._solid_hits is not None
        self._match_hits[i0:i1, j0:j1][far] = 0
        self._solid_hits[i0:i1, j0:j1][far] = 0
        # Where the body has been is floor: strongly free, and no ribbon (an
        # assumption) takes it.
        assert self._free_views is not None and self._traversed is not None
        views = self._free_views[i0:i1, j0:j1]
        views[far] = np.maximum(views[far], self.cfg.strong_free_views)
        if self.cfg.strong_free_views > 0:
            self._traversed[i0:i1, j0:j1][far] = 1

    def _message(self, pose: SE2) -> FreeSpace:
        assert self._cells is not None
        return FreeSpace(
            t=self._t,
            polygon=self._polygon.copy(),
            cells=self._cells.copy(),
            origin=self._origin,
            resolution=self.cfg.resolution,
            pose=pose,
            erosion=self._erosion,
        )
