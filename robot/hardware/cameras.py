"""Real cameras through OpenCV VideoCapture, rectified with camera_info files.

:class:`OpenCVCameras` implements :class:`robot.core.interfaces.CameraSource`:

- devices are a camera index ("0"), a device path (/dev/video2) or any
  path/URL VideoCapture opens (a video file, rtsp://...);
- the stereo head is one side-by-side device (the wide frame is split in
  halves) or two devices;
- one capture thread per device keeps only the newest frame and its
  ``time.monotonic()`` stamp; a device that stops delivering is released
  and reopened every ``cameras.opencv.reopen_interval`` seconds;
- stereo images are rectified with the camera_info files
  (``cameras.opencv.calibration_left/right``) by ``cv2.initUndistortRectifyMap``
  straight into the rig's configured pinhole camera (``rig.stereo.camera``),
  so the stack gets exactly the camera model config.yaml describes; the
  calibrated baseline must match ``rig.stereo.baseline_right``;
- the colour image is the left camera re-rectified to ``rig.colour`` (or a
  separate device, resized); the tray image comes from its own device;
- frames older than ``cameras.max_frame_age`` are stale: ``grab`` returns
  None and ``health`` says which device is late or missing.

A video file stands in for a live camera in tests: it is played at its
own frame rate, and when it ends (or its path vanishes) it behaves like an
unplugged device.
"""

from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from robot.core.camera import PinholeCamera
from robot.core.config import Config
from robot.core.errors import ConfigError, DeviceError
from robot.core.messages import DeviceHealth, SensorFrames
from robot.hardware.camera_info import CameraInfo, read_camera_info, rectify_maps


def parse_device(device: str) -> int | str:
    """A camera index (all digits) or a path/URL, as VideoCapture takes it."""
    d = device.strip()
    return int(d) if d.isdigit() else d


def _is_file_path(dev: int | str) -> bool:
    return isinstance(dev, str) and "://" not in dev


@dataclass(frozen=True)
class Frame:
    """The newest image of one device."""

    image: NDArray[np.uint8]
    """BGR image (H, W, 3) as captured."""
    t: float
    """time.monotonic() when it was read, s."""
    seq: int
    """Frame counter of the device (increases by one per frame)."""


class Capture:
    """One VideoCapture device with a thread that keeps its newest frame.

    ``key`` is the config key that named the device (for messages).
    Opening reads one frame synchronously, so a missing or silent device
    fails at once with a DeviceError naming the device and the key.
    """

    def __init__(
        self,
        device: str,
        key: str,
        reopen_interval: float,
        size: tuple[int, int] | None = None,
    ) -> None:
        self.device = device
        self.key = key
        self._dev = parse_device(device)
        self._reopen = reopen_interval
        self._size = size
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._newest: Frame | None = None
        self._seq = 0
        self._problem = ""
        self._cap = self._open()
        self._is_file = _is_file_path(self._dev) and os.path.isfile(str(self._dev))
        ok, img = self._cap.read()
        if not ok or img is None:
            self._cap.release()
            raise DeviceError(f"{key}: device {device!r} opened but delivers no frames")
        self._store(img)
        self._thread = threading.Thread(target=self._run, name=f"camera-{device}", daemon=True)
        self._thread.start()

    def _open(self) -> cv2.VideoCapture:
        if _is_file_path(self._dev) and not os.path.exists(str(self._dev)):
            raise DeviceError(f"{self.key}: camera device {self.device!r} not found")
        cap = cv2.VideoCapture(self._dev)
        if not cap.isOpened():
            cap.release()
            raise DeviceError(f"{self.key}: cannot open camera device {self.device!r}")
        if self._size is not None and not (
            _is_file_path(self._dev) and os.path.isfile(str(self._dev))
        ):
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self._size[0])
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self._size[1])
        return cap

    def _store(self, img: NDArray[np.uint8]) -> None:
        if img.ndim == 2:
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        with self._lock:
            self._seq += 1
            self._newest = Frame(img, time.monotonic(), self._seq)
            self._problem = ""

    def _run(self) -> None:
        cap: cv2.VideoCapture | None = self._cap
        fps = cap.get(cv2.CAP_PROP_FPS) if self._is_file else 0.0
        period = 1.0 / fps if fps and math.isfinite(fps) and fps > 0 else 0.0
        next_t = time.monotonic() + period
        while not self._stop.is_set():
            if cap is None:
                if self._stop.wait(self._reopen):
                    break
                try:
                    cap = self._open()
                    next_t = time.monotonic()
                except DeviceError as exc:
                    with self._lock:
                        self._problem = str(exc)
                continue
            if period:
                # A recording plays at its own frame rate, like a live camera.
                if self._stop.wait(max(0.0, next_t - time.monotonic())):
                    break
                next_t += period
            ok, img = cap.read()
            if ok and img is not None:
                self._store(img)
                continue
            cap.release()
            cap = None
            with self._lock:
                self._problem = (
                    f"{self.key}: camera {self.device!r} stopped delivering (unplugged?)"
                )
        if cap is not None:
            cap.release()

    def newest(self) -> Frame | None:
        with self._lock:
            return self._newest

    def problem(self) -> str:
        """Why the device is not delivering ('' while it is)."""
        with self._lock:
            return self._problem

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)


class OpenCVCameras:
    """The robot's cameras on OpenCV VideoCapture (see the module docstring)."""

    def __init__(self, config: Config) -> None:
        c = config.cameras.opencv
        self._max_age = config.cameras.max_frame_age
        self._skew = c.max_pair_skew
        self._reopen = c.reopen_interval
        rig = config.rig
        if rig.stereo.baseline_top > 0:
            raise ConfigError(
                "config.yaml",
                "rig.stereo.baseline_top",
                "OpenCV cameras deliver a two-camera head (no top camera): set it to 0",
            )
        if c.stereo_layout == "two_devices" and not c.right_device.strip():
            raise ConfigError(
                "config.yaml",
                "cameras.opencv.right_device",
                "needed when stereo_layout is two_devices",
            )
        left, right = read_camera_info(c.calibration_left), read_camera_info(c.calibration_right)
        if left.size != right.size:
            raise ConfigError(
                "config.yaml",
                "cameras.opencv.calibration_right",
                f"{c.calibration_right} is {right.width}x{right.height} but "
                f"{c.calibration_left} is {left.width}x{left.height}",
            )
        want_b = rig.stereo.baseline_right
        if abs(right.baseline - want_b) > c.baseline_tolerance * want_b:
            raise ConfigError(
                "config.yaml",
                "rig.stereo.baseline_right",
                f"{want_b} m but {c.calibration_right} gives a baseline of {right.baseline:.4f} m "
                f"(tolerance {c.baseline_tolerance:.0%}): set it to the calibrated value",
            )
        self._calib = (left, right)
        ref = PinholeCamera.from_config(rig.stereo.camera)
        self._ref = ref
        self._maps_left = rectify_maps(left, ref.K, (ref.width, ref.height))
        self._maps_right = rectify_maps(right, ref.K, (ref.width, ref.height))
        colour = PinholeCamera.from_config(rig.colour)
        tray = PinholeCamera.from_config(rig.tray)
        self._colour_size = (colour.width, colour.height)
        self._tray_size = (tray.width, tray.height)
        self._maps_colour = (
            rectify_maps(left, colour.K, self._colour_size) if not c.colour_device.strip() else None
        )

        self._side_by_side = c.stereo_layout == "side_by_side"
        self._captures: list[Capture] = []
        try:
            stereo_size = (2 * left.width, left.height) if self._side_by_side else left.size
            self._stereo = self._add(c.stereo_device, "cameras.opencv.stereo_device", stereo_size)
            self._check_size(self._stereo, stereo_size, c.calibration_left)
            self._right: Capture | None = None
            if not self._side_by_side:
                self._right = self._add(c.right_device, "cameras.opencv.right_device", right.size)
                self._check_size(self._right, right.size, c.calibration_right)
            self._colour = (
                self._add(c.colour_device, "cameras.opencv.colour_device", None)
                if c.colour_device.strip()
                else None
            )
            self._tray = (
                self._add(c.tray_device, "cameras.opencv.tray_device", None)
                if c.tray_device.strip()
                else None
            )
        except BaseException:
            self.close()
            raise
        self._last_seq = 0

    def _add(self, device: str, key: str, size: tuple[int, int] | None) -> Capture:
        cap = Capture(device, key, self._reopen, size)
        self._captures.append(cap)
        return cap

    def _check_size(self, cap: Capture, size: tuple[int, int], calib_file: str) -> None:
        f = cap.newest()
        assert f is not None
        h, w = f.image.shape[:2]
        if (w, h) != size:
            raise DeviceError(
                f"{cap.key}: device {cap.device!r} delivers {w}x{h} frames but {calib_file} "
                f"expects {size[0]}x{size[1]}" + (" (side by side)" if self._side_by_side else "")
            )

    @property
    def calibration(self) -> tuple[CameraInfo, CameraInfo]:
        """The left and right camera_info in use."""
        return self._calib

    # ------------------------------------------------------------------ interface

    def grab(self, t: float) -> SensorFrames | None:
        """Newest rectified set, or None when nothing new or the images are stale.

        ``t`` is the caller's time on the monotonic clock (as the hardware
        layer stamps frames).
        """
        left_f = self._stereo.newest()
        if left_f is None or left_f.seq == self._last_seq:
            return None
        if t - left_f.t > self._max_age:
            return None
        if self._side_by_side:
            half = left_f.image.shape[1] // 2
            left_bgr, right_bgr = left_f.image[:, :half], left_f.image[:, half:]
            stamp = left_f.t
        else:
            assert self._right is not None
            right_f = self._right.newest()
            if right_f is None or abs(right_f.t - left_f.t) > self._skew:
                return None
            if t - right_f.t > self._max_age:
                return None
            left_bgr, right_bgr = left_f.image, right_f.image
            stamp = min(left_f.t, right_f.t)
        self._last_seq = left_f.seq
        ref = cv2.remap(
            cv2.cvtColor(left_bgr, cv2.COLOR_BGR2GRAY), *self._maps_left, cv2.INTER_LINEAR
        )
        right = cv2.remap(
            cv2.cvtColor(right_bgr, cv2.COLOR_BGR2GRAY), *self._maps_right, cv2.INTER_LINEAR
        )
        colour, colour_t = self._colour_image(left_bgr, stamp)
        tray, tray_t = self._extra(self._tray, self._tray_size)
        return SensorFrames(
            t=stamp,
            ref=ref,
            right=right,
            top=None,
            colour=colour,
            tray=tray,
            colour_t=colour_t,
            tray_t=tray_t,
        )

    def _colour_image(
        self, left_bgr: NDArray[np.uint8], stamp: float
    ) -> tuple[NDArray[np.uint8] | None, float | None]:
        if self._maps_colour is not None:
            img = cv2.remap(left_bgr, *self._maps_colour, cv2.INTER_LINEAR)
            return cv2.cvtColor(img, cv2.COLOR_BGR2RGB), stamp
        return self._extra(self._colour, self._colour_size)

    @staticmethod
    def _extra(
        cap: Capture | None, size: tuple[int, int]
    ) -> tuple[NDArray[np.uint8] | None, float | None]:
        if cap is None:
            return None, None
        f = cap.newest()
        if f is None:
            return None, None
        img = f.image
        if (img.shape[1], img.shape[0]) != size:
            img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB), f.t

    def health(self) -> DeviceHealth:
        now = time.monotonic()
        problems = []
        for cap in self._captures:
            p = cap.problem()
            f = cap.newest()
            if p:
                problems.append(p)
            elif f is None or now - f.t > self._max_age:
                age = math.inf if f is None else now - f.t
                problems.append(
                    f"{cap.key}: camera {cap.device!r} stale (no frame for {age:.1f} s)"
                )
        if problems:
            return DeviceHealth(False, "; ".join(problems))
        return DeviceHealth(True, f"{len(self._captures)} camera device(s) delivering")

    def close(self) -> None:
        for cap in self._captures:
            cap.close()
        self._captures = []


def write_test_video(path: str, frames: list[NDArray[np.uint8]], fps: float = 20.0) -> None:
    """Write BGR frames as an MJPG AVI (stand-in camera for tests and demos)."""
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    if not writer.isOpened():
        raise DeviceError(f"cannot write video {path!r} (MJPG codec unavailable)")
    try:
        for f in frames:
            writer.write(f if f.ndim == 3 else cv2.cvtColor(f, cv2.COLOR_GRAY2BGR))
    finally:
        writer.release()
