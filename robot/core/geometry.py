"""Planar rigid motions (SE(2)) and small geometric helpers.

Conventions used across the project: metres and radians; the robot frame
has x forward, y left, z up; angles are counter-clockwise from +x.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError


def wrap_angle(angle: float) -> float:
    """Return ``angle`` wrapped into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def wrap_angles(angles: ArrayLike) -> NDArray[np.float64]:
    """Vectorised :func:`wrap_angle`."""
    a = np.asarray(angles, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def rot2(theta: float) -> NDArray[np.float64]:
    """2x2 rotation matrix for a counter-clockwise angle ``theta``."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class SE2:
    """A planar pose or rigid motion: rotate by ``theta``, then translate.

    As a pose of frame B in frame A it maps B coordinates to A coordinates:
    ``p_A = pose.apply(p_B)``. Composition follows the usual convention,
    ``(T_AB @ T_BC) = T_AC``.
    """

    x: float = 0.0
    """Translation along x, metres."""
    y: float = 0.0
    """Translation along y, metres."""
    theta: float = 0.0
    """Rotation, radians, counter-clockwise; kept in [-pi, pi)."""

    def __post_init__(self) -> None:
        for name in ("x", "y", "theta"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"SE2.{name} must be finite, got {value!r}")
        object.__setattr__(self, "x", float(self.x))
        object.__setattr__(self, "y", float(self.y))
        object.__setattr__(self, "theta", wrap_angle(float(self.theta)))

    @staticmethod
    def identity() -> SE2:
        return SE2(0.0, 0.0, 0.0)

    @staticmethod
    def from_matrix(m: ArrayLike) -> SE2:
        """Build from a 3x3 homogeneous matrix."""
        a = np.asarray(m, dtype=np.float64)
        if a.shape != (3, 3):
            raise ValueError(f"SE2.from_matrix needs a 3x3 matrix, got shape {a.shape}")
        return SE2(a[0, 2], a[1, 2], math.atan2(a[1, 0], a[0, 0]))

    def as_matrix(self) -> NDArray[np.float64]:
        """3x3 homogeneous matrix."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return np.array([[c, -s, self.x], [s, c, self.y], [0.0, 0.0, 1.0]])

    @property
    def translation(self) -> NDArray[np.float64]:
        """(2,) translation vector, metres."""
        return np.array([self.x, self.y])

    def __matmul__(self, other: SE2) -> SE2:
        c, s = math.cos(self.theta), math.sin(self.theta)
        return SE2(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            self.theta + other.theta,
        )

    def inverse(self) -> SE2:
        c, s = math.cos(self.theta), math.sin(self.theta)
        return SE2(-c * self.x - s * self.y, s * self.x - c * self.y, -self.theta)

    def between(self, other: SE2) -> SE2:
        """Motion from this pose to ``other``: ``self.inverse() @ other``."""
        return self.inverse() @ other

    def apply(self, points: ArrayLike) -> NDArray[np.float64]:
        """Map points (N, 2) or (2,) from the local frame to the parent frame."""
        p = np.asarray(points, dtype=np.float64)
        c, s = math.cos(self.theta), math.sin(self.theta)
        x = c * p[..., 0] - s * p[..., 1] + self.x
        y = s * p[..., 0] + c * p[..., 1] + self.y
        return np.stack([x, y], axis=-1)

    def apply_inverse(self, points: ArrayLike) -> NDArray[np.float64]:
        """Map points (N, 2) or (2,) from the parent frame into the local frame."""
        p = np.asarray(points, dtype=np.float64)
        c, s = math.cos(self.theta), math.sin(self.theta)
        dx = p[..., 0] - self.x
        dy = p[..., 1] - self.y
        return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)

    def distance_to(self, other: SE2) -> float:
        """Euclidean distance between the two positions, metres."""
        return math.hypot(other.x - self.x, other.y - self.y)

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.theta)


def se3_from_se2(pose: SE2, z: float = 0.0) -> NDArray[np.float64]:
    """4x4 homogeneous matrix of a planar pose lifted to 3D at height ``z``."""
    m = np.eye(4)
    m[:2, :2] = rot2(pose.theta)
    m[0, 3], m[1, 3], m[2, 3] = pose.x, pose.y, z
    return m


def polygon_area(polygon: ArrayLike) -> float:
    """Signed area of a simple polygon (N, 2) by the shoelace formula, m^2.

    Positive for counter-clockwise vertex order.
    """
    p = np.asarray(polygon, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def points_in_polygon(points: ArrayLike, polygon: ArrayLike) -> NDArray[np.bool_]:
    """Even-odd test of points (N, 2) against a simple polygon (M, 2)."""
    pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
    poly = np.asarray(polygon, dtype=np.float64)
    inside = np.zeros(len(pts), dtype=bool)
    if len(poly) < 3:
        return inside
    px, py = pts[:, 0:1], pts[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    hits = crosses & (px < x_at)
    inside = (np.count_nonzero(hits, axis=1) % 2) == 1
    return inside


def point_segment_distance(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Distances from points (N, 2) to every segment a[j]-b[j] (M, 2): (N, M)."""
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))[:, None, :]
    a_ = np.atleast_2d(np.asarray(a, dtype=np.float64))[None, :, :]
    b_ = np.atleast_2d(np.asarray(b, dtype=np.float64))[None, :, :]
    ab = b_ - a_
    denom = np.maximum(np.sum(ab * ab, axis=-1), 1e-18)
    t = np.clip(np.sum((p - a_) * ab, axis=-1) / denom, 0.0, 1.0)
    closest = a_ + t[..., None] * ab
    return np.linalg.norm(p - closest, axis=-1)


_HULL_MIN_POINTS = 32
"""Below this many points the diameter is taken over all pairs (cheaper than a hull)."""


def point_set_diameter(points: ArrayLike) -> float:
    """Largest distance between two of the points (N, 2), m (0 for fewer than two).

    The two farthest points are vertices of the convex hull, so only the
    hull's vertices are compared: O(N log N) instead of all N^2 pairs.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] < 2:
        return 0.0
    if p.shape[0] >= _HULL_MIN_POINTS:
        # All on one line (or one point) leaves no hull: every pair is cheap enough then.
        with contextlib.suppress(QhullError):
            p = p[ConvexHull(p).vertices]
    d = p[:, None, :] - p[None, :, :]
    return float(np.sqrt(np.max(np.sum(d * d, axis=-1))))
