"""Feature visual compass: the robot's turn between two views from ORB features.

The edge compass of the wall model (:meth:`robot.mapping.walls.WallMapper._visual_turn`)
reads the turn from the far vertical edges of the horizon line. In an open
room there are few of them (the reception: 3-10 matches a view, people close
in front hiding the rest) and the odometry's heading walks on unchecked: one
bump put 2 degrees into the model there for good. Jose localised with
stereo SIFT features over the whole image; this stage uses the same idea
for the turn only, with ORB features (binary descriptors: several times
cheaper than SIFT on this machine):

1. Stereo features. ORB keypoints of the reference and the right image;
   a reference keypoint is matched to the right keypoint of smallest
   Hamming distance on the same row (within ``row_tolerance``), within the
   disparity range, when that distance is at most ``max_hamming`` and the
   second best is clearly worse (``ratio``). Triangulated, it is a point of
   the robot frame.
2. Tracking. Each stereo point of the last view, moved into this view by
   the odometry's step, is looked for among this view's reference keypoints
   near its predicted pixel (``track_window_px`` across, ``track_rows``
   up and down), by the same distance and ratio tests.
3. Turn. Per tracked point farther than ``min_range`` (parallax from the
   translation's error is small there), the heading correction that moves
   its predicted bearing onto the observed one; the correction most pairs
   agree on within ``consensus_deg`` (a moving person or a repeated texture
   gives a few outliers, not a majority), refined as the mean of those.
   None with fewer than ``min_pairs`` agreeing pairs or outside
   ``window_sigmas`` odometry sigmas.

The result is a correction of the odometry's turn since the last view,
with its variance; the wall model fuses it with its edge compass.
Deterministic: ORB and the matching have no random draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.core.camera import TrinocularHead
from robot.core.config import VisualCompassConfig
from robot.core.errors import check_stage_input, check_stage_time
from robot.core.geometry import SE2


@dataclass(frozen=True)
class StereoFeatures:
    """ORB features of one stereo pair that were found in both images."""

    uv: NDArray[np.float64]
    """(N, 2) pixel (column, row) in the reference image."""
    points: NDArray[np.float64]
    """(N, 3) triangulated points, robot frame, m."""
    descriptors: NDArray[np.uint8]
    """(N, 32) ORB descriptors of the reference keypoints."""
    all_uv: NDArray[np.float64]
    """(M, 2) every reference keypoint (tracking looks for the last view's points here)."""
    all_descriptors: NDArray[np.uint8]
    """(M, 32) their descriptors."""

    def __len__(self) -> int:
        return int(self.uv.shape[0])


@dataclass(frozen=True)
class CompassTurn:
    """The feature compass's correction of the odometry's turn since the last view."""

    t: float
    """Capture time of the view, s."""
    turn: float | None
    """Correction to add to the odometry's heading change since the last view, rad
    (counter-clockwise); None when the view could not measure it."""
    variance: float
    """Variance of ``turn``, rad^2 (inf when None)."""
    pairs: int
    """Tracked points that agree on ``turn``."""
    tracked: int
    """Points of the last view found again in this one."""
    features: int
    """Stereo features of this view."""


def _orb(cfg: VisualCompassConfig) -> cv2.ORB:
    return cv2.ORB_create(
        nfeatures=cfg.features,
        scaleFactor=1.2,
        nlevels=4,
        edgeThreshold=cfg.border,
        patchSize=cfg.border,
        fastThreshold=cfg.fast_threshold,
    )


def _keypoints(
    orb: cv2.ORB, image: NDArray[np.uint8]
) -> tuple[NDArray[np.float64], NDArray[np.uint8]]:
    kps, desc = orb.detectAndCompute(image, None)
    if desc is None or not kps:
        return np.zeros((0, 2)), np.zeros((0, 32), np.uint8)
    return np.array([k.pt for k in kps], dtype=np.float64), desc


def best_matches(
    a: NDArray[np.uint8],
    b: NDArray[np.uint8],
    allowed: NDArray[np.bool_],
    max_distance: float,
    ratio: float,
) -> NDArray[np.intp]:
    """For each descriptor of ``a`` (N, 32) the index of its nearest descriptor
    of ``b`` (M, 32) among the ``allowed`` (N, M) pairs, or -1: kept when its
    Hamming distance is at most ``max_distance``, below ``ratio`` times the
    second nearest allowed one, and no other row of ``a`` takes the same one
    nearer."""
    n, m = a.shape[0], b.shape[0]
    out = np.full(n, -1, np.intp)
    if n == 0 or m == 0 or not np.any(allowed):
        return out
    dist, idx = cv2.batchDistance(
        a, b, cv2.CV_32S, normType=cv2.NORM_HAMMING, K=2, mask=allowed.astype(np.uint8)
    )
    best = dist[:, 0].astype(np.float64)
    second = np.where(idx[:, 1] >= 0, dist[:, 1].astype(np.float64), np.inf)
    good = (idx[:, 0] >= 0) & (best <= max_distance) & (best < ratio * second)
    rows = np.flatnonzero(good)
    if rows.size == 0:
        return out
    cols = idx[rows, 0]
    # One row per column: the nearest (then the first) keeps it.
    order = np.lexsort((rows, best[rows], cols))
    first = np.ones(order.size, bool)
    first[1:] = cols[order][1:] != cols[order][:-1]
    keep = rows[order][first]
    out[keep] = idx[keep, 0]
    return out


def stereo_features(
    ref: NDArray[np.uint8],
    right: NDArray[np.uint8],
    head: TrinocularHead,
    cfg: VisualCompassConfig,
    orb: cv2.ORB | None = None,
) -> StereoFeatures:
    """ORB features of the pair matched along rows and triangulated (robot frame)."""
    orb = orb if orb is not None else _orb(cfg)
    uv_l, d_l = _keypoints(orb, ref)
    uv_r, d_r = _keypoints(orb, right)
    disp = uv_l[:, None, 0] - uv_r[None, :, 0]
    ok = (
        (np.abs(uv_l[:, None, 1] - uv_r[None, :, 1]) <= cfg.row_tolerance)
        & (disp >= cfg.min_disparity)
        & (disp <= cfg.max_disparity)
    )
    j = best_matches(d_l, d_r, ok, cfg.max_hamming, cfg.ratio)
    has = j >= 0
    uv = uv_l[has]
    d = uv_l[has, 0] - uv_r[j[has], 0]
    opt = head.triangulate(uv[:, 0], uv[:, 1], d)
    pts = head.reference.to_robot(opt) if opt.shape[0] else np.zeros((0, 3))
    return StereoFeatures(
        uv=uv,
        points=np.asarray(pts, np.float64).reshape(-1, 3),
        descriptors=d_l[has],
        all_uv=uv_l,
        all_descriptors=d_l,
    )


def _consensus(eps: NDArray[np.float64], tol: float) -> NDArray[np.float64] | None:
    """The values within ``tol`` of the value with most others within ``tol``
    (ties: the first in sorted order); None when there are none."""
    if eps.size == 0:
        return None
    s = np.sort(eps)
    hi = np.searchsorted(s, s + tol, side="right")
    lo = np.searchsorted(s, s - tol, side="left")
    i = int(np.argmax(hi - lo))
    return s[lo[i] : hi[i]]


def _project(
    head: TrinocularHead, pts: NDArray[np.float64], motion: SE2
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Pixels (N, 2) at which points ``pts`` (N, 3) of the key view's robot frame
    appear after the robot moved by ``motion`` (its pose in that frame), and
    which lie in front of the camera."""
    moved = np.column_stack([motion.apply_inverse(pts[:, :2]), pts[:, 2]])
    return head.intrinsics.project(head.reference.from_robot(moved))


def _columns_after(
    head: TrinocularHead, pts: NDArray[np.float64], x: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Columns (N,) of :func:`_project` for the motion ``x`` = (x, y, theta)."""
    return _project(head, pts, SE2(float(x[0]), float(x[1]), float(x[2])))[0][:, 0]


def refine_motion(
    pts: NDArray[np.float64],
    u_obs: NDArray[np.float64],
    step: SE2,
    sigma_t: float,
    head: TrinocularHead,
    pixel_sigma: float,
    iterations: int = 4,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Robot motion (x, y, theta) that puts the points ``pts`` (N, 3) of the key
    view at the observed columns ``u_obs`` (N,), with the odometry's ``step``
    as the prior of its translation (``sigma_t`` m each way; its heading is
    free). Gauss-Newton on the column residuals, Huber-weighted at two
    ``pixel_sigma``. Returns the motion, its (3, 3) covariance and the final
    residuals (N,), px."""
    x = np.array(step.as_tuple(), dtype=np.float64)
    x0 = x.copy()
    prior = np.diag([1.0 / sigma_t**2, 1.0 / sigma_t**2, 0.0])
    w_px = 1.0 / pixel_sigma**2
    h = np.array([1e-4, 1e-4, 1e-5])
    cov = np.diag([sigma_t**2, sigma_t**2, math.inf])
    r = _columns_after(head, pts, x) - u_obs
    for _ in range(iterations):
        jac = np.empty((pts.shape[0], 3))
        for i in range(3):
            xi = x.copy()
            xi[i] += h[i]
            jac[:, i] = (_columns_after(head, pts, xi) - u_obs - r) / h[i]
        a = np.abs(r) / (2.0 * pixel_sigma)
        w = w_px * np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))
        info = jac.T @ (jac * w[:, None]) + prior
        grad = jac.T @ (w * r) + prior @ (x - x0)
        try:
            delta = np.linalg.solve(info, -grad)
            cov = np.linalg.inv(info)
        except np.linalg.LinAlgError:
            break
        x = x + delta
        r = _columns_after(head, pts, x) - u_obs
        if float(np.max(np.abs(delta))) < 1e-7:
            break
    return x, cov, r


def feature_turn(
    key: StereoFeatures,
    cur: StereoFeatures,
    step: SE2,
    var_odo: float,
    head: TrinocularHead,
    cfg: VisualCompassConfig,
) -> tuple[float | None, float, int, int]:
    """Correction of the odometry ``step`` (key view's robot frame -> this one)'s
    turn from the key view's stereo points found again in this view: (turn rad
    or None, variance, pairs used, tracked points).

    The far pairs that agree on one turn (translation from the odometry) are
    the inliers; the motion is then refined in all three coordinates on
    every tracked pair within ``inlier_px`` (Gauss-Newton on the columns,
    the odometry's translation as prior), so that the odometry's error of
    translation since the key view does not turn into heading error.
    """
    if len(key) == 0 or cur.all_uv.shape[0] == 0:
        return None, math.inf, 0, 0
    uv_pred, front = _project(head, key.points, step)
    k = head.intrinsics
    window = max(math.radians(cfg.min_window_deg), cfg.window_sigmas * math.sqrt(var_odo))
    reach = cfg.track_window_px + k.fx * math.tan(min(window, 1.0))
    du = np.abs(uv_pred[:, None, 0] - cur.all_uv[None, :, 0])
    dv = np.abs(uv_pred[:, None, 1] - cur.all_uv[None, :, 1])
    ok = front[:, None] & (du <= reach) & (dv <= cfg.track_rows)
    j = best_matches(key.descriptors, cur.all_descriptors, ok, cfg.max_hamming, cfg.ratio)
    has = j >= 0
    tracked = int(np.count_nonzero(has))
    cam = head.reference.mount.position[:2]
    far = np.linalg.norm(step.apply_inverse(key.points[:, :2]) - cam, axis=1) >= cfg.min_range
    use = np.flatnonzero(has & far)
    if use.size < cfg.min_pairs:
        return None, math.inf, 0, tracked
    # Bearings in the camera's horizontal plane (level camera: the column's angle).
    b_pred = np.arctan2(k.cx - uv_pred[use, 0], k.fx)
    b_obs = np.arctan2(k.cx - cur.all_uv[j[use], 0], k.fx)
    # The robot turned eps more than the odometry says: the scene appears eps to the right.
    eps = b_pred - b_obs
    inside = np.abs(eps) <= window
    use, eps = use[inside], eps[inside]
    agree = _consensus(eps, math.radians(cfg.consensus_deg))
    if agree is None or agree.size < cfg.min_pairs:
        return None, math.inf, 0 if agree is None else int(agree.size), tracked
    first = float(np.mean(agree))
    seed = use[np.abs(eps - first) <= math.radians(cfg.consensus_deg)]
    dist = math.hypot(step.x, step.y)
    sigma_t = cfg.odom_trans_noise * dist + 0.002
    start = SE2(step.x, step.y, step.theta + first)
    x, _, _ = refine_motion(
        key.points[seed], cur.all_uv[j[seed], 0], start, sigma_t, head, cfg.pixel_sigma
    )
    # Every tracked pair that the refined motion explains joins the final fit.
    every = np.flatnonzero(has)
    res = _columns_after(head, key.points[every], x) - cur.all_uv[j[every], 0]
    final = every[np.abs(res) <= cfg.inlier_px]
    if final.size < cfg.min_pairs:
        return None, math.inf, int(final.size), tracked
    x, cov, _ = refine_motion(
        key.points[final],
        cur.all_uv[j[final], 0],
        SE2(float(x[0]), float(x[1]), float(x[2])),
        sigma_t,
        head,
        cfg.pixel_sigma,
    )
    turn = float(x[2]) - step.theta
    if abs(turn) > window:
        return None, math.inf, int(final.size), tracked
    var = max(float(cov[2, 2]), math.radians(cfg.noise_deg) ** 2)
    return turn, var, int(final.size), tracked


class FeatureCompass:
    """Stateful stage: each stereo pair and odometry pose -> :class:`CompassTurn`.

    The turn is measured against a key view, not the last one, while enough
    of the key's points are still found (``key_min_fraction``) and the robot
    has not gone ``key_max_travel`` from it: the per-view corrections are the
    differences of those measurements, so their errors do not add up as a
    random walk over the views (turning on the spot most of all). When the
    key view fails, the last view measures the step and becomes the key.
    """

    def __init__(self, head: TrinocularHead, cfg: VisualCompassConfig) -> None:
        self.head = head
        self.cfg = cfg
        self._orb = _orb(cfg)
        self.reset()

    def reset(self) -> None:
        self._prev: StereoFeatures | None = None
        self._odom: SE2 | None = None
        self._key: StereoFeatures | None = None
        self._key_odom: SE2 | None = None
        self._key_turn = 0.0  # the key's measured turn error up to the last view, rad

    def _var_odo(self, step: SE2) -> float:
        dist = math.hypot(step.x, step.y)
        return math.radians(self.cfg.odom_heading_noise_deg) ** 2 * dist + math.radians(
            self.cfg.odom_rot_noise_deg
        ) ** 2 * abs(step.theta)

    def update(
        self, ref: NDArray[np.uint8], right: NDArray[np.uint8], odom: SE2, t: float
    ) -> CompassTurn:
        """Features of this pair; the turn error since the last call's pair."""
        for name, img in (("ref", ref), ("right", right)):
            if not isinstance(img, np.ndarray) or img.ndim != 2 or img.dtype != np.uint8:
                raise ValueError(f"FeatureCompass.update: {name} must be a (H, W) uint8 array")
        if ref.shape != right.shape:
            raise ValueError(
                f"FeatureCompass.update: ref {ref.shape} and right {right.shape} differ in shape"
            )
        check_stage_input("FeatureCompass.update", "odom", odom, SE2, "an SE2")
        check_stage_time("FeatureCompass.update", t)
        cfg = self.cfg
        cur = stereo_features(ref, right, self.head, cfg, self._orb)
        turn: float | None = None
        var, pairs, tracked = math.inf, 0, 0
        keep_key = False
        if self._key is not None and self._key_odom is not None:
            step = self._key_odom.between(odom)
            if math.hypot(step.x, step.y) <= cfg.key_max_travel:
                total, var, pairs, tracked = feature_turn(
                    self._key, cur, step, self._var_odo(step), self.head, cfg
                )
                if total is not None and tracked >= cfg.key_min_fraction * len(self._key):
                    turn = total - self._key_turn
                    self._key_turn = total
                    keep_key = True
        if not keep_key and self._key is not self._prev and self._prev is not None:
            assert self._odom is not None
            step = self._odom.between(odom)
            turn, var, pairs, tracked = feature_turn(
                self._prev, cur, step, self._var_odo(step), self.head, cfg
            )
        if not keep_key:
            # This view is the new key: its points are measured from here on.
            self._key, self._key_odom, self._key_turn = cur, odom, 0.0
        self._prev, self._odom = cur, odom
        return CompassTurn(float(t), turn, var, pairs, tracked, len(cur))
