"""Camera calibration files in the ROS camera_info YAML format.

The format written by ROS ``camera_calibration`` and read by
``camera_info_manager``::

    image_width: 752
    image_height: 480
    camera_name: left
    camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
    distortion_model: plumb_bob
    distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
    rectification_matrix: {rows: 3, cols: 3, data: [...]}
    projection_matrix: {rows: 3, cols: 4, data: [fx', 0, cx', Tx, 0, fy', cy', 0, 0, 0, 1, 0]}

For the right camera of a rectified pair ``Tx = -fx' * baseline`` (metres),
so ``baseline = -P[0,3] / P[0,0]``; it is 0 for the left camera.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from robot.core.errors import CalibrationError

DISTORTION_MODELS = {
    "plumb_bob": (4, 5),
    "rational_polynomial": (8,),
    "equidistant": (4,),
}
"""Supported distortion models -> allowed coefficient counts."""


@dataclass(frozen=True)
class CameraInfo:
    """One camera's calibration, as in a ROS sensor_msgs/CameraInfo."""

    width: int
    """Image width, pixels."""
    height: int
    """Image height, pixels."""
    camera_name: str
    K: NDArray[np.float64]
    """Intrinsic matrix (3, 3) of the raw (distorted) image, pixels."""
    D: NDArray[np.float64]
    """Distortion coefficients (N,), OpenCV order (k1, k2, p1, p2[, k3...])."""
    distortion_model: str
    """plumb_bob, rational_polynomial or equidistant (fisheye)."""
    R: NDArray[np.float64]
    """Rectification rotation (3, 3): raw camera frame -> rectified frame."""
    P: NDArray[np.float64]
    """Projection matrix (3, 4) of the rectified image, pixels."""

    @property
    def baseline(self) -> float:
        """Distance to the reference camera along the rectified x axis, m."""
        return float(-self.P[0, 3] / self.P[0, 0])

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) as OpenCV wants it."""
        return (self.width, self.height)


def _matrix(data: dict[str, Any], key: str, rows: int, cols: int, src: str) -> NDArray[np.float64]:
    node = data.get(key)
    if not isinstance(node, dict):
        raise CalibrationError(src, key, "missing (expected rows, cols and data)")
    values = node.get("data")
    if not isinstance(values, list) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    ):
        raise CalibrationError(src, f"{key}.data", "expected a list of numbers")
    r, c = node.get("rows", rows), node.get("cols", cols)
    if (r, c) != (rows, cols) or len(values) != rows * cols:
        raise CalibrationError(
            src,
            key,
            f"expected {rows}x{cols} ({rows * cols} numbers), got {r}x{c} "
            f"with {len(values)} numbers",
        )
    m = np.asarray(values, dtype=np.float64).reshape(rows, cols)
    if not np.all(np.isfinite(m)):
        raise CalibrationError(src, key, "contains a non-finite number")
    return m


def camera_info_from_dict(data: Any, source: str) -> CameraInfo:
    """Check and convert parsed camera_info YAML; errors name ``source`` and the key."""
    if not isinstance(data, dict):
        raise CalibrationError(source, "", "expected a camera_info mapping")
    for key in ("image_width", "image_height"):
        v = data.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            raise CalibrationError(source, key, f"expected a positive integer, got {v!r}")
    model = data.get("distortion_model", "plumb_bob")
    if model not in DISTORTION_MODELS:
        known = ", ".join(DISTORTION_MODELS)
        raise CalibrationError(
            source, "distortion_model", f"unsupported {model!r} (known: {known})"
        )
    dnode = data.get("distortion_coefficients")
    if not isinstance(dnode, dict) or not isinstance(dnode.get("data"), list):
        raise CalibrationError(source, "distortion_coefficients", "missing data list")
    n = len(dnode["data"])
    if n not in DISTORTION_MODELS[model]:
        raise CalibrationError(
            source,
            "distortion_coefficients",
            f"{model} takes {' or '.join(map(str, DISTORTION_MODELS[model]))} numbers, got {n}",
        )
    d = _matrix(data, "distortion_coefficients", 1, n, source).reshape(-1)
    k = _matrix(data, "camera_matrix", 3, 3, source)
    if not (k[0, 0] > 0 and k[1, 1] > 0):
        raise CalibrationError(source, "camera_matrix", "focal lengths must be positive")
    r = _matrix(data, "rectification_matrix", 3, 3, source)
    if abs(np.linalg.det(r) - 1.0) > 1e-3:
        raise CalibrationError(source, "rectification_matrix", "is not a rotation")
    p = _matrix(data, "projection_matrix", 3, 4, source)
    if not p[0, 0] > 0:
        raise CalibrationError(source, "projection_matrix", "P[0,0] (fx') must be positive")
    name = data.get("camera_name", "")
    return CameraInfo(
        width=data["image_width"],
        height=data["image_height"],
        camera_name=str(name),
        K=k,
        D=d,
        distortion_model=model,
        R=r,
        P=p,
    )


def read_camera_info(path: str | Path) -> CameraInfo:
    """Load a camera_info YAML file (CalibrationError naming the file and key)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(p, "", f"cannot read: {exc.strerror or exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CalibrationError(p, "", f"not valid YAML: {exc}") from None
    return camera_info_from_dict(data, str(p))


def camera_info_to_dict(info: CameraInfo) -> dict[str, Any]:
    def m(a: NDArray[np.float64]) -> dict[str, Any]:
        a2 = np.atleast_2d(a)
        return {"rows": a2.shape[0], "cols": a2.shape[1], "data": [float(v) for v in a2.ravel()]}

    return {
        "image_width": int(info.width),
        "image_height": int(info.height),
        "camera_name": info.camera_name,
        "camera_matrix": m(info.K),
        "distortion_model": info.distortion_model,
        "distortion_coefficients": m(info.D.reshape(1, -1)),
        "rectification_matrix": m(info.R),
        "projection_matrix": m(info.P),
    }


def write_camera_info(path: str | Path, info: CameraInfo) -> None:
    """Write ``info`` as a ROS camera_info YAML file."""
    text = yaml.safe_dump(camera_info_to_dict(info), sort_keys=False, default_flow_style=None)
    Path(path).write_text(text, encoding="utf-8")


def rectify_maps(
    info: CameraInfo, new_K: NDArray[np.float64] | None = None, size: tuple[int, int] | None = None
) -> tuple[NDArray[Any], NDArray[Any]]:
    """cv2.remap maps from the raw image to the rectified one.

    ``new_K`` and ``size`` (width, height) choose the rectified pinhole
    camera; by default the file's P[:3, :3] and image size. Any ``new_K``
    shared by both cameras of a pair keeps the epipolar lines on rows.
    """
    k_new = info.P[:, :3] if new_K is None else np.asarray(new_K, dtype=np.float64)
    out_size = info.size if size is None else size
    if info.distortion_model == "equidistant":
        return cv2.fisheye.initUndistortRectifyMap(
            info.K, info.D, info.R, k_new, out_size, cv2.CV_16SC2
        )
    return cv2.initUndistortRectifyMap(info.K, info.D, info.R, k_new, out_size, cv2.CV_16SC2)
