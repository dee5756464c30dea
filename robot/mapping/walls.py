"""Wall model from edge matches: spines, walls, doors (Mobi, Triendl and Kriegman 1987).

The paper's model of a building: a flat floor carrying straight vertical
walls with hinged doors, plus "other objects" the model cannot explain.
Per stereo pair (:meth:`WallMapper.update`):

1. Tentative walls (:func:`tentative_walls`): ribbons between neighbouring
   matches whose grey levels look alike in both images, of plausible length,
   with both ends well localised.
2. Main wall direction (:func:`main_direction`): the ribbons' direction
   angles are clustered with weights proportional to their lengths; the most
   prominent angle is the direction of the main walls. Buildings also have
   perpendicular walls, so with ``orthogonal`` the angles are folded modulo
   90 degrees and spines run along both axes. The direction is fixed while
   the robot still stands where it started (the odometry heading is exact
   there), as the consensus of the start views (:func:`consensus_direction`:
   a view that took the wrong ribbon does not drag it), each from its wall
   lines of three matches or more (a lone ribbon between two objects of an
   open floor is no wall), and stays the reference of the model afterwards.
   When the start views see no such line (an open room, its walls far
   behind people), the robot goes on learning it as it moves, each view's
   error widened by the pose's heading error, and fixes it once
   ``direction_min_views`` views agree on it (counted, not weighted: one
   line of people at a table, seen once, is no wall); until then the
   compass alone holds the heading.
3. Pose correction (the odometry correction by vision of Mobi's companion
   papers), an extended Kalman filter on the robot's pose in the model
   frame: the odometry's translation predicts it, with its turn corrected by
   a visual compass (the bearings of the far edges seen in this view and the
   last); the matches that lie on known spines correct it (a point on a
   spine measures the robot's distance from it and, with its range, the
   heading); on walls not yet in the model, the deviation of the view's
   fitted wall lines from the main direction corrects the heading; edges
   seen again after a loop or a turn on the spot (point landmarks,
   :mod:`robot.mapping.edge_landmarks`) correct the whole pose, along a
   corridor too, where the spines only fix the distance from the walls. The model
   frame is the odometry frame with this correction: it equals the odometry
   (and simulator world) frame at the start, and the robot's pose in it is
   ``correction @ odom``. With ``heading_correction`` off the two frames
   are the same.
   Heading anchor: the main direction comes from the start views only, and a
   few tenths of a degree off it turns the whole model (and every pose
   localised against it) about the start, by centimetres per metre. The
   start pose is exact, so the bearings of the start views' edges are too:
   the same edges seen later from nearer (precise depth) should appear from
   the start camera at those bearings; the difference, in a scalar Kalman
   filter, rotates the model (directions, spines, doors, objects, pose) back
   about the start camera (:meth:`WallMapper._anchor_view`).
4. Wall spines: unbounded vertical planes (lines seen from above) through
   the walls, along an axis. The wall ribbons of a view are grouped by axis,
   the side they are seen from and their offset; each group is an
   observation of a spine, merged into the model's spine of the same axis
   and side within the gate (offsets as weighted means, variances from the
   matches' depth sigmas and the heading uncertainty times the range), or
   starting a new one. A spine is one face of a wall: the two faces of a wall
   are seen from opposite sides and stay apart.
5. Doors (:func:`door_candidates`): the ribbon between two not necessarily
   neighbouring matches that are ``door_min_width`` to ``door_max_width``
   apart, have edges of strong brightness difference, are dark inside and
   bright outside or the reverse, and lie on one spine (the paper's four
   rules); a closed one is also plain inside (few edges, little spread: a
   poster of the same width is not a door). Once a spine's usual wall grey
   level is known (the mode of its wall ribbons' grey levels by length), a
   door's inside must differ from it by ``door_contrast``: the bright wall
   between two dark doors is no door. If the ribbons inside
   look alike in both images it is a closed door, if they look very
   different (or the matches inside lie far behind the spine: a room seen
   through the doorway) an open door (unless more than
   ``door_max_inner_edges`` matches inside lie on the spine: no opening,
   just a door), otherwise just a door. Doors are merged by position along
   their spine; their kind is the majority vote; doors on one spine do not
   overlap (of two that do, the one seen in more views stays).
6. Walls: each spine keeps a 1-D evidence raster along its direction
   (``bin_size``); wall ribbons vote for the bins they cover, doors cut
   their doorway out of it; runs of voted bins are the wall segments.
7. Other objects: tentative walls not explained by a spine (a pillar, a box,
   a diagonal wall), merged by their end points.

Angles are radians, lengths metres; the model frame is described above.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from robot.core.camera import TrinocularHead
from robot.core.config import WallModelConfig
from robot.core.errors import check_stage_input, check_stage_time
from robot.core.geometry import SE2, point_set_diameter, wrap_angle
from robot.mapping.edge_landmarks import EdgeLandmarks, EdgeObservations, point_covariance
from robot.perception.edge_stereo import EdgeMatches
from robot.perception.visual_compass import CompassTurn

KINDS = ("wall", "closed_door", "open_door", "door", "other")
"""Names of the segment kinds, indexed by ``WallModel.segment_kind``."""
WALL, CLOSED_DOOR, OPEN_DOOR, DOOR, OTHER = range(5)
_GREY_BINS = 64
"""Bins of a spine's wall grey-level histogram."""
_DOOR_KINDS = (CLOSED_DOOR, OPEN_DOOR, DOOR)


# --------------------------------------------------------------------------- message


@dataclass(frozen=True)
class WallModel:
    """The accumulated wall model at one instant, in the model frame.

    The model frame is the odometry frame corrected by the wall directions
    (see the module docstring); it equals the odometry frame at the start.
    """

    t: float
    """Time of the last stereo pair integrated, s."""
    pose: SE2
    """Robot pose in the model frame at ``t``."""
    correction: SE2
    """Model-from-odometry transform: ``pose = correction @ odom``."""
    position_sigma: float
    """Uncertainty of the position of ``pose``, m (1 sigma, mean of x and y)."""
    heading_sigma: float
    """Uncertainty of the heading of ``pose``, rad (1 sigma)."""
    localised_points: int
    """Wall points of the last view that corrected the pose against the spines."""
    main_direction: float | None
    """Direction of the main walls, rad in [0, pi) (None until found)."""
    spine_direction: NDArray[np.float64]
    """Direction of each spine (S,), rad in [0, pi)."""
    spine_offset: NDArray[np.float64]
    """Signed distance of each spine line from the origin along its normal
    (-sin, cos) of the direction (S,), m."""
    spine_sigma: NDArray[np.float64]
    """Uncertainty of each spine's offset (S,), m (1 sigma)."""
    spine_extent: NDArray[np.float64]
    """Observed extent of each spine along its direction (S, 2): first and last
    coordinate ``direction . p`` of the walls seen on it, m."""
    spine_support: NDArray[np.float64]
    """Total length of wall ribbons observed on each spine (S,), m (summed over views)."""
    spine_side: NDArray[np.int8]
    """Side each spine is seen from (S,): +1 from the side its normal points to, -1 the other."""
    segment_start: NDArray[np.float64]
    """Start point of each segment (K, 2), model frame, m."""
    segment_end: NDArray[np.float64]
    """End point of each segment (K, 2), model frame, m."""
    segment_kind: NDArray[np.int8]
    """Kind of each segment (K,): index into ``KINDS``."""
    segment_spine: NDArray[np.intp]
    """Spine each segment lies on (K,); -1 for other objects."""
    segment_observations: NDArray[np.int32]
    """Views that saw each segment (K,) (wall segments: the most-voted bin's count)."""
    view_walls: NDArray[np.float64]
    """Tentative walls of the last view (M, 2, 2): end points, model frame, m."""
    landmark_pairs: int = 0
    """Edges of the last view that corrected the pose as landmarks (count)."""
    landmarks: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    """Confirmed edge landmarks (L, 2), model frame, m."""

    @property
    def n_spines(self) -> int:
        return int(self.spine_offset.shape[0])

    def spine_endpoints(self) -> NDArray[np.float64]:
        """End points (S, 2, 2) of each spine over its observed extent, model frame, m."""
        d = np.stack([np.cos(self.spine_direction), np.sin(self.spine_direction)], axis=-1)
        n = np.stack([-d[:, 1], d[:, 0]], axis=-1)
        base = n * self.spine_offset[:, None]
        a = base + d * self.spine_extent[:, 0:1]
        b = base + d * self.spine_extent[:, 1:2]
        return np.stack([a, b], axis=1)

    def segments_of_kind(self, kind: int) -> NDArray[np.float64]:
        """End points (M, 2, 2) of the segments of ``kind`` (an index into KINDS)."""
        sel = self.segment_kind == kind
        return np.stack([self.segment_start[sel], self.segment_end[sel]], axis=1)

    def doors(self) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
        """Centres (D, 2) and kinds (D,) of the doors of any kind."""
        sel = np.isin(self.segment_kind, _DOOR_KINDS)
        centre = 0.5 * (self.segment_start[sel] + self.segment_end[sel])
        return centre, self.segment_kind[sel]


# --------------------------------------------------------------------------- per-view functions


def tentative_walls(
    matches: EdgeMatches, camera_xy: NDArray[np.float64], cfg: WallModelConfig
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Ribbons (N-1,) that look like walls, and the uncertainty of their direction.

    A tentative wall looks alike in both images (``wall_similarity``), has a
    plausible length and a direction known within ``max_angle_sigma_deg``.
    The direction error comes from each end's depth error, which moves the
    end along its ray from the camera at ``camera_xy`` (robot frame): only
    the part across the ribbon turns it, so a wall seen at a grazing angle
    stays precise far out. Returns (mask, direction sigma in rad).
    """
    n = len(matches)
    if n < 2:
        return np.zeros(0, dtype=bool), np.zeros(0)
    p = matches.points[:, :2]
    sig = point_sigmas(matches, camera_xy, cfg)
    ray = _unit(p - camera_xy)
    vec = p[1:] - p[:-1]
    length = _norm(vec)
    u = vec / np.maximum(length, 1e-9)[:, None]
    across_a = np.abs(ray[:-1, 0] * u[:, 1] - ray[:-1, 1] * u[:, 0]) * sig[:-1]
    across_b = np.abs(ray[1:, 0] * u[:, 1] - ray[1:, 1] * u[:, 0]) * sig[1:]
    floor = cfg.point_sigma_floor
    sigma_angle = np.sqrt(across_a**2 + across_b**2 + 2 * floor**2) / np.maximum(length, 1e-9)
    mask = (
        (matches.ribbon_similarity >= cfg.wall_similarity)
        & (length >= cfg.min_ribbon)
        & (length <= cfg.max_ribbon)
        & (sigma_angle <= math.radians(cfg.max_angle_sigma_deg))
    )
    return mask, sigma_angle


def _alike(matches: EdgeMatches, cfg: WallModelConfig) -> NDArray[np.bool_]:
    """Ribbons (N-1,) alike in both images and of a plausible wall length."""
    p = matches.points[:, :2]
    length = _norm(p[1:] - p[:-1])
    return (
        (matches.ribbon_similarity >= cfg.wall_similarity)
        & (length >= cfg.min_ribbon)
        & (length <= cfg.max_ribbon)
    )


def point_sigmas(
    matches: EdgeMatches, camera_xy: NDArray[np.float64], cfg: WallModelConfig
) -> NDArray[np.float64]:
    """Error of each match along its ray from the camera (N,), m (1 sigma).

    ``depth_sigma`` is along the optical axis; along the ray it is larger by
    1 / cos(bearing).
    """
    ray = _unit(matches.points[:, :2] - camera_xy)
    return matches.depth_sigma / np.maximum(ray[:, 0], 0.2)


def _norm(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Lengths of the rows of ``v`` (..., 2)."""
    return np.hypot(v[..., 0], v[..., 1])


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / np.maximum(_norm(v), 1e-9)[:, None]


def main_direction(
    angles: NDArray[np.float64], weights: NDArray[np.float64], period: float, tolerance: float
) -> tuple[float, float]:
    """Most prominent direction of ``angles`` (rad) modulo ``period``.

    A length-weighted circular histogram (1 degree bins, smoothed over the
    tolerance) gives the peak; the weighted circular mean of the angles
    within ``tolerance`` of it refines it. Returns (direction in
    [0, period), weight within tolerance); (nan, 0) without angles.
    """
    a = np.asarray(angles, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    if a.shape[0] == 0 or not np.any(w > 0):
        return math.nan, 0.0
    scale = 2.0 * math.pi / period
    bins = max(8, int(round(period / math.radians(1.0))))
    idx = np.floor((np.mod(a, period) / period) * bins).astype(np.intp) % bins
    hist = np.bincount(idx, weights=w, minlength=bins)
    half = max(1, int(round(tolerance / period * bins)))
    kernel_offsets = np.arange(-half, half + 1)
    smooth = np.zeros(bins)
    for k in kernel_offsets:
        smooth += np.roll(hist, k)
    # The middle of the highest plateau: a box-smoothed cluster of equal
    # angles is flat over the kernel, and its first bin lies a tolerance off.
    top = smooth >= smooth.max() * (1.0 - 1e-12)
    first = int(np.argmax(top))
    run = first
    while run + 1 < bins and top[run + 1]:
        run += 1
    peak = (0.5 * (first + run) + 0.5) / bins * period
    dev = np.abs(_wrap_period(a - peak, period))
    near = dev <= tolerance
    if not np.any(near):
        return float(peak), 0.0
    z = np.sum(w[near] * np.exp(1j * scale * a[near]))
    mean = (math.atan2(z.imag, z.real) / scale) % period
    return float(mean), float(np.sum(w[near]))


_MAX_DIRECTION_VIEWS = 400
"""Views kept while the main direction is still being learned (the oldest go)."""


def consensus_direction(phi: NDArray[np.float64], var: NDArray[np.float64], period: float) -> float:
    """The direction most views agree on: the weighted mean of the estimates
    ``phi`` (K,) (rad, modulo ``period``) of variance ``var`` (K,) that lie
    within 3 sigma of the estimate with the most weight within 3 sigma of it.

    A view that fixes its direction from the wrong ribbon (a door leaf, a
    room wall seen through a doorway) would otherwise drag the mean by its
    share of the weight: one view in twenty at 17 degrees moves it by one.
    """
    return consensus_views(phi, var, period)[0]


def consensus_views(
    phi: NDArray[np.float64], var: NDArray[np.float64], period: float, by_count: bool = False
) -> tuple[float, int]:
    """:func:`consensus_direction` and the number of views that agree on it.

    With ``by_count`` the estimate most other views lie near is the mode, not
    the one with the most weight near it, and the direction is the median of
    the views near it: views from one pose share its error, and two precise
    views of the wrong line would outweigh twenty views of a wall taken with
    a less certain heading.
    """
    w = 1.0 / var
    sd = np.sqrt(var)
    d = _wrap_period(phi[None, :] - phi[:, None], period)  # (K, K): j relative to i
    near = np.abs(d) <= 3.0 * sd[None, :]
    mode = int(np.argmax(near.sum(axis=1) if by_count else (near * w[None, :]).sum(axis=1)))
    keep = near[mode]
    if not by_count:
        mean = phi[mode] + float(np.sum(w[keep] * d[mode, keep]) / np.sum(w[keep]))
        return float(mean % period), int(np.count_nonzero(keep))
    # By count: the median of the views near the mode, re-centred once on the
    # views within 3 sigma of it (a weighted mean would hand the precise few
    # back the say that counting took from them).
    centre = phi[mode] + float(np.median(d[mode, keep]))
    rel = _wrap_period(phi - centre, period)
    again = np.abs(rel) <= 3.0 * sd
    if np.any(again):
        keep = again
        centre += float(np.median(rel[keep]))
    return float(centre % period), int(np.count_nonzero(keep))


def _wrap_period(x: NDArray[np.float64] | float, period: float) -> NDArray[np.float64]:
    """Wrap angles into [-period/2, period/2)."""
    return (np.asarray(x, dtype=np.float64) + 0.5 * period) % period - 0.5 * period


def robust_line(
    t: NDArray[np.float64],
    o: NDArray[np.float64],
    sigma: NDArray[np.float64],
    iterations: int = 4,
) -> tuple[float, float] | None:
    """Slope of the line ``o = a + slope * t`` through points with errors
    ``sigma`` (all (N,)), robust to outliers (Tukey's biweight, c = 4.685).

    Walls carry recessed doors and mismatches with heavy tails; the biweight
    lets the majority surface decide. Returns (slope, its variance) or None
    when fewer than 3 points keep weight or they do not span a line.
    """
    w0 = 1.0 / sigma**2
    w = w0.copy()
    slope = 0.0
    var = math.inf
    for _ in range(iterations):
        sw = float(np.sum(w))
        if sw <= 0.0 or np.count_nonzero(w) < 3:
            return None
        tm = float(np.sum(w * t)) / sw
        om = float(np.sum(w * o)) / sw
        stt = float(np.sum(w * (t - tm) ** 2))
        if stt <= 1e-12:
            return None
        slope = float(np.sum(w * (t - tm) * (o - om))) / stt
        z = (o - om - slope * (t - tm)) / (4.685 * sigma)
        w = w0 * np.where(np.abs(z) < 1.0, (1.0 - z**2) ** 2, 0.0)
        var = 1.0 / stt
    if np.count_nonzero(w) < 3:
        return None
    return slope, var


def pairwise_slope(
    t: NDArray[np.float64], o: NDArray[np.float64], sigma: NDArray[np.float64], min_span: float
) -> tuple[float, float] | None:
    """Slope of the line ``o = a + slope * t`` as the weighted median of the
    slopes between all pairs of points at least ``min_span`` apart along t
    (Theil and Sen), weights span^2 over the pair's variance.

    A wall carries recessed doors a few centimetres behind its face: pairs
    within one surface agree, pairs across surfaces scatter, and the median
    keeps to the majority. Returns (slope, its variance) or None without pairs.
    """
    i, j = np.triu_indices(t.shape[0], k=1)
    dt = t[j] - t[i]
    keep = np.abs(dt) >= max(min_span, 1e-9)
    if np.count_nonzero(keep) < 2:
        return None
    i, j, dt = i[keep], j[keep], dt[keep]
    slopes = (o[j] - o[i]) / dt
    var = (sigma[i] ** 2 + sigma[j] ** 2) / dt**2
    w = 1.0 / var
    order = np.argsort(slopes, kind="stable")
    cw = np.cumsum(w[order])
    k = int(np.searchsorted(cw, 0.5 * cw[-1]))
    med = float(slopes[order][min(k, order.shape[0] - 1)])
    # Spread: the weighted median absolute deviation, over the independent points.
    dev = np.abs(slopes - med)
    od = np.argsort(dev, kind="stable")
    cd = np.cumsum(w[od])
    mad = float(dev[od][min(int(np.searchsorted(cd, 0.5 * cd[-1])), od.shape[0] - 1)])
    n_eff = max(1.0, t.shape[0] / 2.0)
    sd = max(1.4826 * mad, math.sqrt(1.0 / float(np.sum(w)))) / math.sqrt(n_eff)
    return med, sd * sd


@dataclass(frozen=True)
class DoorCandidate:
    """A door seen in one view (before merging)."""

    i: int
    """First match (reference image order)."""
    j: int
    """Second match."""
    kind: int
    """CLOSED_DOOR, OPEN_DOOR or DOOR."""
    contrast: float
    """Smallest brightness difference between inside and outside, grey levels."""


def door_candidates(
    matches: EdgeMatches,
    points: NDArray[np.float64],
    on_spine: NDArray[np.intp],
    behind: NDArray[np.float64],
    cfg: WallModelConfig,
    wall_grey: NDArray[np.float64] | None = None,
) -> list[DoorCandidate]:
    """Doors of one view by the paper's four rules, non-overlapping, best first.

    ``points`` are the matches in the model frame (N, 2); ``on_spine`` the
    spine each match lies on (N,) (-1 none); ``behind`` how far each match
    lies behind that spine as seen from the robot (N,), m (for open doors).
    ``wall_grey`` (N,) is the usual grey level of the wall of each match's
    spine (NaN unknown): where known, a door's inside is not that wall (it
    differs by ``door_contrast``), so the bright wall between two dark doors
    or cabinets is no door. An open door shows
    what lies behind its wall: not more than ``door_max_inner_edges``
    matches on the spine inside it.
    """
    n = len(matches)
    if n < 2:
        return []
    i, j = _index_pairs(n, cfg.door_max_span)
    width = _norm(points[j] - points[i])
    ok = (width >= cfg.door_min_width) & (width <= cfg.door_max_width)
    ok &= (on_spine[i] >= 0) & (on_spine[i] == on_spine[j])
    ok &= (matches.depth_sigma[i] <= cfg.max_depth_sigma) & (
        matches.depth_sigma[j] <= cfg.max_depth_sigma
    )
    g = matches.grey_ref
    out_l, in_l = g[i, 0], g[i, 1]
    in_r, out_r = g[j, 0], g[j, 1]
    dark_inside = np.minimum(out_l, out_r) - np.maximum(in_l, in_r)
    bright_inside = np.minimum(in_l, in_r) - np.maximum(out_l, out_r)
    contrast = np.maximum(dark_inside, bright_inside)
    sign = matches.sign
    pattern = ((sign[i] < 0) & (sign[j] > 0) & (dark_inside >= cfg.door_contrast)) | (
        (sign[i] > 0) & (sign[j] < 0) & (bright_inside >= cfg.door_contrast)
    )
    ok &= pattern
    if wall_grey is not None:
        wg = wall_grey[i]
        inside = np.abs(0.5 * (in_l + in_r) - wg) >= cfg.door_contrast
        ok &= ~np.isfinite(wg) | inside
    cand = np.flatnonzero(ok)
    if cand.shape[0] == 0:
        return []
    order = cand[np.argsort(-contrast[cand], kind="stable")]
    taken = np.zeros(n, dtype=bool)
    rib = matches.ribbon_similarity
    out: list[DoorCandidate] = []
    for c in order:
        a, b = int(i[c]), int(j[c])
        if np.any(taken[a : b + 1]):
            continue
        inner_sim = rib[a:b]
        inner_pts = np.arange(a + 1, b)
        far = inner_pts.shape[0] > 0 and bool(np.any(behind[inner_pts] > cfg.open_depth))
        on_wall = np.count_nonzero(
            (on_spine[inner_pts] == on_spine[a])
            & (np.abs(behind[inner_pts]) <= cfg.door_spine_distance)
        )
        looks_open = far or float(inner_sim.min()) < cfg.open_similarity
        if looks_open and not far and on_wall > cfg.door_max_inner_edges:
            # Unlike in the two images, but a surface on the spine all across:
            # no opening (a textured leaf), just a door.
            kind = DOOR
        elif looks_open:
            kind = OPEN_DOOR
        elif not _plain_inside(matches, a, b, cfg):
            continue  # a poster or a picture on the wall, not a door leaf
        elif float(inner_sim.min()) >= cfg.wall_similarity and (
            inner_pts.shape[0] == 0 or bool(np.all(np.abs(behind[inner_pts]) <= cfg.open_depth))
        ):
            kind = CLOSED_DOOR
        else:
            kind = DOOR
        taken[a : b + 1] = True
        out.append(DoorCandidate(a, b, kind, float(contrast[c])))
    return out


def compass_consensus(
    diff: NDArray[np.float64], ok: NDArray[np.bool_], tol: float
) -> NDArray[np.float64] | None:
    """The bearing differences (one per edge of this view) that agree on the
    turn most edges support, rad; None when no turn stands out.

    ``diff`` (N, M) is the bearing of each edge of the last view minus where
    the odometry predicts each edge of this view, ``ok`` (N, M) the pairs that
    may be partners. Every candidate pair proposes its difference as the
    turn; its support is the number of edges of this view with a candidate
    within ``tol`` of it. The best must have at least twice the support of
    any proposal more than ``2 tol`` away (a repeated pattern gives two
    turns alike: none is taken). Each supporting edge gives its candidate
    nearest the turn.
    """
    ii, jj = np.nonzero(ok)
    if ii.shape[0] == 0:
        return None
    e = diff[ii, jj]
    n = diff.shape[0]
    close = np.abs(e[:, None] - e[None, :]) <= tol  # (P, P)
    onehot = np.zeros((e.shape[0], n))
    onehot[np.arange(e.shape[0]), ii] = 1.0
    support = np.count_nonzero(close.astype(np.float64) @ onehot, axis=1)
    # The most support; among equals the smallest turn.
    best = int(np.lexsort((np.abs(e), -support))[0])
    rivals = np.abs(e - e[best]) > 2.0 * tol
    if np.any(rivals) and 2 * int(support[rivals].max()) > int(support[best]):
        return None
    near = close[best]
    dist = np.where(near, np.abs(e - e[best]), np.inf)
    per_edge = np.full(n, np.inf)
    np.minimum.at(per_edge, ii, dist)
    pick = near & (dist == per_edge[ii])
    # One per edge (the first of equals).
    _, first = np.unique(ii[pick], return_index=True)
    return e[np.flatnonzero(pick)[first]]


@functools.lru_cache(maxsize=256)
def _index_pairs(n: int, span: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs (i, j) with 1 <= j - i <= span below ``n``, by span (read only)."""
    ii = [np.arange(0, n - s) for s in range(1, min(span, n - 1) + 1)]
    jj = [np.arange(s, n) for s in range(1, min(span, n - 1) + 1)]
    i, j = np.concatenate(ii), np.concatenate(jj)
    i.flags.writeable = False
    j.flags.writeable = False
    return i, j


def _plain_inside(matches: EdgeMatches, a: int, b: int, cfg: WallModelConfig) -> bool:
    """A door leaf is plain between its jambs: few edges and little grey-level
    spread (a poster of the same width has a picture and text)."""
    u0, u1 = float(matches.u_ref[a]), float(matches.u_ref[b])
    pos = matches.left_edges.positions
    inner = np.count_nonzero((pos > u0 + 2.0) & (pos < u1 - 2.0))
    if inner > cfg.door_max_inner_edges:
        return False
    std = matches.ribbon_std_ref[a:b]
    return bool(std.shape[0] == 0 or float(std.max()) <= cfg.door_max_std)


# --------------------------------------------------------------------------- model state


@dataclass
class _Spine:
    axis: int
    side: int
    offset: float
    info: float
    """Summed weight (1 / variance) of the observations merged, 1/m^2."""
    floor: float
    """Least variance of the offset, m^2."""
    support: float
    lo: int
    """Bin index of votes[0]."""
    votes: NDArray[np.int32]
    extent: list[float]
    seen_frames: int = 0
    version: int = 0
    """Bumped whenever the votes change."""
    voted_version: int = 0
    """Bumped whenever the set of bins with ``min_wall_votes`` may change
    (invalidates ``cache``)."""
    cache: tuple[object, ...] | None = None
    """Wall runs of the last message: (key, voted mask, run starts, run bounds)."""
    grey_hist: NDArray[np.float64] = field(default_factory=lambda: np.zeros(_GREY_BINS))
    """Length of the wall ribbons seen on the spine by their mean grey level
    (reference image), in bins of 256 / _GREY_BINS grey levels, m."""

    grey_mode: float | None = None
    """Cached ``wall_grey`` (None: to compute)."""

    def add_grey(self, grey: NDArray[np.float64], length: NDArray[np.float64]) -> None:
        k = np.clip((grey * (_GREY_BINS / 256.0)).astype(np.intp), 0, _GREY_BINS - 1)
        self.grey_hist += np.bincount(k, weights=length, minlength=_GREY_BINS)
        self.grey_mode = None

    def wall_grey(self, min_length: float) -> float:
        """The usual grey level of the wall (the mode of its ribbons' grey levels,
        by length), grey levels; NaN before ``min_length`` m of wall were seen."""
        if self.grey_mode is None:
            h = self.grey_hist
            if float(h.sum()) < min_length:
                self.grey_mode = math.nan
            else:
                smooth = np.convolve(h, (0.5, 1.0, 0.5), mode="same")
                self.grey_mode = (int(np.argmax(smooth)) + 0.5) * (256.0 / _GREY_BINS)
        return self.grey_mode

    def vote(self, t0: float, t1: float, bin_size: float, threshold: int) -> None:
        """One view's wall evidence over [t0, t1] (m along the spine); bins that
        reach ``threshold`` votes change the wall runs."""
        a, b = (t0, t1) if t0 <= t1 else (t1, t0)
        k0, k1 = math.floor(a / bin_size), math.floor(b / bin_size)
        self._ensure(k0, k1)
        span = self.votes[k0 - self.lo : k1 - self.lo + 1]
        span += 1
        self.version += 1
        if np.any(span == threshold):
            self.voted_version += 1
        self.extent[0] = min(self.extent[0], a)
        self.extent[1] = max(self.extent[1], b)

    def _ensure(self, k0: int, k1: int) -> None:
        hi = self.lo + self.votes.shape[0] - 1
        if k0 >= self.lo and k1 <= hi:
            return
        new_lo = min(self.lo, k0) - 16
        new_hi = max(hi, k1) + 16
        grown = np.zeros(new_hi - new_lo + 1, dtype=np.int32)
        grown[self.lo - new_lo : self.lo - new_lo + self.votes.shape[0]] = self.votes
        self.lo = new_lo
        self.votes = grown

    @property
    def var(self) -> float:
        """Variance of the offset, m^2."""
        return 1.0 / self.info + self.floor

    def observe(self, offset: float, var: float) -> None:
        """Merge an observation (weighted mean)."""
        w = 1.0 / var
        self.offset = (self.info * self.offset + w * offset) / (self.info + w)
        self.info += w

    def absorb(self, other: _Spine) -> None:
        w1, w2 = self.info, other.info
        self.offset = (w1 * self.offset + w2 * other.offset) / (w1 + w2)
        self.info = w1 + w2
        self.support += other.support
        self.seen_frames += other.seen_frames
        self._ensure(other.lo, other.lo + other.votes.shape[0] - 1)
        s = other.lo - self.lo
        self.votes[s : s + other.votes.shape[0]] += other.votes
        self.voted_version += 1
        self.version += 1
        self.grey_hist += other.grey_hist
        self.grey_mode = None
        self.extent = [min(self.extent[0], other.extent[0]), max(self.extent[1], other.extent[1])]


@dataclass
class _Door:
    spine: _Spine
    t0: float
    t1: float
    weight: float
    votes: NDArray[np.int32] = field(default_factory=lambda: np.zeros(5, dtype=np.int32))
    n: int = 0

    @property
    def centre(self) -> float:
        return 0.5 * (self.t0 + self.t1)

    @property
    def kind(self) -> int:
        v = self.votes
        for k in (CLOSED_DOOR, OPEN_DOOR):
            if 2 * v[k] > self.n:
                return k
        return DOOR


_Association = tuple[
    NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]
]
"""Matches on spines: (match indices, normals (M, 2), offsets (M,), variances (M,))."""


@dataclass(frozen=True)
class _ViewGroup:
    """Wall ribbons of one view on one axis, side and offset (a spine observation)."""

    axis: int
    side: int
    ribbons: NDArray[np.intp]
    points: NDArray[np.intp]


# --------------------------------------------------------------------------- stage


class WallMapper:
    """Accumulates the wall model over the robot's moves (stateful stage).

    ``update(matches, odom_pose, t)`` integrates one view: ``odom_pose`` is
    the robot's odometry pose when the pair was taken. The camera position
    comes from the stereo head (rays from the reference camera).

    The robot's pose in the model frame is tracked by an extended Kalman
    filter (see the module docstring, step 3).
    """

    def __init__(self, cfg: WallModelConfig, head: TrinocularHead) -> None:
        _check_config(cfg)
        self.cfg = cfg
        self.head = head
        m = head.reference.mount
        self._cam = np.array([m.x, m.y])
        self._fx = head.intrinsics.fx
        self._landmarks = EdgeLandmarks(cfg.landmarks)
        self._period = 0.5 * math.pi if cfg.orthogonal else math.pi
        self._tol = math.radians(cfg.direction_tolerance_deg)
        self.reset()

    def reset(self) -> None:
        """Forget the model and the pose correction."""
        self._pose: SE2 | None = None
        self._odom: SE2 | None = None
        self._cov = np.zeros((3, 3))
        self._start_var = 0.0
        self._direction: float | None = None
        self._axes: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
        self._axes_f: list[tuple[tuple[float, float], tuple[float, float]]] = []
        self._axis_angle: list[float] = []
        self._axis_sign: list[int] = []
        # Heading anchor: the last start view's edges (see _anchor_view).
        self._anchor: tuple[NDArray[np.float64], ...] | None = None
        self._anchor_cam = np.zeros(2)
        self._start_view: tuple[NDArray[np.float64], tuple[NDArray[np.float64], ...]] | None = None
        self._anchor_last: SE2 | None = None
        self._anchor_var = math.radians(self.cfg.heading_meas_floor_deg) ** 2
        self._anchor_turn = 0.0
        self._dir_views: list[tuple[float, float, float, float]] = []  # phi, var, x, y
        """Each view's main direction (rad, folded), its variance (rad^2) and
        where it was taken (model frame x, y, m)."""
        self._dir_by_count: tuple[float, int] = (0.0, 0)
        """The views' consensus by count and how many agree on it (kept with the views)."""
        self._dir_support = 0.0
        self._spines: list[_Spine] = []
        self._doors: list[_Door] = []
        self._other_ends = np.zeros((0, 2, 2))
        self._other_n = np.zeros(0, dtype=np.int64)
        self._t = 0.0
        self._view_walls = np.zeros((0, 2, 2))
        self._frames = 0
        self._localised = 0
        self._landmark_pairs = 0
        self._landmarks.reset()
        # Odometer: distance driven (m) and angle turned (rad) since the start.
        self._travel = 0.0
        self._turned = 0.0
        self._prev: EdgeMatches | None = None
        self._image: NDArray[np.uint8] | None = None

    # ------------------------------------------------------------------ public

    @property
    def pose(self) -> SE2 | None:
        """Robot pose in the model frame after the last update (None before the first)."""
        return self._pose

    @property
    def ready(self) -> bool:
        """The main direction is fixed (the model has its reference)."""
        return self._direction is not None

    def update(
        self,
        matches: EdgeMatches,
        odom_pose: SE2,
        t: float,
        image: NDArray[np.uint8] | None = None,
        compass: CompassTurn | None = None,
    ) -> WallModel:
        """Integrate one view and return the model.

        ``image`` is the reference image of the view (optional): with it a door's
        jambs must continue down towards the floor (a poster hangs higher).
        ``compass`` (optional) is the feature compass's measurement of the
        odometry's turn error since the last view, fused with the edge compass.
        """
        check_stage_input("WallMapper.update", "matches", matches, EdgeMatches)
        check_stage_input("WallMapper.update", "odom_pose", odom_pose, SE2, "an SE2")
        check_stage_time("WallMapper.update", t)
        if image is not None and (
            not isinstance(image, np.ndarray) or image.ndim != 2 or image.dtype != np.uint8
        ):
            raise ValueError("WallMapper.update: image must be a (H, W) uint8 array")
        if compass is not None:
            check_stage_input("WallMapper.update", "compass", compass, CompassTurn)
        self._image = image
        self._predict(odom_pose, matches, compass)
        self._t = float(t)
        self._frames += 1
        self._integrate(matches)
        self._image = None
        return self._message()

    # ------------------------------------------------------------------ pose filter

    def _predict(self, odom: SE2, matches: EdgeMatches, compass: CompassTurn | None = None) -> None:
        cfg = self.cfg
        if self._pose is None or self._odom is None:
            self._pose = odom
            self._odom = odom
            return
        step = self._odom.between(odom)
        self._odom = odom
        dist = math.hypot(step.x, step.y)
        self._travel += dist
        self._turned += abs(step.theta)
        var_h = (math.radians(cfg.heading_noise_deg) ** 2) * dist + (
            math.radians(cfg.heading_rot_noise_deg) ** 2
        ) * abs(step.theta)
        self._start_var += var_h
        if not cfg.heading_correction:
            self._pose = odom
            return
        # Visual compass: the turn between this view and the last from the
        # bearings of the edges seen in both (far ones move little with the
        # translation, which the odometry gives well).
        turn = self._visual_turn(matches, step, var_h)
        if compass is not None and compass.turn is not None:
            # Two measurements of the same turn error: inverse-variance mean.
            if turn is None:
                turn = (compass.turn, compass.variance)
            else:
                w0, w1 = 1.0 / turn[1], 1.0 / compass.variance
                turn = ((w0 * turn[0] + w1 * compass.turn) / (w0 + w1), 1.0 / (w0 + w1))
        if turn is not None:
            eps, var_v = turn
            step = SE2(step.x, step.y, step.theta + eps)
            var_h = var_v
        p = self._pose
        c, s = math.cos(p.theta), math.sin(p.theta)
        dxw, dyw = c * step.x - s * step.y, s * step.x + c * step.y
        f = np.array([[1.0, 0.0, -dyw], [0.0, 1.0, dxw], [0.0, 0.0, 1.0]])
        new = p @ step
        # Equal noise along and across the motion: isotropic in any frame.
        q = np.diag([cfg.odom_noise**2 * dist, cfg.odom_noise**2 * dist, var_h])
        self._cov = f @ self._cov @ f.T + q
        self._pose = new

    def _visual_turn(
        self, matches: EdgeMatches, step: SE2, var_odo: float
    ) -> tuple[float, float] | None:
        """Correction of the odometry's turn since the last view (rad, variance).

        Each match of this view, moved into the last view's robot frame by
        the odometry step, should appear at the bearing of an edge of the last
        view of the same sign and grey levels, within ``compass_window_sigmas``
        of the odometry's turn; over the matches farther than
        ``compass_min_range`` (little parallax), the median bearing
        difference of the pairs that agree on one turn
        (:func:`compass_consensus`, or with ``compass_consensus_deg`` 0 of
        the pairs without a rival candidate) corrects the turn. None with
        fewer than ``compass_min_edges`` such pairs.
        """
        cfg = self.cfg
        prev = self._prev
        self._prev = matches
        if prev is None or len(matches) == 0 or len(prev) == 0:
            return None
        cam = self._cam
        p = matches.points[:, :2]
        far = _norm(p - cam) >= cfg.compass_min_range
        if np.count_nonzero(far) < cfg.compass_min_edges:
            return None
        moved = step.apply(p[far]) - cam
        b_pred = np.arctan2(moved[:, 1], moved[:, 0])
        q = prev.points[:, :2] - cam
        b_prev = np.arctan2(q[:, 1], q[:, 0])
        window = max(
            math.radians(cfg.compass_window_deg), cfg.compass_window_sigmas * math.sqrt(var_odo)
        )
        diff = b_prev[None, :] - b_pred[:, None]  # (N, M)
        grey = np.abs(prev.grey_ref[None, :, :] - matches.grey_ref[far][:, None, :]).sum(axis=2)
        ok = (
            (np.abs(diff) <= window)
            & (prev.sign[None, :] == matches.sign[far][:, None])
            & (grey <= cfg.compass_grey_tolerance)
        )
        if cfg.compass_consensus_deg > 0.0:
            found = compass_consensus(diff, ok, math.radians(cfg.compass_consensus_deg))
            if found is None or found.shape[0] < cfg.compass_min_edges:
                return None
            eps = found
        else:
            # Unambiguous pairs: exactly one candidate both ways.
            one = ok.sum(axis=1) == 1
            cols = np.argmax(ok, axis=1)
            unique = one & (ok.sum(axis=0)[cols] == 1)
            if np.count_nonzero(unique) < cfg.compass_min_edges:
                return None
            eps = diff[np.flatnonzero(unique), cols[unique]]
        med = float(np.median(eps))
        mad = float(np.median(np.abs(eps - med)))
        n = eps.shape[0]
        sd = max(1.4826 * mad / math.sqrt(n), math.radians(cfg.compass_noise_deg))
        if abs(med) > window:
            return None
        return med, sd * sd

    def _apply_update(
        self,
        h: NDArray[np.float64],
        r: NDArray[np.float64],
        residual_fn: object,
        cap_heading: bool = True,
    ) -> int:
        """Robust iterated update with scalar measurements.

        ``h`` (M, 3) Jacobians, ``r`` (M,) variances and ``residual_fn(x)``
        the residuals (M,) at a pose ``x`` = (x, y, theta). Tukey weights on
        the residuals normalised by their predicted spread reject points that
        do not belong. With ``cap_heading`` the view's heading information is
        capped by scaling all of it (points on lines measure the heading and
        the offset together); without, the caller bounds the result. Returns
        the number of measurements that kept weight.
        """
        assert self._pose is not None
        x0 = np.array(self._pose.as_tuple())
        p0 = self._cov + np.eye(3) * 1e-12
        info0 = _inv3(p0)
        spread4 = 4.685 * np.sqrt(r + np.sum((h @ p0) * h, axis=1))
        prior = info0 @ x0
        cap = 1.0 / math.radians(self.cfg.heading_meas_floor_deg) ** 2
        x = x0.copy()
        kept = 0
        cov = p0
        for _ in range(3):
            z = residual_fn(x)  # type: ignore[operator]
            u = z / spread4
            w = np.maximum(1.0 - u * u, 0.0)
            w *= w
            w /= r
            kept = int(np.count_nonzero(w))
            if kept == 0:
                return 0
            hw = h * w[:, None]
            meas = hw.T @ h
            # One view's errors are not independent (edges share the image,
            # spines their history): cap its heading information.
            if cap_heading and meas[2, 2] > cap:
                scale = cap / meas[2, 2]
                hw *= scale
                meas *= scale
            cov = _inv3(info0 + meas)
            x = cov @ (prior + hw.T @ (h @ x - z))
        self._pose = SE2(float(x[0]), float(x[1]), float(x[2]))
        self._cov = 0.5 * (cov + cov.T)
        return kept

    def _localise(
        self,
        p_robot: NDArray[np.float64],
        wall: NDArray[np.bool_],
        angle: NDArray[np.float64],
        sigma_r: NDArray[np.float64],
        ray_dir: NDArray[np.float64],
    ) -> int:
        """Correct the pose with the matches that lie on known spines.

        Two rounds of association: the end points of the view's wall ribbons
        and the matches within ``localise_near`` first (the pose may still be
        uncertain: far points would find the wrong spine), then, with the
        pose they give, every well localised match; the final update uses the
        second set. Returns
        the number of matches that kept weight.
        """
        assert self._pose is not None
        cfg = self.cfg
        spines = self._spine_table()
        if spines is None:
            return 0
        tol = min(self._tol + 3.0 * math.sqrt(self._cov[2, 2]), 0.45 * self._period)
        rng = _norm(p_robot - self._cam)
        near = rng <= cfg.localise_near
        candidates: list[NDArray[np.bool_]] = []
        for axis in range(self._n_axes()):
            phi = self._direction_or_zero() + axis * 0.5 * math.pi
            rib = wall & (np.abs(_wrap_period(angle - phi, math.pi)) <= tol)
            member = near.copy()
            member[:-1] |= rib
            member[1:] |= rib
            candidates.append(member)
        prior_pose, prior_cov = self._pose, self._cov.copy()
        first = self._associate(p_robot, candidates, spines, sigma_r, ray_dir)
        if first is None or self._solve(p_robot, *first) < cfg.min_localise_points:
            self._pose, self._cov = prior_pose, prior_cov
            return 0
        second = self._associate(p_robot, None, spines, sigma_r, ray_dir)
        self._pose, self._cov = prior_pose, prior_cov
        if second is None:
            return self._solve(p_robot, *first)
        return self._solve(p_robot, *second)

    def _spine_table(
        self,
    ) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], NDArray[np.intp]] | None:
        """The credible spines as arrays: axis, offset, variance and side (S,);
        None without any."""
        spines = [sp for sp in self._spines if self._credible(sp)]
        if not spines:
            return None
        return (
            np.array([sp.axis for sp in spines], dtype=np.intp),
            np.array([sp.offset for sp in spines]),
            np.array([sp.var for sp in spines]),
            np.array([sp.side for sp in spines], dtype=np.intp),
        )

    def _credible(self, sp: _Spine) -> bool:
        """A spine to localise against: seen in several views, with enough wall
        along a long enough stretch (an object's edge is no wall)."""
        cfg = self.cfg
        return (
            sp.support >= cfg.min_spine_support
            and sp.seen_frames >= cfg.min_spine_views
            and sp.extent[1] - sp.extent[0] >= cfg.min_spine_length
        )

    def _associate(
        self,
        p_robot: NDArray[np.float64],
        candidates: list[NDArray[np.bool_]] | None,
        spines: tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], NDArray[np.intp]],
        sigma_r: NDArray[np.float64],
        ray_dir: NDArray[np.float64],
    ) -> (
        tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
        | None
    ):
        """Nearest facing spine within the gate for each candidate of each axis:
        (match indices, normals (M, 2), offsets, variances), or None if too few.
        ``candidates`` masks (N,) per axis (None: every match); ``spines`` is
        the table of :meth:`_spine_table`."""
        assert self._pose is not None
        cfg = self.cfg
        s_axis, s_off, s_var, s_side = spines
        pose = self._pose
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        rot = np.array([[c, s], [-s, c]])  # row vectors: robot -> model frame
        q = p_robot @ rot
        q[:, 0] += pose.x
        q[:, 1] += pose.y
        cam = self._cam @ rot + pose.translation
        axes = self._n_axes()
        nrm = np.array([self._axes[k][1] for k in range(axes)])  # (A, 2)
        o = q @ nrm.T  # (N, A)
        sig_n = np.hypot(sigma_r[:, None] * np.abs((ray_dir @ rot) @ nrm.T), cfg.point_sigma_floor)
        # Pose uncertainty along each normal: h = (n, n x (q - t)), h P h^T.
        cov = self._cov
        lever = (q[:, 1] - pose.y)[:, None] * -nrm[None, :, 0] + (q[:, 0] - pose.x)[:, None] * nrm[
            None, :, 1
        ]
        a0 = np.sum((nrm @ cov[:2, :2]) * nrm, axis=1)
        a1 = 2.0 * (nrm @ cov[:2, 2])
        spread = sig_n**2 + a0 + a1 * lever + cov[2, 2] * lever**2  # (N, A)
        facing = (cam @ nrm.T)[s_axis] - s_off
        usable = sig_n <= cfg.max_localise_sigma
        idx, which, offsets, variances = [], [], [], []
        for axis in range(axes):
            cols = np.flatnonzero((s_axis == axis) & (facing * s_side > 0.0))
            if cols.shape[0] == 0:
                continue
            zs = np.abs(o[:, axis : axis + 1] - s_off[cols]) / np.sqrt(
                spread[:, axis : axis + 1] + s_var[cols]
            )
            best = np.argmin(zs, axis=1)
            ok = usable[:, axis] & (zs.min(axis=1) <= cfg.localise_gate)
            if candidates is not None:
                ok &= candidates[axis]
            sel = np.flatnonzero(ok)
            chosen = cols[best[sel]]
            idx.append(sel)
            which.append(np.full(sel.shape[0], axis))
            offsets.append(s_off[chosen])
            variances.append(sig_n[sel, axis] ** 2 + s_var[chosen])
        if not idx:
            return None
        ii = np.concatenate(idx)
        if ii.shape[0] < cfg.min_localise_points:
            return None
        return ii, nrm[np.concatenate(which)], np.concatenate(offsets), np.concatenate(variances)

    def _solve(
        self,
        p_robot: NDArray[np.float64],
        ii: NDArray[np.intp],
        nn: NDArray[np.float64],
        oo: NDArray[np.float64],
        var: NDArray[np.float64],
        cap_heading: bool = True,
    ) -> int:
        """Update the pose so that the matches ``ii`` (robot frame) lie on the
        lines of normals ``nn`` (M, 2) and offsets ``oo`` (M,) in the model
        frame (their spines), with variances ``var`` (M,)."""
        assert self._pose is not None
        pr = p_robot[ii]
        px, py = pr[:, 0], pr[:, 1]
        nx, ny = nn[:, 0], nn[:, 1]

        def residual(x: NDArray[np.float64]) -> NDArray[np.float64]:
            c, s = math.cos(x[2]), math.sin(x[2])
            return nx * (c * px - s * py + x[0]) + ny * (s * px + c * py + x[1]) - oo

        cc, ss = math.cos(self._pose.theta), math.sin(self._pose.theta)
        h = np.empty((pr.shape[0], 3))
        h[:, 0] = nx
        h[:, 1] = ny
        h[:, 2] = nx * -(ss * px + cc * py) + ny * (cc * px - ss * py)
        return self._apply_update(h, var, residual, cap_heading)

    def _cov_n(self, nrm: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Variance of each point's offset along ``nrm`` from the pose uncertainty (M,)."""
        assert self._pose is not None
        rel = q - self._pose.translation
        # h = (n_x, n_y, n x rel): h P h^T expanded for the symmetric P.
        c = self._cov
        h2 = nrm[0] * -rel[:, 1] + nrm[1] * rel[:, 0]
        a0 = float(nrm @ c[:2, :2] @ nrm)
        a1 = 2.0 * float(nrm @ c[:2, 2])
        return a0 + a1 * h2 + c[2, 2] * h2 * h2

    def _correct_heading(self, delta: float, var: float) -> None:
        """Heading update from a measured deviation ``delta`` of the wall lines (rad)."""
        assert self._pose is not None
        h = np.array([[0.0, 0.0, 1.0]])
        theta0 = self._pose.theta

        def residual(x: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.array([delta + wrap_angle(float(x[2]) - theta0)])

        self._apply_update(h, np.array([var]), residual)

    def _direction_or_zero(self) -> float:
        return 0.0 if self._direction is None else self._direction

    # ------------------------------------------------------------------ heading anchor

    def _start_edges(self, matches: EdgeMatches, sigma_r: NDArray[np.float64]) -> None:
        """Remember the edges of a start view (the pose is exact there): their
        bearings from the camera, model frame, are the anchor of the model's
        rotation. Occluding edges move with the viewpoint and are left out."""
        assert self._pose is not None
        keep = matches.occluding == 0
        p = self._pose.apply(matches.points[keep, :2])
        cam = self._pose.apply(self._cam)
        v = p - cam
        self._start_view = (
            cam,
            (
                np.arctan2(v[:, 1], v[:, 0]),
                _norm(v),
                sigma_r[keep],
                matches.sign[keep].copy(),
                matches.grey_ref[keep].copy(),
            ),
        )

    def _anchor_view(
        self, matches: EdgeMatches, q: NDArray[np.float64], sigma_r: NDArray[np.float64]
    ) -> None:
        """Measure the model's rotation about the start camera with this view.

        A precise match (``anchor_max_sigma``) within ``anchor_max_range`` of
        the start camera should appear from there at the bearing (within
        ``anchor_window_deg``) of a start edge of the same sign and grey
        levels (``compass_grey_tolerance``), at a range within 3 sigma of that
        edge's plus ``spine_separation``: the bearing differences, over the
        pairs found unambiguously, measure how far the model has turned about
        the start (a wall direction fixed a few tenths of a degree off turns
        every later pose with it). The weighted mean of a view's pairs updates
        a scalar Kalman filter of that rotation, one view per
        ``anchor_spacing`` of travel; its estimate rotates the model back at
        once.
        """
        cfg = self.cfg
        if self._anchor is None or cfg.anchor_max_sigma <= 0.0:
            return
        beta0, r0, s0, sign0, grey0 = self._anchor
        v = q - self._anchor_cam
        rng = _norm(v)
        assert self._pose is not None
        from_robot = _norm(q - self._pose.translation)
        ok = (sigma_r <= cfg.anchor_max_sigma) & (rng <= cfg.anchor_max_range)
        ok &= from_robot <= 0.5 * rng
        ok &= matches.occluding == 0
        sel = np.flatnonzero(ok)
        if sel.shape[0] < cfg.anchor_min_pairs or beta0.shape[0] == 0:
            return
        last = self._anchor_last
        assert self._pose is not None
        if last is not None and (
            self._pose.distance_to(last) + abs(wrap_angle(self._pose.theta - last.theta))
            < cfg.anchor_spacing
        ):
            return
        beta = np.arctan2(v[sel, 1], v[sel, 0])
        diff = _wrap_period(beta[:, None] - beta0[None, :], 2.0 * math.pi)  # (M, K)
        grey = np.abs(matches.grey_ref[sel][:, None, :] - grey0[None, :, :]).sum(axis=2)
        pair = (
            (np.abs(diff) <= math.radians(cfg.anchor_window_deg))
            & (matches.sign[sel][:, None] == sign0[None, :])
            & (grey <= cfg.compass_grey_tolerance)
            & (np.abs(rng[sel][:, None] - r0[None, :]) <= 3.0 * s0[None, :] + cfg.spine_separation)
        )
        one = pair.sum(axis=1) == 1
        cols = np.argmax(pair, axis=1)
        unique = one & (pair.sum(axis=0)[cols] == 1)
        if np.count_nonzero(unique) < cfg.anchor_min_pairs:
            return
        rows = np.flatnonzero(unique)
        eps = diff[rows, cols[unique]]
        pts = sel[rows]
        # Each pair's variance: the match's error and the pose's across the ray
        # from the start camera, over its range from there.
        u = v[pts] / rng[pts, None]
        nrm = np.column_stack([-u[:, 1], u[:, 0]])
        assert self._pose is not None
        rel = q[pts] - self._pose.translation
        h = np.column_stack([nrm, nrm[:, 0] * -rel[:, 1] + nrm[:, 1] * rel[:, 0]])
        ray = q[pts] - self._pose.apply(self._cam)
        across = np.abs(np.sum(ray * nrm, axis=1)) / np.maximum(_norm(ray), 1e-9)
        # The robot's heading error (anchor_heading_sigma_deg) turns the match
        # about the robot: near the start that is all a pair would measure.
        floor_h = math.radians(cfg.anchor_heading_sigma_deg) ** 2 * np.sum(rel * rel, axis=1)
        var = (
            np.sum((h @ self._cov) * h, axis=1)
            + floor_h
            + (sigma_r[pts] * across) ** 2
            + cfg.point_sigma_floor**2
        ) / rng[pts] ** 2 + math.radians(cfg.compass_noise_deg) ** 2
        med = float(np.median(eps))
        # The view's pairs share its pose error: one measurement per view.
        w = 1.0 / var
        keep = np.abs(eps - med) <= 3.0 * np.sqrt(var)
        if not np.any(keep):
            return
        mean = float(np.sum(w[keep] * eps[keep]) / np.sum(w[keep]))
        var_v = float(np.min(var[keep]))
        self._anchor_last = self._pose
        # Scalar Kalman update of the model's remaining rotation (prior mean 0:
        # each correction is applied at once), then rotate it away.
        gain = self._anchor_var / (self._anchor_var + var_v)
        turn = gain * mean
        self._anchor_var *= 1.0 - gain
        self._rotate_model(-turn, self._anchor_cam)
        self._anchor_turn -= turn

    def _rotate_model(self, angle: float, centre: NDArray[np.float64]) -> None:
        """Rotate the whole model (wall directions, spines, doors, other
        objects, the pose and its covariance) by ``angle`` (rad) about ``centre``
        (model frame)."""
        assert self._pose is not None and self._direction is not None
        c, s = math.cos(angle), math.sin(angle)
        rot = np.array([[c, -s], [s, c]])
        old = self._axes
        self._direction = self._direction + angle  # not wrapped: axes keep their index
        self._set_axes()
        cx, cy = float(centre[0]), float(centre[1])
        for sp in self._spines:
            d0, n0 = old[sp.axis]
            d1, n1 = self._axes[sp.axis]
            sp.offset += float(n1 @ centre - n0 @ centre)
            shift = float(d1 @ centre - d0 @ centre)
            sp.extent = [sp.extent[0] + shift, sp.extent[1] + shift]
            sp.lo += int(round(shift / self.cfg.bin_size))
            sp.voted_version += 1
        for door in self._doors:
            d0, _ = old[door.spine.axis]
            d1, _ = self._axes[door.spine.axis]
            shift = float(d1 @ centre - d0 @ centre)
            door.t0 += shift
            door.t1 += shift
        self._landmarks.rotate(angle, centre)
        if self._other_ends.shape[0]:
            self._other_ends = (self._other_ends - centre) @ rot.T + centre
        if self._view_walls.shape[0]:
            self._view_walls = (self._view_walls - centre) @ rot.T + centre
        p = self._pose
        x, y = p.x - cx, p.y - cy
        self._pose = SE2(cx + c * x - s * y, cy + s * x + c * y, p.theta + angle)
        j = np.eye(3)
        j[:2, :2] = rot
        self._cov = j @ self._cov @ j.T

    # ------------------------------------------------------------------ one view

    def _integrate(self, matches: EdgeMatches) -> None:
        cfg = self.cfg
        n = len(matches)
        self._view_walls = np.zeros((0, 2, 2))
        if n < 2:
            return
        assert self._pose is not None
        p_robot = matches.points[:, :2]
        ray_dir = _unit(p_robot - self._cam)
        sigma_r = point_sigmas(matches, self._cam, cfg)
        wall, sigma_angle = tentative_walls(matches, self._cam, cfg)

        def geometry() -> tuple[NDArray[np.float64], ...]:
            assert self._pose is not None
            q = self._pose.apply(p_robot)
            a, b = q[:-1], q[1:]
            vec = b - a
            return q, a, b, _norm(vec), np.arctan2(vec[:, 1], vec[:, 0])

        q, a, b, length, angle = geometry()

        # Main direction: fixed from the views taken before the robot has moved.
        start = self._start_var <= math.radians(cfg.start_heading_sigma_deg) ** 2
        if self._direction is None and start:
            self._start_edges(matches, sigma_r)
        if self._direction is None and np.any(wall):
            self._learn_direction(wall, angle, length, sigma_angle, q, ray_dir, sigma_r)
        if self._direction is None:
            if cfg.heading_correction:
                # A first turn on the spot sees the start views' edges again.
                self._landmark_pairs = self._localise_landmarks(matches, sigma_r)
                q, a, b, length, angle = geometry()
            self._others_from(np.flatnonzero(wall), a, b)
            self._view_walls = np.stack([a[wall], b[wall]], axis=1)
            self._observe_landmarks(matches, sigma_r)
            return

        # Pose correction: against the spines, else against the main direction.
        if cfg.heading_correction:
            used = self._localise(p_robot, wall, angle, sigma_r, ray_dir)
            self._localised = used
            if used < cfg.min_localise_points:
                sigma = math.sqrt(self._cov[2, 2])
                tol = min(self._tol + 2.0 * sigma, 2.0 * self._tol)
                runs = self._runs(self._direction, wall, angle, tol)
                delta, var = self._line_deviation(self._direction, runs, q, ray_dir, sigma_r)
                gate = max(math.radians(cfg.heading_gate_deg), 2.0 * sigma)
                if delta is not None and abs(delta) <= gate:
                    self._correct_heading(delta, var)
            self._landmark_pairs = self._localise_landmarks(matches, sigma_r)
            q, a, b, length, angle = geometry()
        # Spine observations: ribbons alike in both images along an axis; the
        # direction of a short one seen face on is poor, but the group's fit is not.
        alike = _alike(matches, cfg)
        groups = self._groups(self._direction, alike, angle, a, b)
        self._view_walls = np.stack([a[wall], b[wall]], axis=1)

        # Spines, walls and doors.
        on_spine = np.full(n, -1, dtype=np.intp)
        behind = np.zeros(n)
        explained = np.zeros(n - 1, dtype=bool)
        cam_map = self._pose.apply(self._cam)
        precise = matches.depth_sigma <= cfg.max_depth_sigma
        explained |= wall & ~alike
        for g in groups:
            spine = self._observe_spine(g, q, ray_dir, sigma_r, cam_map)
            if spine is None:
                continue
            d, _ = self._axis_vectors(spine.axis)
            spine.add_grey(matches.ribbon_grey_ref[g.ribbons], length[g.ribbons])
            for k in g.ribbons:
                spine.support += float(length[k])
                if precise[k] and precise[k + 1]:
                    spine.vote(float(d @ a[k]), float(d @ b[k]), cfg.bin_size, cfg.min_wall_votes)
            explained[g.ribbons] = True
        self._consolidate()
        self._assign_points(q, cam_map, on_spine, behind)
        self._observe_doors(matches, q, on_spine, behind)
        self._others_from(np.flatnonzero(wall & ~explained), a, b)
        if cfg.heading_correction:
            self._anchor_view(matches, q, sigma_r)
        self._observe_landmarks(matches, sigma_r)

    # ------------------------------------------------------------------ landmarks

    def _landmark_view(
        self, matches: EdgeMatches, sigma_r: NDArray[np.float64]
    ) -> tuple[EdgeObservations, NDArray[np.float64]]:
        """The view's landmark candidates at the current pose, and their
        robot-frame positions (K, 2)."""
        assert self._pose is not None
        lc = self.cfg.landmarks
        p = matches.points[:, :2]
        rng = _norm(p - self._cam)
        ok = (rng <= lc.max_range) & (sigma_r <= lc.max_sigma) & (matches.occluding == 0)
        sel = np.flatnonzero(ok)
        pr = p[sel]
        pose = self._pose
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        q = pose.apply(pr)
        ray = _unit(pr - self._cam) @ np.array([[c, s], [-s, c]])
        floor = self.cfg.point_sigma_floor
        sig_b = np.hypot(rng[sel] * lc.bearing_sigma_px / self._fx, lc.bearing_floor)
        cov = point_covariance(ray, np.hypot(sigma_r[sel], floor), sig_b)
        # Pose part: J P J^T with J = [I, d q / d theta].
        rel = q - pose.translation
        jt = np.stack([-rel[:, 1], rel[:, 0]], axis=1)
        pc = self._cov
        pose_cov = (
            pc[:2, :2][None]
            + jt[:, :, None] * pc[:2, 2][None, None, :]
            + pc[2, :2][None, :, None] * jt[:, None, :]
            + pc[2, 2] * (jt[:, :, None] * jt[:, None, :])
        )
        obs = EdgeObservations(
            index=sel,
            points=q,
            cov=cov,
            pose_cov=pose_cov,
            sign=matches.sign[sel],
            grey=matches.grey_ref[sel],
        )
        return obs, pr

    def _localise_landmarks(self, matches: EdgeMatches, sigma_r: NDArray[np.float64]) -> int:
        """Correct the pose with the view's edges that are known landmarks;
        the number of edges that kept weight."""
        lc = self.cfg.landmarks
        if not lc.enabled or len(self._landmarks) == 0 or len(matches) == 0:
            return 0
        obs, pr = self._landmark_view(matches, sigma_r)
        rows, lms = self._landmarks.pairs(obs, (self._travel, self._turned))
        if rows.shape[0] < lc.min_pairs:
            return 0
        assert self._pose is not None
        target = self._landmarks.positions_of(lms)
        total = obs.cov[rows] + self._landmarks.covariances(lms)
        # Two scalar measurements per pair, along the principal axes of its
        # covariance: the landmark lies on both lines through it.
        u = np.stack([total[:, 0, 0] - total[:, 1, 1], 2.0 * total[:, 0, 1]], axis=1)
        ang = 0.5 * np.arctan2(u[:, 1], u[:, 0])
        d1 = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        dirs = np.concatenate([d1, np.stack([-d1[:, 1], d1[:, 0]], axis=1)])
        var = np.einsum("ki,kij,kj->k", dirs, np.concatenate([total, total]), dirs)
        offsets = np.sum(dirs * np.concatenate([target, target]), axis=1)
        pts = np.concatenate([pr[rows], pr[rows]])
        prior = self._cov.copy()
        kept = self._solve(pts, np.arange(pts.shape[0]), dirs, offsets, var, cap_heading=False)
        # The pairs share the landmarks' placement error (the poses that
        # placed them): they make the pose known no better than that, and a
        # view's heading no better than heading_meas_floor_deg.
        floor = min(
            float(np.mean(self._landmarks.floors(lms))), float(np.linalg.eigvalsh(prior[:2, :2])[0])
        )
        w, v = np.linalg.eigh(self._cov[:2, :2])
        if w[0] < floor:
            self._cov[:2, :2] = (v * np.maximum(w, floor)) @ v.T
        floor_h = min(math.radians(self.cfg.heading_meas_floor_deg) ** 2, float(prior[2, 2]))
        if self._cov[2, 2] < floor_h:
            k = math.sqrt(floor_h / max(self._cov[2, 2], 1e-18))
            self._cov[2, :] *= k
            self._cov[:, 2] *= k
        return (kept + 1) // 2

    def _observe_landmarks(self, matches: EdgeMatches, sigma_r: NDArray[np.float64]) -> None:
        if not self.cfg.landmarks.enabled or len(matches) == 0 or self._pose is None:
            return
        obs, _ = self._landmark_view(matches, sigma_r)
        self._landmarks.observe(obs, self._t, (self._travel, self._turned))

    def _learn_direction(
        self,
        wall: NDArray[np.bool_],
        angle: NDArray[np.float64],
        length: NDArray[np.float64],
        sigma_angle: NDArray[np.float64],
        q: NDArray[np.float64],
        ray_dir: NDArray[np.float64],
        sigma_r: NDArray[np.float64],
    ) -> None:
        """Accumulate the main direction from the start views; fix it when done.

        The length-weighted angle histogram gives a first direction, the wall
        lines fitted along it refine it (their deviation from it).
        """
        cfg = self.cfg
        start = self._start_var <= math.radians(cfg.start_heading_sigma_deg) ** 2
        if not start and self._views_agree():
            self._freeze_direction(self._dir_by_count[0])
            return
        w = length / (1.0 + (sigma_angle / math.radians(1.0)) ** 2)
        phi, support = main_direction(angle[wall], w[wall], self._period, self._tol)
        if support <= 0.0:
            return
        groups = self._groups(phi, wall, angle, q[:-1], q[1:])
        delta, var = self._line_deviation(phi, groups, q, ray_dir, sigma_r, grow=True)
        if delta is None:
            return
        if not start:
            var += float(self._cov[2, 2])  # a view from a drifted heading
        assert self._pose is not None
        self._dir_views.append(((phi + delta) % self._period, var, self._pose.x, self._pose.y))
        if len(self._dir_views) > _MAX_DIRECTION_VIEWS:
            del self._dir_views[0]  # a floor without walls: keep the consensus cheap
        self._dir_by_count = self._consensus(by_count=True)
        self._dir_support += float(np.sum(length[wall]))
        if self._dir_support < cfg.min_direction_support:
            return
        if start and self._frames >= cfg.start_views:
            self._freeze_direction(self._consensus(by_count=False)[0])
        elif not start and self._views_agree():
            self._freeze_direction(self._dir_by_count[0])

    def _consensus(self, by_count: bool) -> tuple[float, int]:
        """:func:`consensus_views` of the views collected so far."""
        return consensus_views(
            np.array([v[0] for v in self._dir_views]),
            np.array([v[1] for v in self._dir_views]),
            self._period,
            by_count=by_count,
        )

    def _views_agree(self) -> bool:
        """Enough views agree on the direction to fix it after the start.

        The start views see the same walls from one pose; once the robot has
        moved, one view's wall line (people at a table lined up) is no
        ground to fix the model's axes for good.
        """
        if self._dir_by_count[1] < self.cfg.direction_min_views:
            return False
        # ... and from places apart: views from one spot share what biases its
        # wall line (reception: ten views in one second fixed the direction).
        views = np.array(self._dir_views)
        rel = _wrap_period(views[:, 0] - self._dir_by_count[0], self._period)
        agree = views[np.abs(rel) <= 3.0 * np.sqrt(views[:, 1]), 2:4]
        if agree.shape[0] < 2:
            return self.cfg.direction_min_spread <= 0.0
        return point_set_diameter(agree) >= self.cfg.direction_min_spread

    def _freeze_direction(self, direction: float) -> None:
        self._direction = direction
        self._set_axes()
        if self._start_view is not None:
            self._anchor_cam, self._anchor = self._start_view

    def _set_axes(self) -> None:
        """Axis vectors of the main direction (cached: used many times per view)."""
        assert self._direction is not None
        self._axes = [self._axis_vectors(k, self._direction) for k in range(2)]
        self._axes_f = [
            ((float(d[0]), float(d[1])), (float(n[0]), float(n[1]))) for d, n in self._axes
        ]
        # Reported directions lie in [0, pi): an axis turned past it (the
        # anchor rotates the model) reports its offsets and sides flipped.
        raw = [math.atan2(d[1], d[0]) for d, _ in self._axes]
        self._axis_angle = [a % math.pi for a in raw]
        self._axis_sign = [1 if 0.0 <= a < math.pi else -1 for a in raw]

    def _axis_vectors(
        self, axis: int, direction: float | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unit direction and normal (-sin, cos) of ``axis`` (0 main, 1 orthogonal)."""
        if direction is None:
            return self._axes[axis]
        phi = direction + axis * 0.5 * math.pi
        d = np.array([math.cos(phi), math.sin(phi)])
        return d, np.array([-d[1], d[0]])

    def _n_axes(self) -> int:
        return 2 if self.cfg.orthogonal else 1

    def _runs(
        self, direction: float, wall: NDArray[np.bool_], angle: NDArray[np.float64], tol: float
    ) -> list[_ViewGroup]:
        """Runs of consecutive wall ribbons along one axis of ``direction``
        (within ``tol``): neighbours in the image that share an end point."""
        out: list[_ViewGroup] = []
        for axis in range(self._n_axes()):
            phi = direction + axis * 0.5 * math.pi
            cand = wall & (np.abs(_wrap_period(angle - phi, math.pi)) <= tol)
            for r0, r1 in _runs(cand):
                out.append(_ViewGroup(axis, 0, np.arange(r0, r1), np.arange(r0, r1 + 1)))
        return out

    def _groups(
        self,
        direction: float,
        wall: NDArray[np.bool_],
        angle: NDArray[np.float64],
        a: NDArray[np.float64],
        b: NDArray[np.float64],
    ) -> list[_ViewGroup]:
        """Wall ribbons of the view along the axes of ``direction``, grouped by
        axis, side and offset."""
        assert self._pose is not None
        cfg = self.cfg
        out: list[_ViewGroup] = []
        cam_map = self._pose.apply(self._cam)
        idx = np.flatnonzero(wall)
        if idx.shape[0] == 0:
            return out
        for axis in range(self._n_axes()):
            phi = direction + axis * 0.5 * math.pi
            dev = np.abs(_wrap_period(angle[idx] - phi, math.pi))
            sel = idx[dev <= self._tol]
            if sel.shape[0] == 0:
                continue
            _, nrm = self._axis_vectors(axis, direction)
            off = 0.5 * (a[sel] + b[sel]) @ nrm
            side = np.where(cam_map @ nrm >= off, 1, -1)
            for s in (1, -1):
                keep = side == s
                ss, o = sel[keep], off[keep]
                if ss.shape[0] == 0:
                    continue
                order = np.argsort(o, kind="stable")
                ss, o = ss[order], o[order]
                cuts = np.flatnonzero(np.diff(o) > cfg.spine_gate) + 1
                for chunk in np.split(ss, cuts):
                    pts = np.unique(np.concatenate([chunk, chunk + 1]))
                    out.append(_ViewGroup(axis, s, chunk, pts))
        return out

    def _point_sigma_n(
        self,
        pts: NDArray[np.intp],
        nrm: NDArray[np.float64],
        ray_dir: NDArray[np.float64],
        sigma_r: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Error of each point along the model-frame normal ``nrm``, m."""
        assert self._pose is not None
        c, s = math.cos(self._pose.theta), math.sin(self._pose.theta)
        rd = ray_dir[pts] @ np.array([[c, s], [-s, c]])  # robot -> model frame directions
        along = np.abs(rd @ nrm)
        return np.hypot(sigma_r[pts] * along, self.cfg.point_sigma_floor)

    def _line_deviation(
        self,
        direction: float,
        groups: list[_ViewGroup],
        q: NDArray[np.float64],
        ray_dir: NDArray[np.float64],
        sigma_r: NDArray[np.float64],
        grow: bool = False,
    ) -> tuple[float | None, float]:
        """Weighted deviation of the view's wall lines from the axes of
        ``direction``: (rad, variance rad^2), or (None, 0) without a line.

        With ``grow`` every match within 3 sigma of a group's line joins the
        fit (far wall points are precise across the wall when seen at a
        grazing angle).
        """
        cfg = self.cfg
        num = 0.0
        den = 0.0
        every = np.arange(q.shape[0])
        for g in groups:
            # A lone ribbon between two objects is no wall to fix the main
            # direction with (the clutter of an open floor lines up anyhow).
            if g.points.shape[0] < (3 if grow else 2):
                continue
            d, nrm = self._axis_vectors(g.axis, direction)
            pts = g.points
            if grow:
                sig_all = self._point_sigma_n(every, nrm, ray_dir, sigma_r)
                o_all = q @ nrm
                t_all = q @ d
                sig = self._point_sigma_n(pts, nrm, ray_dir, sigma_r)
                w = 1.0 / sig**2
                om = float(np.sum(w * o_all[pts]) / np.sum(w))
                tm = float(np.sum(w * t_all[pts]) / np.sum(w))
                # Around the group's own line where it has one: a wall meeting
                # it at a corner lies within the axis-parallel band there, and
                # its points would tilt the fit.
                dt = t_all[pts] - tm
                spread = float(np.sum(w * dt * dt))
                if float(np.ptp(t_all[pts])) < cfg.min_fit_span or spread <= 0.0:
                    near = np.abs(o_all - om) <= 3.0 * sig_all + cfg.spine_gate
                else:
                    slope = float(np.sum(w * dt * (o_all[pts] - om))) / spread
                    near = np.abs(o_all - om - slope * (t_all - tm)) <= 3.0 * sig_all
                pts = np.union1d(pts, every[near])
            t = q[pts] @ d
            if pts.shape[0] < 3 or float(np.ptp(t)) < cfg.min_fit_span:
                continue
            o = q[pts] @ nrm
            sig = self._point_sigma_n(pts, nrm, ray_dir, sigma_r)
            fit = pairwise_slope(t, o, sig, cfg.min_fit_span)
            if fit is None:
                continue
            slope, var = fit
            num += math.atan(slope) / var
            den += 1.0 / var
        if den <= 0.0:
            return None, 0.0
        return num / den, 1.0 / den + math.radians(cfg.heading_meas_floor_deg) ** 2

    def _observe_spine(
        self,
        g: _ViewGroup,
        q: NDArray[np.float64],
        ray_dir: NDArray[np.float64],
        sigma_r: NDArray[np.float64],
        cam_map: NDArray[np.float64],
    ) -> _Spine | None:
        """Merge the view's wall group ``g`` into its spine (or start one);
        None when it is too uncertain to start one."""
        cfg = self.cfg
        d, nrm = self._axis_vectors(g.axis)
        along = q[g.points] @ d
        if g.points.shape[0] < 3 or float(np.ptp(along)) < cfg.min_fit_span:
            return None  # too short to tell a wall from an object's edge
        sig = self._point_sigma_n(g.points, nrm, ray_dir, sigma_r)
        # Each point's offset error: its own, plus the pose's (heading times range).
        w = 1.0 / (sig**2 + self._cov_n(nrm, q[g.points]))
        o = q[g.points] @ nrm
        off = float(np.sum(w * o) / np.sum(w))
        var = 1.0 / float(np.sum(w)) + cfg.point_sigma_floor**2
        best: _Spine | None = None
        best_gap = math.inf
        for sp in self._spines:
            if sp.axis != g.axis or sp.side != g.side:
                continue
            gap = abs(sp.offset - off)
            if gap <= cfg.spine_separation and gap < best_gap:
                best, best_gap = sp, gap
        if best is None:
            if var > cfg.max_localise_sigma**2:
                return None
            best = _Spine(
                g.axis,
                g.side,
                off,
                1.0 / var,
                cfg.spine_sigma_floor**2,
                0.0,
                0,
                np.zeros(0, np.int32),
                [math.inf, -math.inf],
            )
            self._spines.append(best)
        else:
            # Huber weight: an observation beyond 3 sigma (a heading error
            # times a long range) moves the spine as if it were at 3 sigma.
            z = best_gap / math.sqrt(var + best.var)
            if z > 3.0:
                var *= z / 3.0
            best.observe(off, var)
        best.seen_frames += 1
        return best

    def _consolidate(self) -> None:
        """Merge spines whose offsets have converged (same axis and side)."""
        cfg = self.cfg
        spines = sorted(self._spines, key=lambda s: (s.axis, s.side, s.offset))
        merged: list[_Spine] = []
        for sp in spines:
            last = merged[-1] if merged else None
            if (
                last is not None
                and last.axis == sp.axis
                and last.side == sp.side
                and abs(last.offset - sp.offset) <= cfg.spine_separation
            ):
                last.absorb(sp)
                for door in self._doors:
                    if door.spine is sp:
                        door.spine = last
            else:
                merged.append(sp)
        self._spines = merged

    def _assign_points(
        self,
        q: NDArray[np.float64],
        cam_map: NDArray[np.float64],
        on_spine: NDArray[np.intp],
        behind: NDArray[np.float64],
    ) -> None:
        """Nearest spine (within door_spine_distance, facing the camera) of each
        match, and how far behind the spines that face the camera the others
        lie (seen through a gap), all spines at once."""
        cfg = self.cfg
        idx = [
            k
            for k, sp in enumerate(self._spines)
            if sp.support >= cfg.min_spine_support
            and (float(cam_map @ self._axes[sp.axis][1]) - sp.offset) * sp.side > 0
        ]
        if not idx or q.shape[0] == 0:
            return
        spines = [self._spines[k] for k in idx]
        axis = np.array([sp.axis for sp in spines])
        dirs = np.array([self._axes[a][0] for a in axis])  # (S, 2)
        nrms = np.array([self._axes[a][1] for a in axis])
        off = np.array([sp.offset for sp in spines])
        side = np.array([sp.side for sp in spines], dtype=np.float64)
        ext = np.array([sp.extent for sp in spines])
        signed = (q @ nrms.T - off) * side  # (N, S), > 0 towards the camera
        t = q @ dirs.T
        inside = (t >= ext[:, 0] - cfg.door_max_width) & (t <= ext[:, 1] + cfg.door_max_width)
        dist = np.abs(signed)
        near = inside & (dist <= cfg.door_spine_distance)
        masked = np.where(near, dist, math.inf)
        best = np.argmin(masked, axis=1)  # the first of equals, as spine order
        hit = np.isfinite(masked[np.arange(q.shape[0]), best])
        on_spine[hit] = np.array(idx)[best[hit]]
        # Far behind a spine along the ray: seen through a gap in it (unless a
        # spine before it in the model's order holds the match).
        held = np.logical_or.accumulate(near, axis=1)
        far = inside & (signed < -cfg.door_spine_distance) & ~held
        if np.any(far):
            behind[:] = np.maximum(behind, np.max(np.where(far, -signed, 0.0), axis=1))

    def _observe_doors(
        self,
        matches: EdgeMatches,
        q: NDArray[np.float64],
        on_spine: NDArray[np.intp],
        behind: NDArray[np.float64],
    ) -> None:
        cfg = self.cfg
        grey = np.array([sp.wall_grey(cfg.min_spine_support) for sp in self._spines] + [math.nan])
        wall_grey = grey[on_spine]  # -1 (no spine) reads the NaN at the end
        seen = False
        for c in door_candidates(matches, q, on_spine, behind, cfg, wall_grey):
            if self._image is not None and not (
                self._reaches_floor(matches, c.i) and self._reaches_floor(matches, c.j)
            ):
                continue
            sp = self._spines[int(on_spine[c.i])]
            d, _ = self._axis_vectors(sp.axis)
            t0, t1 = sorted((float(q[c.i] @ d), float(q[c.j] @ d)))
            centre = 0.5 * (t0 + t1)
            best: _Door | None = None
            for door in self._doors:
                gap = abs(door.centre - centre)
                near = door.spine is sp and gap <= cfg.door_merge_distance
                if near and (best is None or gap < abs(best.centre - centre)):
                    best = door
            if best is None:
                best = _Door(sp, t0, t1, 0.0)
                self._doors.append(best)
            w = 1.0
            best.t0 = (best.weight * best.t0 + w * t0) / (best.weight + w)
            best.t1 = (best.weight * best.t1 + w * t1) / (best.weight + w)
            best.weight += w
            best.votes[c.kind] += 1
            best.n += 1
            seen = True
        if seen:
            self._separate_doors()

    def _separate_doors(self) -> None:
        """Doors on one spine do not overlap: of two that do, the one seen in
        more views stays (the other was a part of it, or of two doors and the
        wall between them)."""
        by_spine: dict[int, list[_Door]] = {}
        for door in self._doors:
            by_spine.setdefault(id(door.spine), []).append(door)
        drop: set[int] = set()
        for doors in by_spine.values():
            if len(doors) < 2:
                continue
            doors.sort(key=lambda d: d.t0)
            for a, b in zip(doors[:-1], doors[1:], strict=True):
                if id(a) in drop or id(b) in drop:
                    continue
                if min(a.t1, b.t1) - max(a.t0, b.t0) > 0.0:
                    drop.add(id(b) if (b.n, -b.t0) < (a.n, -a.t0) else id(a))
        if drop:
            self._doors = [d for d in self._doors if id(d) not in drop]

    def _reaches_floor(self, matches: EdgeMatches, k: int) -> bool:
        """The vertical edge of match ``k`` continues in the image between the
        heights ``door_floor_check`` (low to high, above the floor): a door jamb
        does, a poster's edge stops at the poster (true when the stretch is
        outside the image: nothing to tell)."""
        image = self._image
        assert image is not None
        cfg = self.cfg
        cam = self.head.reference
        k_ = cam.intrinsics
        z = float(matches.depth[k])
        lo_h, hi_h = cfg.door_floor_check
        v0 = int(math.ceil(k_.cy + k_.fy * (cam.mount.z - hi_h) / z))
        v1 = int(math.floor(k_.cy + k_.fy * (cam.mount.z - lo_h) / z))
        h, w = image.shape
        v0, v1 = max(v0, 0), min(v1, h - 1)
        u = int(round(float(matches.u_ref[k])))
        if v1 - v0 < 3 or u < 2 or u > w - 3:
            return True
        band = image[v0 : v1 + 1, u - 2 : u + 3].astype(np.int16)
        step = np.abs(np.diff(band, axis=1)).max(axis=1)
        return bool(np.median(step) >= 0.5 * cfg.door_contrast)

    def _others_from(
        self, ribbons: NDArray[np.intp], a: NDArray[np.float64], b: NDArray[np.float64]
    ) -> None:
        """Merge the view's unexplained tentative walls into the other objects
        (both end points within ``other_merge_distance``), or add them."""
        cfg = self.cfg
        for k in ribbons:
            pa, pb = a[k], b[k]
            ends = self._other_ends
            if ends.shape[0]:
                near = (_norm(ends[:, 0] - pa) <= cfg.other_merge_distance) & (
                    _norm(ends[:, 1] - pb) <= cfg.other_merge_distance
                )
                hit = np.flatnonzero(near)
            else:
                hit = np.zeros(0, np.intp)
            if hit.shape[0]:
                m = int(hit[0])
                w = 1.0 / (self._other_n[m] + 1)
                ends[m, 0] = (1 - w) * ends[m, 0] + w * pa
                ends[m, 1] = (1 - w) * ends[m, 1] + w * pb
                self._other_n[m] += 1
            else:
                self._other_ends = np.concatenate([ends, np.stack([pa, pb])[None]])
                self._other_n = np.concatenate([self._other_n, [1]])
        if self._other_n.shape[0] > cfg.max_others:
            keep = np.argsort(-self._other_n, kind="stable")[: cfg.max_others]
            keep.sort()
            self._other_ends = self._other_ends[keep]
            self._other_n = self._other_n[keep]

    # ------------------------------------------------------------------ output

    def _message(self) -> WallModel:
        cfg = self.cfg
        assert self._pose is not None and self._odom is not None
        spines = [s for s in self._spines if self._credible(s)]
        index = {id(s): k for k, s in enumerate(spines)}
        doors = [d for d in self._doors if d.n >= cfg.door_min_observations]
        cuts: dict[int, list[tuple[int, int]]] = {}
        for door in doors:
            sp = door.spine
            k0 = math.floor(door.t0 / cfg.bin_size) - sp.lo
            k1 = math.floor(door.t1 / cfg.bin_size) - sp.lo
            cuts.setdefault(id(sp), []).append((max(0, k0), max(0, k1 + 1)))
        sd, so, ss, se, sup, side = [], [], [], [], [], []
        seg: list[NDArray[np.float64]] = []
        kinds: list[NDArray[np.int8]] = []
        on: list[NDArray[np.intp]] = []
        obs: list[NDArray[np.int32]] = []
        for k, sp in enumerate(spines):
            sd.append(self._axis_angle[sp.axis])
            flip = self._axis_sign[sp.axis]
            so.append(flip * sp.offset)
            ss.append(math.sqrt(sp.var))
            se.append(sp.extent if flip > 0 else [-sp.extent[1], -sp.extent[0]])
            sup.append(sp.support)
            side.append(flip * sp.side)
            ends, counts = self._wall_runs(sp, tuple(cuts.get(id(sp), ())))
            if counts.shape[0]:
                seg.append(ends)
                kinds.append(np.full(counts.shape[0], WALL, dtype=np.int8))
                on.append(np.full(counts.shape[0], k, dtype=np.intp))
                obs.append(counts)
        door_rows: list[tuple[float, float, float, float]] = []
        door_kind, door_on, door_n = [], [], []
        for door in doors:
            k = index.get(id(door.spine))
            if k is None:
                continue
            (dx, dy), (nx, ny) = self._axes_f[door.spine.axis]
            off = door.spine.offset
            door_rows.append(
                (
                    nx * off + dx * door.t0,
                    ny * off + dy * door.t0,
                    nx * off + dx * door.t1,
                    ny * off + dy * door.t1,
                )
            )
            door_kind.append(door.kind)
            door_on.append(k)
            door_n.append(door.n)
        if door_rows:
            seg.append(np.array(door_rows).reshape(-1, 2, 2))
            kinds.append(np.array(door_kind, dtype=np.int8))
            on.append(np.array(door_on, dtype=np.intp))
            obs.append(np.array(door_n, dtype=np.int32))
        keep = self._other_n >= cfg.other_min_observations
        if np.any(keep):
            seg.append(self._other_ends[keep])
            kinds.append(np.full(int(np.count_nonzero(keep)), OTHER, dtype=np.int8))
            on.append(np.full(int(np.count_nonzero(keep)), -1, dtype=np.intp))
            obs.append(self._other_n[keep].astype(np.int32))
        if seg:
            ends_all = np.concatenate(seg)
            kind_all = np.concatenate(kinds)
            on_all = np.concatenate(on)
            obs_all = np.concatenate(obs)
        else:
            ends_all = np.zeros((0, 2, 2))
            kind_all = np.zeros(0, dtype=np.int8)
            on_all = np.zeros(0, dtype=np.intp)
            obs_all = np.zeros(0, dtype=np.int32)
        correction = self._pose @ self._odom.inverse()
        return WallModel(
            t=self._t,
            pose=self._pose,
            correction=correction,
            position_sigma=math.sqrt(max(0.0, 0.5 * float(self._cov[0, 0] + self._cov[1, 1]))),
            heading_sigma=math.sqrt(max(0.0, float(self._cov[2, 2]))),
            localised_points=self._localised,
            main_direction=None if self._direction is None else self._direction % math.pi,
            spine_direction=np.array(sd, dtype=np.float64),
            spine_offset=np.array(so, dtype=np.float64),
            spine_sigma=np.array(ss, dtype=np.float64),
            spine_extent=np.array(se, dtype=np.float64).reshape(-1, 2),
            spine_support=np.array(sup, dtype=np.float64),
            spine_side=np.array(side, dtype=np.int8),
            segment_start=ends_all[:, 0].copy(),
            segment_end=ends_all[:, 1].copy(),
            segment_kind=kind_all,
            segment_spine=on_all,
            segment_observations=obs_all,
            view_walls=self._view_walls.copy(),
            landmark_pairs=self._landmark_pairs,
            landmarks=self._landmarks.positions,
        )

    def _wall_runs(
        self, sp: _Spine, cut: tuple[tuple[int, int], ...]
    ) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        """Wall segments of spine ``sp`` (W, 2, 2) and their most-voted bin's
        count (W,): runs of voted bins outside the doorways ``cut`` (bin ranges).
        Cached until the spine's votes or its doors change."""
        cfg = self.cfg
        key = (sp.voted_version, sp.lo, cut)
        if sp.cache is None or sp.cache[0] != key:
            voted = sp.votes >= cfg.min_wall_votes
            for k0, k1 in cut:
                voted[k0:k1] = False
            r0, r1 = _run_bounds(voted)
            t = np.stack([(sp.lo + r0) * cfg.bin_size, (sp.lo + r1) * cfg.bin_size], axis=1)
            sp.cache = (key, voted, r0, t[:, :, None], None, None)
        _, voted, r0, t, ends_key, ends = sp.cache[:6]
        if r0.shape[0] == 0:
            return np.zeros((0, 2, 2)), np.zeros(0, dtype=np.int32)
        if ends_key != (sp.offset, sp.version):
            d, nrm = self._axis_vectors(sp.axis)
            # Between runs the masked votes are 0: each reduction sees its run only.
            counts = np.maximum.reduceat(np.where(voted, sp.votes, 0), r0).astype(np.int32)
            ends = (nrm * sp.offset + d * t, counts)
            sp.cache = (key, voted, r0, t, (sp.offset, sp.version), ends)
        ends, counts = ends
        return ends, counts


def _run_bounds(mask: NDArray[np.bool_]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Starts and (exclusive) ends of the runs of True in ``mask``."""
    m = np.zeros(mask.shape[0] + 2, dtype=np.int8)
    m[1:-1] = mask
    d = np.diff(m)
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(start, end) index pairs of the runs of True in ``mask`` (end exclusive)."""
    if mask.shape[0] == 0:
        return []
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _inv3(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of a 3x3 matrix by cofactors (no LAPACK call overhead)."""
    (a, b, c), (d, e, f), (g, h, i) = m.tolist()
    co = np.array(
        [
            [e * i - f * h, c * h - b * i, b * f - c * e],
            [f * g - d * i, a * i - c * g, c * d - a * f],
            [d * h - e * g, b * g - a * h, a * e - b * d],
        ]
    )
    det = a * co[0, 0] + b * co[1, 0] + c * co[2, 0]
    return co / det


def _check_config(cfg: WallModelConfig) -> None:
    if cfg.door_min_width >= cfg.door_max_width:
        raise ValueError(
            "WallMapper: mapping.walls.door_min_width must be below door_max_width, got "
            f"{cfg.door_min_width} >= {cfg.door_max_width}"
        )
    if cfg.min_ribbon >= cfg.max_ribbon:
        raise ValueError(
            "WallMapper: mapping.walls.min_ribbon must be below max_ribbon, got "
            f"{cfg.min_ribbon} >= {cfg.max_ribbon}"
        )
    if cfg.open_similarity > cfg.wall_similarity:
        raise ValueError(
            "WallMapper: mapping.walls.open_similarity must not exceed wall_similarity, got "
            f"{cfg.open_similarity} > {cfg.wall_similarity}"
        )
