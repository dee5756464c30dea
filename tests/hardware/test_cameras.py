"""OpenCV cameras on video files standing in for devices."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from robot.core.config import Config, load_config
from robot.core.errors import ConfigError, DeviceError
from robot.core.interfaces import CameraSource
from robot.hardware.camera_info import CameraInfo, write_camera_info
from robot.hardware.cameras import OpenCVCameras, parse_device, write_test_video
from tests.hardware.conftest import wait_until

W, H = 320, 240
F_RAW = 200.0
BASELINE = 0.12
DOT_LEFT = (200.0, 150.0)
DOT_RIGHT = (180.0, 150.0)


def _calib(tmp_path: Path, baseline: float = BASELINE, width: int = W) -> tuple[Path, Path]:
    k = np.array([[F_RAW, 0.0, (width - 1) / 2], [0.0, F_RAW, (H - 1) / 2], [0.0, 0.0, 1.0]])
    p_l = np.hstack([k, np.zeros((3, 1))])
    p_r = p_l.copy()
    p_r[0, 3] = -F_RAW * baseline
    left, right = tmp_path / "left.yaml", tmp_path / "right.yaml"
    write_camera_info(
        left, CameraInfo(width, H, "left", k, np.zeros(5), "plumb_bob", np.eye(3), p_l)
    )
    write_camera_info(
        right, CameraInfo(width, H, "right", k, np.zeros(5), "plumb_bob", np.eye(3), p_r)
    )
    return left, right


def _dot_image(uv: tuple[float, float], w: int = W) -> np.ndarray:
    yy, xx = np.mgrid[0:H, 0:w]
    img = 30 + 200 * np.exp(-((xx - uv[0]) ** 2 + (yy - uv[1]) ** 2) / (2 * 3.0**2))
    return cv2.cvtColor(img.astype(np.uint8), cv2.COLOR_GRAY2BGR)


def _centroid(img: np.ndarray) -> tuple[float, float]:
    g = img.astype(np.float64) - np.median(img)
    g[g < 40] = 0
    yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    return float((g * xx).sum() / g.sum()), float((g * yy).sum() / g.sum())


def _config(tmp_path: Path, **over: object) -> Config:
    left, right = _calib(tmp_path)
    base = {
        "cameras.kind": "opencv",
        "cameras.opencv.calibration_left": str(left),
        "cameras.opencv.calibration_right": str(right),
        "rig.stereo.baseline_top": 0.0,
        "cameras.opencv.reopen_interval": 0.1,
    }
    base.update(over)
    return load_config(overrides=base)


def _sbs_video(path: Path, frames: int = 10, fps: float = 20.0) -> Path:
    frame = np.hstack([_dot_image(DOT_LEFT), _dot_image(DOT_RIGHT)])
    write_test_video(str(path), [frame] * frames, fps)
    return path


def _grab(cams: OpenCVCameras, timeout: float = 5.0):  # noqa: ANN202
    got = []
    wait_until(lambda: got.append(cams.grab(time.monotonic())) or got[-1] is not None, timeout)
    return got[-1]


def test_parse_device() -> None:
    assert parse_device("0") == 0 and parse_device(" 2 ") == 2
    assert parse_device("/dev/video1") == "/dev/video1"


def test_side_by_side_rectified_into_the_rig_camera(tmp_path: Path) -> None:
    video = _sbs_video(tmp_path / "stereo.avi")
    cfg = _config(tmp_path, **{"cameras.opencv.stereo_device": str(video)})
    cams = OpenCVCameras(cfg)
    try:
        assert isinstance(cams, CameraSource)
        f = _grab(cams)
        assert f is not None
        k = cfg.rig.stereo.camera
        assert f.ref.shape == (k.height, k.width) and f.ref.dtype == np.uint8
        assert f.right.shape == f.ref.shape and f.top is None
        assert f.colour is not None and f.colour.shape == (
            cfg.rig.colour.height,
            cfg.rig.colour.width,
            3,
        )
        assert f.tray is None
        # Known answer: raw pixel -> ray -> the rig's pinhole camera (fx 160, cy 60).
        for img, (u, v) in ((f.ref, DOT_LEFT), (f.right, DOT_RIGHT)):
            cu, cv_ = _centroid(img)
            assert cu == pytest.approx(k.fx * (u - (W - 1) / 2) / F_RAW + k.cx, abs=0.5)
            assert cv_ == pytest.approx(k.fy * (v - (H - 1) / 2) / F_RAW + k.cy, abs=0.5)
        assert cams.health().ok
        again = cams.grab(time.monotonic())  # only a newer frame, never the same one twice
        assert again is None or again.t > f.t
    finally:
        cams.close()


def test_two_devices(tmp_path: Path) -> None:
    write_test_video(str(tmp_path / "l.avi"), [_dot_image(DOT_LEFT)] * 10)
    write_test_video(str(tmp_path / "r.avi"), [_dot_image(DOT_RIGHT)] * 10)
    cfg = _config(
        tmp_path,
        **{
            "cameras.opencv.stereo_layout": "two_devices",
            "cameras.opencv.stereo_device": str(tmp_path / "l.avi"),
            "cameras.opencv.right_device": str(tmp_path / "r.avi"),
            "cameras.opencv.max_pair_skew": 0.2,
            "cameras.opencv.tray_device": str(tmp_path / "r.avi"),
        },
    )
    cams = OpenCVCameras(cfg)
    try:
        f = _grab(cams)
        assert f is not None and f.tray is not None
        assert f.tray.shape == (cfg.rig.tray.height, cfg.rig.tray.width, 3)
        assert _centroid(f.ref)[0] > _centroid(f.right)[0]  # positive disparity
    finally:
        cams.close()


def test_vanished_device_is_reported_and_frames_go_stale(tmp_path: Path) -> None:
    video = _sbs_video(tmp_path / "stereo.avi", frames=4)
    cfg = _config(tmp_path, **{"cameras.opencv.stereo_device": str(video)})
    cams = OpenCVCameras(cfg)
    try:
        video.unlink()  # the device path vanishes; playback ends soon after
        assert wait_until(lambda: not cams.health().ok, timeout=5.0)
        msg = cams.health().message
        assert "cameras.opencv.stereo_device" in msg and "stereo.avi" in msg
        time.sleep(cfg.cameras.max_frame_age + 0.1)
        assert cams.grab(time.monotonic()) is None  # stale frames are not delivered
        assert "not found" in cams.health().message
        # Plugged back in: the device is reopened and delivers again.
        _sbs_video(video, frames=40)
        assert wait_until(lambda: cams.health().ok, timeout=5.0)
        assert _grab(cams) is not None
    finally:
        cams.close()


def test_missing_device_names_device_and_key(tmp_path: Path) -> None:
    cfg = _config(tmp_path, **{"cameras.opencv.stereo_device": str(tmp_path / "cam.avi")})
    with pytest.raises(DeviceError, match=r"cameras\.opencv\.stereo_device.*cam\.avi"):
        OpenCVCameras(cfg)


def test_frame_size_must_match_the_calibration(tmp_path: Path) -> None:
    frame = np.hstack([_dot_image(DOT_LEFT, 300), _dot_image(DOT_RIGHT, 300)])
    write_test_video(str(tmp_path / "v.avi"), [frame] * 5)
    cfg = _config(tmp_path, **{"cameras.opencv.stereo_device": str(tmp_path / "v.avi")})
    with pytest.raises(DeviceError, match="600x240"):
        OpenCVCameras(cfg)


def test_config_mismatches_are_clear(tmp_path: Path) -> None:
    video = _sbs_video(tmp_path / "stereo.avi")
    dev = {"cameras.opencv.stereo_device": str(video)}
    with pytest.raises(ConfigError, match=r"rig\.stereo\.baseline_top"):
        OpenCVCameras(_config(tmp_path, **dev, **{"rig.stereo.baseline_top": 0.12}))
    with pytest.raises(ConfigError, match=r"rig\.stereo\.baseline_right.*0\.1200"):
        OpenCVCameras(_config(tmp_path, **dev, **{"rig.stereo.baseline_right": 0.2}))
    with pytest.raises(ConfigError, match=r"cameras\.opencv\.right_device"):
        OpenCVCameras(_config(tmp_path, **dev, **{"cameras.opencv.stereo_layout": "two_devices"}))
