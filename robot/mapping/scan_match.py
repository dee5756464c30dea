"""Correlative scan matching of a radial map against the occupancy grid.

The grid can keep its own frame: the odometry (or reference) frame corrected
by matching each radial map against the grid built so far, before the map
is integrated, so that the odometry's drift does not smear the map. Both
frames agree at the start; ``OccupancyGrid.correction`` is the
grid-from-odometry transform.

Status (simulator, 120 s drive runs): a single match against a correct map
is unbiased to ~0.3 deg of heading per view, but in closed loop, where each
view is integrated at its matched pose, the per-view errors (about half the
odometry's 0.6 deg per 3 cm driven) are inherited by the newly mapped
territory and add up while the view sweeps into it (turning on the spot
most of all); it ends up no better than the wall model's heading
correction, and worse combined with it. It is therefore off by default
(``scan_match.enabled``).

The match of one radial map:

1. Points. The obstacle point of every column with an obstacle within
   ``max_range`` (not just beyond an occluding edge), at the radial map's
   range, each with its range uncertainty ``sigma_r`` (range^2 / (f b) *
   disparity sigma, as in the grid's sensor model) combined with
   ``map_sigma``. Every ``stride``-th column is used (neighbouring columns
   see the same surface). Only points falling on cells that ``min_seen``
   readings saw are used: structure just coming into view is not in the
   map's surfaces yet and would pull the pose back onto what was seen.
2. Likelihood field. Surfaces are a consensus of every reading so far: the
   cells where at least ``min_hits`` obstacle points fell, in at least
   ``min_hit_fraction`` of the readings that saw them (counted by the
   mapper). In the window around the predicted points, the signed distance
   of every cell to the surface boundary (``cv2.distanceTransform`` both
   ways, capped at ``max_distance``; :class:`DistanceField`). A point at
   distance ``d`` has likelihood ``exp(-d^2 / 2 sigma^2) + outlier`` (a
   hit, or something the grid does not hold yet).
3. Search. The pose maximises the points' summed log likelihood, scaled by
   ``point_weight`` (neighbouring points are not independent), plus the log
   of the Gaussian odometry prior around the prediction (its covariance
   grows with the wheel travel since the last accepted match: the
   simulator's and a cheap base's random-walk errors). Coarse to fine: an
   exhaustive search over ``(dx, dy, dtheta)`` on whole cells and
   ``angle_step_deg`` steps within ``search_xy`` and ``search_deg``, then
   Gauss-Newton steps on the interpolated distance field.
4. Acceptance. The information about the pose after the match (the
   Gauss-Newton Hessian of the data term plus the prediction's, heading
   scaled by 1 m) is split into its principal directions; the correction
   is kept only along directions pinned down to at least
   ``min_information`` (a standard error below 1 / sqrt of it): along a
   featureless corridor's axis the prediction stands. The match is accepted
   only with at least ``min_inliers`` points within ``inlier_sigmas`` of an
   occupied cell and a data log likelihood better than the prediction's by
   ``min_gain``; otherwise the prediction stands.

Deterministic (no random draws), vectorised, and cheap: a few hundred
candidate poses of ~100 points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.core.config import ScanMatchConfig
from robot.core.geometry import SE2

THETA_SCALE_M = 1.0
"""Length that makes heading commensurable with position in the information
matrix, m per rad."""


@dataclass(frozen=True)
class MatchPoints:
    """The obstacle points of one radial map, ready for matching (robot frame)."""

    xy: NDArray[np.float64]
    """(N, 2) obstacle points (x, y), robot frame, m."""
    sigma: NDArray[np.float64]
    """(N,) position uncertainty of each point (range error and map blur), 1 sigma, m."""


@dataclass(frozen=True)
class MatchResult:
    """Outcome of matching one radial map against the grid."""

    pose: SE2
    """Robot pose in the grid frame after the match (the prediction when rejected)."""
    predicted: SE2
    """Robot pose in the grid frame predicted from the odometry."""
    accepted: bool
    """The match moved the pose (well conditioned and better than the prediction)."""
    reason: str
    """Why it was accepted or rejected ('ok', 'few points', 'no map', 'few inliers',
    'ill-conditioned', 'no gain')."""
    points: int
    """Points used."""
    inliers: int
    """Points within ``inlier_sigmas`` of an occupied cell at the final pose."""
    gain: float
    """Data log likelihood at the final pose less that at the prediction (nats)."""
    information: NDArray[np.float64]
    """(3, 3) information matrix of the data about (x m, y m, theta * 1 m), 1/m^2."""
    constrained: int
    """Principal directions (0..3) along which the correction was applied."""
    covariance: NDArray[np.float64]
    """(3, 3) covariance of ``pose`` (x m, y m, theta rad): the prior's, less what the
    data told along the constrained directions."""


def match_points(
    points_xy: NDArray[np.float64],
    ranges: NDArray[np.float64],
    fb: float,
    disparity_sigma: float,
    cfg: ScanMatchConfig,
) -> MatchPoints:
    """Points (N, 2, robot frame, m) at ``ranges`` (N, m) from the camera with their
    sigmas: the stereo range error ``r^2 / fb * disparity_sigma`` combined with
    ``map_sigma``; only ranges within ``max_range``, every ``stride``-th."""
    keep = np.flatnonzero(np.isfinite(ranges) & (ranges <= cfg.max_range))[:: cfg.stride]
    r = ranges[keep]
    sig = np.hypot(cfg.map_sigma, r * r / fb * disparity_sigma)
    return MatchPoints(np.asarray(points_xy, dtype=np.float64)[keep], sig)


class DistanceField:
    """Distance from the points of a window of the grid to the nearest surface.

    The surface is the boundary between solid cells and the others. The field
    is signed at the cell centres (outside: distance to the nearest solid cell
    centre, inside: to the nearest other cell centre, both less half a cell,
    negative inside), so that its bilinear interpolation passes through zero
    on the boundary itself rather than at the centres of the boundary cells
    (which would pull every point half a cell into the solid).
    """

    def __init__(
        self,
        solid: NDArray[np.bool_],
        origin: tuple[float, float],
        resolution: float,
        max_distance: float,
    ) -> None:
        self.resolution = float(resolution)
        """Cell size, m."""
        self.origin = (float(origin[0]), float(origin[1]))
        """Grid-frame position of the lower-left corner of cell (0, 0) of the window, m."""
        self.max_distance = float(max_distance)
        """Cap of the distances, m (also the distance outside the window)."""
        solid = np.asarray(solid, dtype=bool)
        cap = np.float32(max_distance)
        if solid.any() and not solid.all():
            out = cv2.distanceTransform((~solid).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)
            ins = cv2.distanceTransform(solid.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)
            half = np.float32(0.5)
            signed = np.where(solid, half - ins, out - half) * np.float32(resolution)
        else:
            signed = np.full(solid.shape, -cap if solid.any() else cap, dtype=np.float32)
        self.signed = np.clip(signed, -cap, cap).astype(np.float32)
        """(H, W) signed distance of each cell centre to the surface (negative inside), m,
        clipped to +-max_distance."""
        self._padded = np.append(np.abs(self.signed).ravel(), cap)

    def nearest(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance (m) at points ``(x, y)`` (any broadcastable shapes, m) taken from the
        cell they fall in (``max_distance`` outside the window)."""
        h, w = self.signed.shape
        j = np.floor((x - self.origin[0]) / self.resolution).astype(np.int64)
        i = np.floor((y - self.origin[1]) / self.resolution).astype(np.int64)
        i, j = np.broadcast_arrays(i, j)
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        flat = np.where(inside, i * w + j, h * w)
        return self._padded[flat].astype(np.float64)

    def interpolate(
        self, xy: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Distance (N,) to the surface at points (N, 2), m (bilinear in the signed
        field), and its gradient (N, 2)."""
        h, w = self.signed.shape
        u = (xy[:, 0] - self.origin[0]) / self.resolution - 0.5
        v = (xy[:, 1] - self.origin[1]) / self.resolution - 0.5
        j = np.floor(u).astype(np.int64)
        i = np.floor(v).astype(np.int64)
        fu, fv = u - j, v - i
        inside = (i >= 0) & (i < h - 1) & (j >= 0) & (j < w - 1)
        d = np.full(xy.shape[0], self.max_distance)
        g = np.zeros((xy.shape[0], 2))
        if inside.any():
            ii, jj, a, b = i[inside], j[inside], fu[inside], fv[inside]
            f = self.signed
            d00, d01 = f[ii, jj], f[ii, jj + 1]
            d10, d11 = f[ii + 1, jj], f[ii + 1, jj + 1]
            sd = (d00 * (1 - a) + d01 * a) * (1 - b) + (d10 * (1 - a) + d11 * a) * b
            sign = np.where(sd < 0, -1.0, 1.0)
            d[inside] = np.abs(sd)
            g[inside, 0] = sign * ((d01 - d00) * (1 - b) + (d11 - d10) * b) / self.resolution
            g[inside, 1] = sign * ((d10 - d00) * (1 - a) + (d11 - d01) * a) / self.resolution
        return d, g


def _loglik(d: NDArray[np.float64], sigma: NDArray[np.float64], outlier: float) -> NDArray:
    """Log likelihood of points at distance ``d`` from the map (broadcast with sigma)."""
    return np.log(np.exp(-0.5 * (d / sigma) ** 2) + outlier)


def odometry_noise(travel: float, turn: float, cfg: ScanMatchConfig) -> NDArray[np.float64]:
    """(3, 3) covariance (x m, y m, theta rad) the odometry adds over a step of
    ``travel`` m driven and ``turn`` rad turned (random-walk errors: variances
    grow linearly with the travel and the turn)."""
    trans = cfg.odom_trans_noise**2 * max(travel, 0.0)
    rot = math.radians(cfg.odom_heading_noise_deg) ** 2 * max(travel, 0.0) + math.radians(
        cfg.odom_rot_noise_deg
    ) ** 2 * max(turn, 0.0)
    return np.diag([trans, trans, rot])


def covariance_floor(cfg: ScanMatchConfig) -> NDArray[np.float64]:
    """(3, 3) smallest covariance of the pose (x m, y m, theta rad)."""
    t2 = cfg.prior_floor_m**2
    return np.diag([t2, t2, math.radians(cfg.prior_floor_deg) ** 2])


def match(
    points: MatchPoints,
    hits: NDArray[np.float32],
    seen: NDArray[np.float32],
    origin: tuple[float, float],
    resolution: float,
    predicted: SE2,
    prior: NDArray[np.float64],
    cfg: ScanMatchConfig,
) -> MatchResult:
    """Match ``points`` (robot frame) against a grid's surfaces around the robot
    pose ``predicted``, whose covariance (x m, y m, theta rad) is ``prior`` (3, 3).

    ``hits`` and ``seen`` (H, W; row i along +y, cell (0, 0) at ``origin``,
    grid frame) count, over all readings so far, the obstacle points that fell
    in each cell and the readings that saw the cell at all. Surfaces are the
    cells with at least ``min_hits`` hits in at least ``min_hit_fraction`` of
    the readings that saw them (a consensus of every reading, not only of the
    last few, which would let the frame drift with them); only points that
    fall, at the prediction, on a cell seen before are matched. See the
    module docstring.
    """
    zero = np.zeros((3, 3))
    prior = np.asarray(prior, dtype=np.float64)
    res = float(resolution)
    h, w = hits.shape
    # Only points where the grid has seen something: a point beyond the end of
    # a mapped surface (new structure entering the view) would be pulled onto
    # that end, dragging the pose back along the motion.
    if points.xy.shape[0]:
        q0 = predicted.apply(points.xy)
        ci = np.floor((q0[:, 1] - origin[1]) / res).astype(np.int64)
        cj = np.floor((q0[:, 0] - origin[0]) / res).astype(np.int64)
        ok = (ci >= 0) & (ci < h) & (cj >= 0) & (cj < w)
        ok[ok] = seen[ci[ok], cj[ok]] >= np.float32(cfg.min_seen)
        points = MatchPoints(points.xy[ok], points.sigma[ok])
    n = int(points.xy.shape[0])

    def rejected(
        reason: str, inl: int = 0, info: NDArray[np.float64] = zero, gain: float = 0.0
    ) -> MatchResult:
        return MatchResult(predicted, predicted, False, reason, n, inl, gain, info, 0, prior)

    if n < cfg.min_points:
        return rejected("few points")
    # The window of the grid the search can reach (one cell more for the surfaces).
    world = predicted.apply(points.xy)
    reach = cfg.search_xy + math.radians(cfg.search_deg) * float(
        np.hypot(points.xy[:, 0], points.xy[:, 1]).max()
    )
    pad = reach + cfg.max_distance + res
    j0 = max(0, math.floor((world[:, 0].min() - pad - origin[0]) / res) - 1)
    j1 = min(w, math.ceil((world[:, 0].max() + pad - origin[0]) / res) + 1)
    i0 = max(0, math.floor((world[:, 1].min() - pad - origin[1]) / res) - 1)
    i1 = min(h, math.ceil((world[:, 1].max() + pad - origin[1]) / res) + 1)
    if i1 - i0 < 2 or j1 - j0 < 2:
        return rejected("no map")
    hw = hits[i0:i1, j0:j1]
    solid = (hw >= np.float32(cfg.min_hits)) & (
        hw >= np.float32(cfg.min_hit_fraction) * seen[i0:i1, j0:j1]
    )
    if not solid.any():
        return rejected("no map")
    field = DistanceField(
        solid, (origin[0] + j0 * res, origin[1] + i0 * res), res, cfg.max_distance
    )
    sigma = points.sigma
    w_pt = cfg.point_weight
    inv_prior = np.linalg.inv(prior)

    # Coarse: every whole-cell shift and angle step, nearest-cell distances.
    steps_xy = int(math.floor(cfg.search_xy / res + 1e-9))
    dxy = np.arange(-steps_xy, steps_xy + 1) * res
    step_th = math.radians(cfg.angle_step_deg)
    steps_th = int(math.floor(cfg.search_deg / cfg.angle_step_deg + 1e-9))
    dth = np.arange(-steps_th, steps_th + 1) * step_th
    th = predicted.theta + dth
    c, s = np.cos(th), np.sin(th)
    px, py = points.xy[:, 0], points.xy[:, 1]
    rx = predicted.x + c[:, None] * px[None, :] - s[:, None] * py[None, :]  # (A, N)
    ry = predicted.y + s[:, None] * px[None, :] + c[:, None] * py[None, :]
    d = field.nearest(
        rx[:, None, None, :] + dxy[None, :, None, None],
        ry[:, None, None, :] + dxy[None, None, :, None],
    )  # (A, X, Y, N)
    ll = w_pt * _loglik(d, sigma, cfg.outlier).sum(axis=-1)  # (A, X, Y)
    offsets = np.stack(
        np.broadcast_arrays(dxy[None, :, None], dxy[None, None, :], dth[:, None, None]), axis=-1
    )  # (A, X, Y, 3)
    log_prior = -0.5 * np.einsum("...i,ij,...j->...", offsets, inv_prior, offsets)
    a, ix, iy = np.unravel_index(int(np.argmax(ll + log_prior)), ll.shape)
    xi = np.array([dxy[ix], dxy[iy], dth[a]])  # offset from the prediction

    # Fine: Gauss-Newton on the interpolated field, inlier weights from the mixture.
    h_data = zero
    for _ in range(cfg.iterations):
        pose = SE2(predicted.x + xi[0], predicted.y + xi[1], predicted.theta + xi[2])
        q = pose.apply(points.xy)
        dist, grad = field.interpolate(q)
        hit = np.exp(-0.5 * (dist / sigma) ** 2)
        wt = w_pt * hit / (hit + cfg.outlier) / sigma**2
        lever = q - np.array([pose.x, pose.y])
        jac = np.stack(
            [grad[:, 0], grad[:, 1], -grad[:, 0] * lever[:, 1] + grad[:, 1] * lever[:, 0]], -1
        )
        h_data = (jac * wt[:, None]).T @ jac
        b = (jac * (wt * dist)[:, None]).sum(axis=0)
        h = h_data + inv_prior
        g = b + inv_prior @ xi
        try:
            step = -np.linalg.solve(h, g)
        except np.linalg.LinAlgError:
            break
        xi = xi + step
        if abs(step[0]) + abs(step[1]) < 1e-4 and abs(step[2]) < 1e-5:
            break

    # Information of the data about (x, y, theta * L): keep the well-pinned directions.
    scale = np.array([1.0, 1.0, 1.0 / THETA_SCALE_M])
    info = h_data * scale[:, None] * scale[None, :]
    # Conditioning of what is known after the match (data and prediction): a
    # direction neither pins down (a featureless corridor's axis under a loose
    # prediction) keeps the prediction.
    post = (h_data + inv_prior) * scale[:, None] * scale[None, :]
    evals, evecs = np.linalg.eigh(post)
    good = evals >= cfg.min_information
    xi_s = xi / scale
    xi_kept = (evecs[:, good] @ (evecs[:, good].T @ xi_s)) * scale
    final = SE2(predicted.x + xi_kept[0], predicted.y + xi_kept[1], predicted.theta + xi_kept[2])
    q_f = final.apply(points.xy)
    dist_f = field.nearest(q_f[:, 0], q_f[:, 1])
    inliers = int((dist_f <= cfg.inlier_sigmas * sigma).sum())
    if inliers < cfg.min_inliers:
        return rejected("few inliers", inliers, info)
    if not good.any():
        return rejected("ill-conditioned", inliers, info)
    d_pred, _ = field.interpolate(world)
    d_fin, _ = field.interpolate(final.apply(points.xy))
    gain = float(
        w_pt * (_loglik(d_fin, sigma, cfg.outlier) - _loglik(d_pred, sigma, cfg.outlier)).sum()
    )
    if gain < cfg.min_gain:
        return rejected("no gain", inliers, info, gain)
    kept_info = evecs[:, good].T @ info @ evecs[:, good]
    kept = evecs[:, good] @ kept_info @ evecs[:, good].T
    kept = kept / scale[:, None] / scale[None, :]  # back to (x, y, theta)
    cov = np.linalg.inv(inv_prior + kept)
    cov = 0.5 * (cov + cov.T)
    return MatchResult(final, predicted, True, "ok", n, inliers, gain, info, int(good.sum()), cov)
