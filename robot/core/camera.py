"""Pinhole cameras, their mounts on the robot, and the camera rig.

Frames:
- camera optical frame: x right, y down, z forward (OpenCV convention);
- robot frame: x forward, y left, z up, origin on the floor under the
  robot's centre.

The stereo head is a trinocular L-shaped rig like the Triclops of the Jose
paper: a reference camera, a right camera displaced along the reference's
+x (epipolar lines are image rows) and a top camera displaced along its -y
(epipolar lines are image columns). All three images are rectified and share
the intrinsics, so one disparity axis serves both pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot.core.config import CameraConfig, RigConfig

# Rotation taking optical-frame axes to robot-frame axes for a camera that
# looks along robot +x: optical z -> robot x, optical x -> robot -y,
# optical y -> robot -z.
_R_ROBOT_FROM_OPTICAL_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of an undistorted (or rectified) pinhole camera, pixels."""

    width: int
    """Image width, pixels."""
    height: int
    """Image height, pixels."""
    fx: float
    """Focal length along image columns, pixels."""
    fy: float
    """Focal length along image rows, pixels."""
    cx: float
    """Principal point column, pixels (pixel centres at integers)."""
    cy: float
    """Principal point row, pixels."""

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera size must be positive, got {self.width}x{self.height}")
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(f"focal lengths must be positive, got fx={self.fx} fy={self.fy}")

    @property
    def K(self) -> NDArray[np.float64]:
        """3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the image, as numpy arrays are shaped."""
        return (self.height, self.width)

    @property
    def hfov(self) -> float:
        """Horizontal field of view, radians."""
        return math.atan2(self.cx + 0.5, self.fx) + math.atan2(self.width - 0.5 - self.cx, self.fx)

    def project(self, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Project optical-frame points (N, 3) to pixels (N, 2).

        Returns the pixel coordinates (u, v) and a mask of points in front
        of the camera (z > 0). Points behind the camera get NaN pixels.
        """
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        z = p[:, 2]
        front = z > 1e-9
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(front, self.fx * p[:, 0] / z + self.cx, np.nan)
            v = np.where(front, self.fy * p[:, 1] / z + self.cy, np.nan)
        return np.stack([u, v], axis=-1), front

    def backproject(self, uv: ArrayLike, depth: ArrayLike) -> NDArray[np.float64]:
        """Optical-frame points (N, 3) at pixels (N, 2) with depth z (N,), metres."""
        q = np.atleast_2d(np.asarray(uv, dtype=np.float64))
        z = np.asarray(depth, dtype=np.float64).reshape(-1)
        x = (q[:, 0] - self.cx) / self.fx * z
        y = (q[:, 1] - self.cy) / self.fy * z
        return np.stack([x, y, z], axis=-1)

    def column_bearings(self) -> NDArray[np.float64]:
        """Bearing of each image column's centre (W,), radians, left positive.

        For a level camera each column is a vertical plane through the
        camera centre at this bearing from the optical axis.
        """
        u = np.arange(self.width, dtype=np.float64)
        return np.arctan2(self.cx - u, self.fx)

    @staticmethod
    def from_config(cfg: CameraConfig) -> PinholeCamera:
        cx = (cfg.width - 1) / 2.0 if cfg.cx is None else cfg.cx
        cy = (cfg.height - 1) / 2.0 if cfg.cy is None else cfg.cy
        return PinholeCamera(cfg.width, cfg.height, cfg.fx, cfg.fy, cx, cy)


@dataclass(frozen=True)
class CameraMount:
    """Where a camera sits on the robot and where it looks."""

    x: float = 0.0
    """Optical centre, robot frame, metres forward."""
    y: float = 0.0
    """Optical centre, robot frame, metres left."""
    z: float = 0.0
    """Optical centre height above the floor, metres."""
    yaw: float = 0.0
    """Viewing direction, radians, counter-clockwise from robot +x."""
    pitch: float = 0.0
    """Downward tilt of the optical axis, radians (positive looks down)."""

    @property
    def position(self) -> NDArray[np.float64]:
        """(3,) optical centre in the robot frame, metres."""
        return np.array([self.x, self.y, self.z])

    def rotation(self) -> NDArray[np.float64]:
        """3x3 rotation mapping optical-frame vectors to robot-frame vectors."""
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        r_yaw = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        # Pitch down = rotation about robot +y by +pitch (x tips towards -z).
        r_pitch = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        return r_yaw @ r_pitch @ _R_ROBOT_FROM_OPTICAL_LEVEL

    def robot_from_camera(self) -> NDArray[np.float64]:
        """4x4 transform of optical-frame points into the robot frame."""
        m = np.eye(4)
        m[:3, :3] = self.rotation()
        m[:3, 3] = self.position
        return m


@dataclass(frozen=True)
class MountedCamera:
    """A camera with its intrinsics and its mount on the robot."""

    name: str
    intrinsics: PinholeCamera
    mount: CameraMount

    def to_robot(self, points_cam: ArrayLike) -> NDArray[np.float64]:
        """Optical-frame points (N, 3) -> robot-frame points (N, 3)."""
        p = np.atleast_2d(np.asarray(points_cam, dtype=np.float64))
        return p @ self.mount.rotation().T + self.mount.position

    def from_robot(self, points_robot: ArrayLike) -> NDArray[np.float64]:
        """Robot-frame points (N, 3) -> optical-frame points (N, 3)."""
        p = np.atleast_2d(np.asarray(points_robot, dtype=np.float64))
        return (p - self.mount.position) @ self.mount.rotation()

    def horizon_row(self) -> float:
        """Image row where the horizontal plane at camera height projects."""
        k = self.intrinsics
        return k.cy - k.fy * math.tan(self.mount.pitch)

    @property
    def is_level(self) -> bool:
        """True when the image plane is vertical (no pitch): image columns
        are then vertical planes in the world."""
        return abs(self.mount.pitch) < 1e-9


@dataclass(frozen=True)
class TrinocularHead:
    """The L-shaped stereo head: reference, right and (optional) top camera.

    All cameras share the reference camera's intrinsics and orientation.
    A point at depth Z (metres, along the optical axis) appears at column
    ``u_ref - d`` in the right image and at row ``v_ref + d_top`` in the top
    image, with ``d = fx * baseline_right / Z`` and
    ``d_top = fy * baseline_top / Z``.
    """

    reference: MountedCamera
    right: MountedCamera
    top: MountedCamera | None
    baseline_right: float
    """Distance from reference to right camera along optical +x, metres."""
    baseline_top: float
    """Distance from reference to top camera along optical -y, metres (0 if absent)."""

    @property
    def intrinsics(self) -> PinholeCamera:
        return self.reference.intrinsics

    @property
    def top_ratio(self) -> float:
        """Top-pair disparity per unit of right-pair disparity."""
        k = self.intrinsics
        return (k.fy * self.baseline_top) / (k.fx * self.baseline_right)

    def depth_from_disparity(self, disparity: ArrayLike) -> NDArray[np.float64]:
        """Depth Z (metres) from right-pair disparity (pixels); inf for d <= 0."""
        d = np.asarray(disparity, dtype=np.float64)
        with np.errstate(divide="ignore"):
            return np.where(d > 0, self.intrinsics.fx * self.baseline_right / d, np.inf)

    def disparity_from_depth(self, depth: ArrayLike) -> NDArray[np.float64]:
        """Right-pair disparity (pixels) of points at depth Z (metres)."""
        z = np.asarray(depth, dtype=np.float64)
        with np.errstate(divide="ignore"):
            return self.intrinsics.fx * self.baseline_right / z

    def triangulate(self, u: ArrayLike, v: ArrayLike, disparity: ArrayLike) -> NDArray[np.float64]:
        """Reference optical-frame points (N, 3) from pixel and disparity."""
        z = self.depth_from_disparity(disparity).reshape(-1)
        uv = np.stack([np.asarray(u, float).reshape(-1), np.asarray(v, float).reshape(-1)], -1)
        return self.intrinsics.backproject(uv, z)

    @staticmethod
    def from_config(cfg: RigConfig) -> TrinocularHead:
        s = cfg.stereo
        k = PinholeCamera.from_config(s.camera)
        ref_mount = _mount_from_config(s.camera)
        rot = ref_mount.rotation()
        # Right camera: + baseline along optical x; top camera: - baseline along optical y.
        right_pos = ref_mount.position + rot @ np.array([s.baseline_right, 0.0, 0.0])
        top_pos = ref_mount.position + rot @ np.array([0.0, -s.baseline_top, 0.0])

        def moved(p: NDArray[np.float64]) -> CameraMount:
            return CameraMount(
                float(p[0]), float(p[1]), float(p[2]), ref_mount.yaw, ref_mount.pitch
            )

        top = MountedCamera("top", k, moved(top_pos)) if s.baseline_top > 0 else None
        return TrinocularHead(
            reference=MountedCamera("ref", k, ref_mount),
            right=MountedCamera("right", k, moved(right_pos)),
            top=top,
            baseline_right=s.baseline_right,
            baseline_top=s.baseline_top if top is not None else 0.0,
        )


@dataclass(frozen=True)
class Rig:
    """Every camera of the robot: stereo head, colour camera, tray camera."""

    stereo: TrinocularHead
    colour: MountedCamera
    tray: PinholeCamera
    """Intrinsics of the camera that looks down at the food tray."""

    @staticmethod
    def from_config(cfg: RigConfig) -> Rig:
        return Rig(
            stereo=TrinocularHead.from_config(cfg),
            colour=MountedCamera(
                "colour", PinholeCamera.from_config(cfg.colour), _mount_from_config(cfg.colour)
            ),
            tray=PinholeCamera.from_config(cfg.tray),
        )


def _mount_from_config(cfg: CameraConfig) -> CameraMount:
    x, y, z = cfg.position
    return CameraMount(x, y, z, math.radians(cfg.yaw_deg), math.radians(cfg.pitch_deg))
