"""Radial map: the nearest obstacle in each image column (Jose, Figure 3).

Every valid disparity is triangulated into the robot frame. A pixel is an
obstacle when its height lies in the band the robot can collide with: above
``min_height`` (the floor is not an obstacle) and below the body height. The
test uses the lower end of the height interval that a disparity error of
``disparity_noise`` pixels allows, so floor points far away, whose heights
are uncertain by several centimetres, do not turn into obstacles.

Per column the ``min_pixels``-th largest obstacle disparity (the maximum,
robust to a few stray pixels) gives the nearest obstacle: its range and
bearing from the camera, in the robot frame. Columns without an obstacle
report how far they are seen free: up to the farthest valid floor pixel
(the floor is visible there, so nothing stands in the way along the ray);
columns with an obstacle are free up to it. Everything farther than
``max_range`` is ignored (the disparity there is too small to trust): a
column whose nearest surface lies beyond it reports none (the surface is
found among pixels up to 1.25 ``max_range`` first, so that an obstacle just
within the limit keeps all of its pixels), and the floor counts only within
it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robot.core.camera import TrinocularHead
from robot.core.config import RadialMapConfig
from robot.perception.dense_stereo import DisparityImage

_TINY_DISPARITY = 1e-3
"""Disparities are clamped to this when the noise interval reaches zero, px."""
_CLUSTER_REACH = 1.25
"""Obstacle pixels up to this times ``max_range`` join the columns' clusters, whose
ranges are then cut at ``max_range``: cutting the pixels themselves there would
leave only the short-reading pixels of an obstacle near the limit."""


@dataclass(frozen=True)
class RadialMap:
    """Nearest obstacle and free extent per reference-image column, robot frame."""

    t: float
    """Capture time of the stereo images, s."""
    origin: NDArray[np.float64]
    """(2,) ray origin: the reference camera's position (x, y) in the robot frame, m."""
    bearing: NDArray[np.float64]
    """(W,) direction of each column's ray from ``origin``, rad, counter-clockwise
    from robot +x (the column's central ray, or the obstacle point's direction)."""
    range: NDArray[np.float64]
    """(W,) horizontal distance from ``origin`` to the nearest obstacle, m; inf = none seen."""
    free_range: NDArray[np.float64]
    """(W,) the ray is seen free from ``origin`` up to this distance, m (0 = nothing
    known); equals ``range`` where an obstacle is seen."""
    points: NDArray[np.float64]
    """(N, 2) obstacle points (x, y) in the robot frame, m: one per column with a finite range."""
    point_columns: NDArray[np.intp]
    """(N,) image column of each obstacle point."""
    heights: NDArray[np.float64]
    """(N,) estimated height above the floor of each obstacle point, m."""
    max_range: float
    """Distances beyond this were ignored, m."""

    @property
    def width(self) -> int:
        """Number of image columns."""
        return int(self.range.shape[0])


@dataclass(frozen=True)
class RayTable:
    """Per-pixel ray directions of the reference camera in the robot frame.

    A pixel at disparity d is the robot-frame point ``position + (fb / d) * q``
    with ``q`` its ray scaled to unit optical depth: one multiply per pixel
    instead of a triangulation.
    """

    q: NDArray[np.float64]
    """(3, H, W) robot-frame ray per pixel, metres per metre of optical depth."""
    q_horizontal: NDArray[np.float64]
    """(H, W) horizontal length of ``q``."""
    position: NDArray[np.float64]
    """(3,) reference camera centre in the robot frame, m."""
    fb: float
    """fx * baseline_right, px m: depth = fb / disparity."""
    bearing: NDArray[np.float64]
    """(W,) robot-frame bearing of each column's ray through the horizon row, rad."""

    @staticmethod
    def from_head(head: TrinocularHead) -> RayTable:
        cam = head.reference
        k = cam.intrinsics
        vv, uu = np.mgrid[0 : k.height, 0 : k.width].astype(np.float64)
        rays = np.stack([(uu - k.cx) / k.fx, (vv - k.cy) / k.fy, np.ones_like(uu)])
        q = np.einsum("ij,jhw->ihw", cam.mount.rotation(), rays)
        return RayTable(
            q=q,
            q_horizontal=np.hypot(q[0], q[1]),
            position=cam.mount.position.copy(),
            fb=k.fx * head.baseline_right,
            bearing=column_bearings(head),
        )


def column_bearings(head: TrinocularHead) -> NDArray[np.float64]:
    """(W,) robot-frame bearing of each reference column's ray through the horizon row."""
    cam = head.reference
    k = cam.intrinsics
    u = np.arange(k.width, dtype=np.float64)
    v = np.full_like(u, cam.horizon_row())
    rays = k.backproject(np.stack([u, v], axis=-1), np.ones_like(u))
    dirs = rays @ cam.mount.rotation().T
    return np.arctan2(dirs[:, 1], dirs[:, 0])


def compute_radial_map(
    disparity: NDArray[np.floating],
    head: TrinocularHead,
    cfg: RadialMapConfig,
    body_height: float,
    t: float = 0.0,
    rays: RayTable | None = None,
) -> RadialMap:
    """Radial map of one disparity image (H, W) pixels, NaN = invalid.

    ``rays`` (from :meth:`RayTable.from_head` of the same head) saves its
    computation when maps are made repeatedly.
    """
    k = head.intrinsics
    d = np.asarray(disparity)
    if d.shape != k.shape:
        raise ValueError(
            f"compute_radial_map: disparity must be {k.shape} (the reference camera), got {d.shape}"
        )
    if not np.issubdtype(d.dtype, np.floating):
        raise ValueError(f"compute_radial_map: disparity must be float, got {d.dtype}")
    if not body_height > cfg.min_height:
        raise ValueError(
            f"compute_radial_map: body height {body_height} m must exceed min_height "
            f"{cfg.min_height} m"
        )
    rays = RayTable.from_head(head) if rays is None else rays
    h, w = k.shape
    origin = rays.position[:2].copy()
    d = d.astype(np.float64)
    d_min = rays.fb / (_CLUSTER_REACH * cfg.max_range)
    with np.errstate(invalid="ignore", divide="ignore"):
        seen = d > d_min  # NaN (invalid) compares False
        depth = np.where(seen, rays.fb / np.where(seen, d, 1.0), np.inf)
        dist = depth * rays.q_horizontal
        qz = rays.q[2]
        # Lower end of the height interval for disparity d +- noise: height is
        # monotonic in 1 / d, so it is one of the two ends.
        d_low_end = np.where(
            qz > 0, d + cfg.disparity_noise, np.maximum(d - cfg.disparity_noise, _TINY_DISPARITY)
        )
        height_low = rays.position[2] + rays.fb * qz / np.where(seen, d_low_end, 1.0)
    seen &= dist <= _CLUSTER_REACH * cfg.max_range
    obstacle = seen & (height_low > cfg.min_height) & (height_low < body_height)
    floor = seen & (height_low <= cfg.min_height) & (dist <= cfg.max_range)

    # Per column, the nearest surface: the largest disparity at which at least
    # min_pixels obstacle pixels agree within the cluster tolerance; its
    # median is the column's disparity.
    rows, cols, d_col = nearest_cluster(
        np.where(obstacle, d, -np.inf), cfg.min_pixels, cfg.cluster_tolerance
    )
    within = rays.fb / d_col * rays.q_horizontal[rows, cols] <= cfg.max_range
    rows, cols, d_col = rows[within], cols[within], d_col[within]
    z = rays.fb / d_col
    pts = rays.position[:, None] + z[None, :] * rays.q[:, rows, cols]

    bearing = rays.bearing.copy()
    rng = np.full(w, np.inf)
    rng[cols] = z * rays.q_horizontal[rows, cols]
    has = np.zeros(w, dtype=bool)
    has[cols] = True
    bearing[cols] = np.arctan2(pts[1] - origin[1], pts[0] - origin[0])
    free = np.where(floor, dist, 0.0).max(axis=0)
    free = np.where(has, rng, free)
    return RadialMap(
        t=float(t),
        origin=origin,
        bearing=bearing,
        range=rng,
        free_range=free,
        points=pts[:2].T.copy(),
        point_columns=cols.astype(np.intp),
        heights=pts[2].copy(),
        max_range=float(cfg.max_range),
    )


def nearest_cluster(
    obs_d: NDArray[np.float64], min_pixels: int, tolerance: float
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
    """Nearest well-supported disparity per column of ``obs_d`` (H, W).

    ``obs_d`` holds obstacle disparities, -inf elsewhere. For each column the
    disparities are sorted nearest first; the first run of ``min_pixels``
    values spanning at most 2 * ``tolerance`` starts the cluster; every value
    within ``tolerance`` of that run's middle belongs to it. Returns, for the
    columns with a cluster, a representative row (the member nearest the
    median), the column index and the cluster's median disparity.
    """
    h, w = obs_d.shape
    m = max(1, min(min_pixels, h))
    s = -np.sort(-obs_d, axis=0)  # descending; -inf last
    with np.errstate(invalid="ignore"):
        span = s[: h - m + 1] - s[m - 1 :]
    ok = np.isfinite(s[m - 1 :]) & (span <= 2.0 * tolerance)
    has = ok.any(axis=0)
    cols = np.flatnonzero(has)
    if not cols.size:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty, np.zeros(0)
    first = np.argmax(ok[:, cols], axis=0)
    centre = s[first + m // 2, cols]
    member = np.abs(obs_d[:, cols] - centre[None, :]) <= tolerance
    vals = np.where(member, obs_d[:, cols], np.nan)
    median = np.nanmedian(vals, axis=0)
    rows = np.nanargmin(np.where(member, np.abs(obs_d[:, cols] - median[None, :]), np.nan), axis=0)
    return rows.astype(np.intp), cols.astype(np.intp), median


class RadialMapper:
    """Pipeline stage: disparity image -> radial map. Stateless between frames."""

    def __init__(self, cfg: RadialMapConfig, head: TrinocularHead, body_height: float) -> None:
        if not (math.isfinite(body_height) and body_height > cfg.min_height):
            raise ValueError(
                f"RadialMapper: body height {body_height} m must exceed "
                f"radial_map.min_height {cfg.min_height} m"
            )
        self.cfg = cfg
        self.head = head
        self.body_height = float(body_height)
        self.rays = RayTable.from_head(head)

    def reset(self) -> None:
        """Nothing is kept between frames."""

    def update(self, disparity: DisparityImage, t: float) -> RadialMap:
        """Radial map of ``disparity`` (the reference camera's disparity image)."""
        if not isinstance(disparity, DisparityImage):
            raise ValueError(
                f"RadialMapper.update: expected a DisparityImage, got {type(disparity).__name__}"
            )
        return compute_radial_map(
            disparity.disparity, self.head, self.cfg, self.body_height, t, self.rays
        )
