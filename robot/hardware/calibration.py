"""Stereo camera calibration from chessboard image pairs (OpenCV).

:func:`calibrate_stereo` finds the board in every pair
(``findChessboardCorners`` + ``cornerSubPix``), rejects unusable pairs with
a reason (size mismatch, no board, blurry board, outlier reprojection
error), calibrates each camera (``calibrateCamera``), then the pair
(``stereoCalibrate`` with the intrinsics fixed) and rectifies it
(``stereoRectify``). The result writes the two ROS camera_info YAML files
that :mod:`robot.hardware.cameras` reads.

The command line (``python launch.py calibrate``) is
:func:`add_calibrate_args` / :func:`run_calibrate`:

- ``--images DIR`` holds the pairs, matched by name:
  ``left<ID>.<ext>`` with ``right<ID>.<ext>`` (e.g. ``left_001.png`` and
  ``right_001.png``), or ``left/<NAME>`` with ``right/<NAME>``; with
  ``--side-by-side`` every image in DIR is one wide frame, left half = left
  camera (the layout of a side-by-side USB stereo camera).
- ``--out calib.yaml`` writes ``calib_left.yaml`` and ``calib_right.yaml``
  (camera_info, for ``cameras.opencv.calibration_left/right``) and
  ``calib.yaml`` itself: a summary with the RMS errors, the extrinsics
  (R, T, baseline) and the used and rejected images with reasons.

Also here: reading EuRoC ``sensor.yaml`` calibrations and the row-error
check of a rectified pair with SIFT matches.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from robot.core.errors import CalibrationError
from robot.hardware.camera_info import CameraInfo, write_camera_info

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")

_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
_CALIB_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 200, 1e-9)


@dataclass(frozen=True)
class RejectedPair:
    """A pair left out of the calibration, and why."""

    name: str
    reason: str


@dataclass(frozen=True)
class StereoCalibration:
    """Intrinsics, extrinsics and rectification of a stereo pair."""

    width: int
    height: int
    K_left: NDArray[np.float64]
    """Left intrinsics (3, 3), pixels."""
    D_left: NDArray[np.float64]
    """Left distortion (5,), plumb_bob (k1, k2, p1, p2, k3)."""
    K_right: NDArray[np.float64]
    D_right: NDArray[np.float64]
    R: NDArray[np.float64]
    """Rotation (3, 3) of the right camera: x_right = R @ x_left + T."""
    T: NDArray[np.float64]
    """Translation (3,) of the right camera, m."""
    R_left: NDArray[np.float64]
    """Rectification rotations (3, 3) from stereoRectify."""
    R_right: NDArray[np.float64]
    P_left: NDArray[np.float64]
    """Rectified projections (3, 4); P_right[0, 3] = -fx' * baseline."""
    P_right: NDArray[np.float64]
    rms: float
    """Stereo RMS reprojection error, pixels."""
    rms_left: float
    """Left camera RMS reprojection error, pixels."""
    rms_right: float
    used: tuple[str, ...]
    """Names of the pairs used."""
    rejected: tuple[RejectedPair, ...]

    @property
    def baseline(self) -> float:
        """Distance between the camera centres, m."""
        return float(np.linalg.norm(self.T))

    def camera_infos(self) -> tuple[CameraInfo, CameraInfo]:
        """ROS camera_info of the left and right camera."""

        def info(name: str, k: Any, d: Any, r: Any, p: Any) -> CameraInfo:
            return CameraInfo(self.width, self.height, name, k, d, "plumb_bob", r, p)

        return (
            info("left", self.K_left, self.D_left, self.R_left, self.P_left),
            info("right", self.K_right, self.D_right, self.R_right, self.P_right),
        )

    def summary(self) -> dict[str, Any]:
        """Plain data for the summary YAML / JSON."""
        return {
            "image_width": self.width,
            "image_height": self.height,
            "rms_stereo_px": round(self.rms, 4),
            "rms_left_px": round(self.rms_left, 4),
            "rms_right_px": round(self.rms_right, 4),
            "baseline_m": round(self.baseline, 6),
            "R": [float(v) for v in self.R.ravel()],
            "T": [float(v) for v in self.T.ravel()],
            "fx_left": float(self.K_left[0, 0]),
            "fy_left": float(self.K_left[1, 1]),
            "fx_right": float(self.K_right[0, 0]),
            "fy_right": float(self.K_right[1, 1]),
            "used": list(self.used),
            "rejected": [{"name": r.name, "reason": r.reason} for r in self.rejected],
        }


def to_grey(img: NDArray[np.uint8]) -> NDArray[np.uint8]:
    if img.ndim == 2:
        return img
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY)
    raise ValueError(f"expected a grey or BGR image, got shape {img.shape}")


def find_board(grey: NDArray[np.uint8], board: tuple[int, int]) -> NDArray[np.float32] | None:
    """Sub-pixel inner corners (N, 1, 2) of the board, or None when not found."""
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(grey, board, flags=flags)
    if not found:
        return None
    # The window stays inside one square: half the smallest corner spacing.
    c = corners.reshape(board[1], board[0], 2)
    spacing = min(
        float(np.min(np.linalg.norm(np.diff(c, axis=1), axis=-1))),
        float(np.min(np.linalg.norm(np.diff(c, axis=0), axis=-1))),
    )
    win = int(max(2, min(11, spacing * 0.4)))
    return cv2.cornerSubPix(grey, corners, (win, win), (-1, -1), _SUBPIX_CRITERIA)


def board_sharpness(grey: NDArray[np.uint8], board: tuple[int, int], corners: Any) -> float:
    """Mean width of the board's black/white edges, pixels (about 2 when sharp)."""
    result = cv2.estimateChessboardSharpness(grey, board, corners)
    return float(result[0][0])


def _object_points(board: tuple[int, int], square: float) -> NDArray[np.float32]:
    cols, rows = board
    obj = np.zeros((rows * cols, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    return obj


def calibrate_stereo(
    pairs: Sequence[tuple[NDArray[np.uint8], NDArray[np.uint8]]],
    board: tuple[int, int] = (9, 6),
    square: float = 0.025,
    *,
    names: Sequence[str] | None = None,
    max_edge_width: float = 5.0,
    min_pairs: int = 5,
    outlier_factor: float = 3.0,
    fix_k3: bool = True,
) -> StereoCalibration:
    """Stereo calibration from chessboard pairs (see the module docstring).

    ``board`` is the count of inner corners (columns, rows), ``square`` the
    square size in metres. Pairs whose board edges are wider than
    ``max_edge_width`` px (blurry) are rejected, as are pairs whose per-view
    reprojection error exceeds ``outlier_factor`` times the median (and
    0.5 px). ``fix_k3`` keeps k3 = 0 (enough for most webcams; free it for
    wide-angle lenses). Raises CalibrationError with every rejection reason
    when fewer than ``min_pairs`` pairs are usable.
    """
    if len(board) != 2 or min(board) < 2:
        raise CalibrationError(
            "calibrate", "board", f"need at least 2x2 inner corners, got {board}"
        )
    if not square > 0:
        raise CalibrationError("calibrate", "square", f"must be > 0 m, got {square}")
    if names is None:
        names = [f"pair {i}" for i in range(len(pairs))]
    if len(names) != len(pairs):
        raise ValueError("calibrate_stereo: names and pairs differ in length")

    rejected: list[RejectedPair] = []
    kept: list[tuple[str, Any, Any]] = []
    size: tuple[int, int] | None = None
    bw, bh = board
    for name, (left_img, right_img) in zip(names, pairs, strict=True):
        left, right = to_grey(np.asarray(left_img)), to_grey(np.asarray(right_img))
        if left.shape != right.shape:
            rejected.append(
                RejectedPair(
                    name,
                    f"left {left.shape[1]}x{left.shape[0]} and right "
                    f"{right.shape[1]}x{right.shape[0]} sizes differ",
                )
            )
            continue
        this = (left.shape[1], left.shape[0])
        if size is None:
            size = this
        elif this != size:
            rejected.append(
                RejectedPair(
                    name,
                    f"size {this[0]}x{this[1]} differs from the first pair's {size[0]}x{size[1]}",
                )
            )
            continue
        cl = find_board(left, board)
        cr = find_board(right, board) if cl is not None else None
        if cl is None or cr is None:
            side = "left" if cl is None else "right"
            rejected.append(
                RejectedPair(name, f"no {bw}x{bh} chessboard found in the {side} image")
            )
            continue
        widths = (board_sharpness(left, board, cl), board_sharpness(right, board, cr))
        if max(widths) > max_edge_width:
            rejected.append(
                RejectedPair(
                    name, f"blurry: board edges {max(widths):.1f} px wide (limit {max_edge_width})"
                )
            )
            continue
        kept.append((name, cl, cr))
    if size is None or len(kept) < min_pairs:
        reasons = "; ".join(f"{r.name}: {r.reason}" for r in rejected) or "no images"
        raise CalibrationError(
            "calibrate", "images", f"{len(kept)} usable pairs, need {min_pairs} ({reasons})"
        )

    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    obj = _object_points(board, square)
    for _ in range(2):
        objs = [obj] * len(kept)
        rms_l, k_l, d_l, _, _, _, _, err_l = cv2.calibrateCameraExtended(
            objs, [c[1] for c in kept], size, None, None, flags=flags, criteria=_CALIB_CRITERIA
        )
        rms_r, k_r, d_r, _, _, _, _, err_r = cv2.calibrateCameraExtended(
            objs, [c[2] for c in kept], size, None, None, flags=flags, criteria=_CALIB_CRITERIA
        )
        per_view = np.maximum(err_l.ravel(), err_r.ravel())
        limit = max(outlier_factor * float(np.median(per_view)), 0.5)
        bad = [i for i, e in enumerate(per_view) if e > limit]
        if not bad or len(kept) - len(bad) < min_pairs:
            break
        for i in reversed(bad):
            rejected.append(
                RejectedPair(
                    kept[i][0],
                    f"reprojection error {per_view[i]:.2f} px > {limit:.2f} px (outlier)",
                )
            )
            del kept[i]

    objs = [obj] * len(kept)
    rms, k_l, d_l, k_r, d_r, r, t, _, _ = cv2.stereoCalibrate(
        objs,
        [c[1] for c in kept],
        [c[2] for c in kept],
        k_l,
        d_l,
        k_r,
        d_r,
        size,
        flags=cv2.CALIB_FIX_INTRINSIC,
        criteria=_CALIB_CRITERIA,
    )
    r1, r2, p1, p2, _, _, _ = cv2.stereoRectify(
        k_l, d_l, k_r, d_r, size, r, t, flags=cv2.CALIB_ZERO_DISPARITY, alpha=0
    )
    return StereoCalibration(
        width=size[0],
        height=size[1],
        K_left=k_l,
        D_left=d_l.reshape(-1),
        K_right=k_r,
        D_right=d_r.reshape(-1),
        R=r,
        T=t.reshape(-1),
        R_left=r1,
        R_right=r2,
        P_left=p1,
        P_right=p2,
        rms=float(rms),
        rms_left=float(rms_l),
        rms_right=float(rms_r),
        used=tuple(c[0] for c in kept),
        rejected=tuple(rejected),
    )


# --------------------------------------------------------------------------- files


def find_image_pairs(
    folder: str | Path, side_by_side: bool = False
) -> list[tuple[str, Path, Path | None]]:
    """(name, left path, right path) of the pairs in ``folder`` (see module docstring).

    With ``side_by_side`` the right path is None: the left path holds both halves.
    """
    root = Path(folder)
    if not root.is_dir():
        raise CalibrationError(root, "", "not a folder of calibration images")

    def images(d: Path) -> list[Path]:
        return sorted(
            p for p in d.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS
        )

    if side_by_side:
        return [(p.name, p, None) for p in images(root)]
    out: list[tuple[str, Path, Path | None]] = []
    if (root / "left").is_dir() and (root / "right").is_dir():
        rights = {p.name: p for p in images(root / "right")}
        for p in images(root / "left"):
            if p.name in rights:
                out.append((p.name, p, rights[p.name]))
        return out
    pat = re.compile(r"^(left|right)(.*)$", re.IGNORECASE)
    lefts: dict[str, Path] = {}
    rights2: dict[str, Path] = {}
    for p in images(root):
        m = pat.match(p.name)
        if m:
            (lefts if m.group(1).lower() == "left" else rights2)[m.group(2).lower()] = p
    for key in sorted(lefts):
        if key in rights2:
            out.append((key.lstrip("_-.").rsplit(".", 1)[0] or key, lefts[key], rights2[key]))
    return out


def load_pairs(
    items: Sequence[tuple[str, Path, Path | None]],
) -> tuple[list[tuple[NDArray[np.uint8], NDArray[np.uint8]]], list[str], list[RejectedPair]]:
    """Read the images; unreadable ones become rejections."""
    pairs, names, rejected = [], [], []
    for name, lp, rp in items:
        left = cv2.imread(str(lp), cv2.IMREAD_GRAYSCALE)
        if left is None:
            rejected.append(RejectedPair(name, f"cannot read {lp}"))
            continue
        if rp is None:
            if left.shape[1] % 2:
                rejected.append(RejectedPair(name, f"odd width {left.shape[1]}: not side by side"))
                continue
            half = left.shape[1] // 2
            pairs.append((left[:, :half].copy(), left[:, half:].copy()))
        else:
            right = cv2.imread(str(rp), cv2.IMREAD_GRAYSCALE)
            if right is None:
                rejected.append(RejectedPair(name, f"cannot read {rp}"))
                continue
            pairs.append((left, right))
        names.append(name)
    return pairs, names, rejected


def output_paths(out: str | Path) -> tuple[Path, Path, Path]:
    """(summary, left camera_info, right camera_info) for ``--out``."""
    p = Path(out)
    stem = p.with_suffix("") if p.suffix.lower() in (".yaml", ".yml") else p
    summary = p if p.suffix.lower() in (".yaml", ".yml") else p.with_suffix(".yaml")
    return summary, Path(f"{stem}_left.yaml"), Path(f"{stem}_right.yaml")


def write_calibration(calib: StereoCalibration, out: str | Path) -> tuple[Path, Path, Path]:
    """Write the summary and the two camera_info files; return their paths."""
    summary, left, right = output_paths(out)
    summary.parent.mkdir(parents=True, exist_ok=True)
    info_l, info_r = calib.camera_infos()
    write_camera_info(left, info_l)
    write_camera_info(right, info_r)
    data = calib.summary()
    data["camera_info_left"] = left.name
    data["camera_info_right"] = right.name
    summary.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None), "utf-8")
    return summary, left, right


def _board_arg(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(
            f"expected COLSxROWS of inner corners, e.g. 9x6, got {text!r}"
        )
    return int(m.group(1)), int(m.group(2))


def add_calibrate_args(parser: argparse.ArgumentParser) -> None:
    """Options of ``python launch.py calibrate``."""
    parser.add_argument(
        "--images",
        required=True,
        metavar="DIR",
        help="folder of pairs: leftNN.png + rightNN.png, or left/ and right/ "
        "subfolders with the same file names",
    )
    parser.add_argument(
        "--board",
        type=_board_arg,
        default=(9, 6),
        metavar="COLSxROWS",
        help="inner corners of the chessboard (default 9x6)",
    )
    parser.add_argument(
        "--square",
        type=float,
        default=0.025,
        metavar="M",
        help="square size, metres (default 0.025)",
    )
    parser.add_argument(
        "--out",
        default="calib/calib.yaml",
        metavar="FILE.yaml",
        help="summary file; FILE_left.yaml and FILE_right.yaml (camera_info) are written beside it",
    )
    parser.add_argument(
        "--side-by-side",
        action="store_true",
        help="each image is one wide frame: left half | right half",
    )
    parser.add_argument(
        "--max-edge-width",
        type=float,
        default=5.0,
        metavar="PX",
        help="reject blurrier boards (mean edge width, px; default 5)",
    )
    parser.add_argument("--k3", action="store_true", help="also estimate k3 (wide-angle lenses)")


def run_calibrate(args: argparse.Namespace) -> int:
    """Calibrate from ``args.images`` and write the files; exit code."""
    try:
        items = find_image_pairs(args.images, side_by_side=args.side_by_side)
        pairs, names, unreadable = load_pairs(items)
        if not items:
            raise CalibrationError(args.images, "", "no image pairs found (see --help for naming)")
        calib = calibrate_stereo(
            pairs,
            tuple(args.board),
            args.square,
            names=names,
            max_edge_width=args.max_edge_width,
            fix_k3=not args.k3,
        )
    except CalibrationError as exc:
        print(f"calibration failed: {exc}", file=sys.stderr)
        return 2
    calib = StereoCalibration(**{**calib.__dict__, "rejected": tuple(unreadable) + calib.rejected})
    summary, left, right = write_calibration(calib, args.out)
    for r in calib.rejected:
        print(f"rejected {r.name}: {r.reason}")
    print(f"used {len(calib.used)} of {len(items)} pairs")
    print(
        f"RMS reprojection error: stereo {calib.rms:.3f} px, left {calib.rms_left:.3f} px, "
        f"right {calib.rms_right:.3f} px"
    )
    k = calib.K_left
    print(
        f"left fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} cy {k[1, 2]:.2f}; "
        f"baseline {calib.baseline * 1000:.2f} mm"
    )
    print(f"wrote {summary}, {left}, {right}")
    print(
        "set in config.yaml: cameras.opencv.calibration_left: "
        f"{left}  cameras.opencv.calibration_right: {right}  "
        f"rig.stereo.baseline_right: {calib.baseline:.4f}"
    )
    return 0


# --------------------------------------------------------------------------- EuRoC and checks


@dataclass(frozen=True)
class EurocCamera:
    """One camera of an EuRoC ``sensor.yaml``."""

    K: NDArray[np.float64]
    D: NDArray[np.float64]
    """radial-tangential (k1, k2, p1, p2)."""
    width: int
    height: int
    T_BS: NDArray[np.float64]
    """4x4 camera-to-body transform."""


def read_euroc_sensor(path: str | Path) -> EurocCamera:
    """Read an EuRoC camera ``sensor.yaml`` (it starts with an OpenCV %YAML:1.0 line)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
        data = yaml.safe_load(re.sub(r"^%YAML:1\.0\s*\n", "", text))
        fu, fv, cu, cv = (float(v) for v in data["intrinsics"])
        d = np.asarray(data["distortion_coefficients"], dtype=np.float64)
        w, h = (int(v) for v in data["resolution"])
        t = np.asarray(data["T_BS"]["data"], dtype=np.float64).reshape(4, 4)
    except OSError as exc:
        raise CalibrationError(p, "", f"cannot read: {exc.strerror or exc}") from None
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise CalibrationError(p, "", f"not an EuRoC camera sensor.yaml: {exc}") from None
    if data.get("distortion_model") != "radial-tangential" or d.shape != (4,):
        raise CalibrationError(p, "distortion_model", "expected radial-tangential with 4 numbers")
    k = np.array([[fu, 0.0, cu], [0.0, fv, cv], [0.0, 0.0, 1.0]])
    return EurocCamera(k, d, w, h, t)


def stereo_camera_infos(
    k1: NDArray[np.float64],
    d1: NDArray[np.float64],
    k2: NDArray[np.float64],
    d2: NDArray[np.float64],
    size: tuple[int, int],
    r: NDArray[np.float64],
    t: NDArray[np.float64],
) -> tuple[CameraInfo, CameraInfo]:
    """Rectified camera_info pair from intrinsics and extrinsics (x2 = r @ x1 + t)."""
    r1, r2, p1, p2, _, _, _ = cv2.stereoRectify(
        k1, d1, k2, d2, size, r, t.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY, alpha=0
    )
    w, h = size
    return (
        CameraInfo(w, h, "left", k1, np.asarray(d1, float), "plumb_bob", r1, p1),
        CameraInfo(w, h, "right", k2, np.asarray(d2, float), "plumb_bob", r2, p2),
    )


def euroc_camera_infos(
    cam0_yaml: str | Path, cam1_yaml: str | Path
) -> tuple[CameraInfo, CameraInfo]:
    """Rectified camera_info of EuRoC cam0 (left) and cam1 (right) from their T_BS."""
    c0, c1 = read_euroc_sensor(cam0_yaml), read_euroc_sensor(cam1_yaml)
    # x_body = T_BS x_cam, so x_cam1 = inv(T_B1) T_B0 x_cam0.
    t_10 = np.linalg.inv(c1.T_BS) @ c0.T_BS
    return stereo_camera_infos(
        c0.K, c0.D, c1.K, c1.D, (c0.width, c0.height), t_10[:3, :3], t_10[:3, 3]
    )


def rectified_row_errors(
    left: NDArray[np.uint8], right: NDArray[np.uint8], ratio: float = 0.7
) -> NDArray[np.float64]:
    """|row difference| (N,) of SIFT matches between two rectified images, pixels.

    Matches pass Lowe's ratio test and a symmetric (cross-check) test, with
    no epipolar constraint, so the residual rows measure the rectification.
    """
    sift = cv2.SIFT_create()
    kl, dl = sift.detectAndCompute(left, None)
    kr, dr = sift.detectAndCompute(right, None)
    if dl is None or dr is None or len(kl) < 2 or len(kr) < 2:
        return np.zeros(0)
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    fwd = matcher.knnMatch(dl, dr, k=2)
    back = {m.queryIdx: m.trainIdx for m in matcher.match(dr, dl)}
    rows = []
    for pair in fwd:
        if len(pair) < 2:
            continue
        m, n = pair
        if m.distance < ratio * n.distance and back.get(m.trainIdx) == m.queryIdx:
            rows.append(abs(kl[m.queryIdx].pt[1] - kr[m.trainIdx].pt[1]))
    return np.asarray(rows, dtype=np.float64)
