"""``python launch.py bench calibration``: stereo calibration quality bars.

- Rendered chessboards (``robot/sim/chessboard.py``) from a known stereo
  camera: focal length error (bar 0.5%), baseline error (bar 1%) and RMS
  reprojection error (bar 0.5 px), for a clean and a harder (blurrier,
  noisier) set.
- The real EuRoC V1_01 camera pair (``../shared/data/euroc_v101``, skipped
  when absent): rectified with its own calibration (``sensor.yaml``), the
  row difference of SIFT matches between the two images (median and 95th
  percentile over every frame), against the unrectified images.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import cv2
import numpy as np

from robot.core.config import REPO_ROOT
from robot.hardware.bench_report import Figure, Section, run_sections
from robot.hardware.calibration import calibrate_stereo, euroc_camera_infos, rectified_row_errors
from robot.hardware.camera_info import rectify_maps
from robot.sim.chessboard import make_rig, render_chessboard_pairs

SHARED_DATA = Path(os.environ.get("ROBOT_SHARED_DATA", REPO_ROOT.parent / "shared" / "data"))


def add_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--pairs", type=int, default=20, help="rendered pairs (default 20)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def bench_rendered(pairs: int, seed: int, blur: float, noise: float, label: str) -> list[Figure]:
    f, baseline = 500.0, 0.12
    k = np.array([[f, 0.0, 319.5], [0.0, f, 239.5], [0.0, 0.0, 1.0]])
    rig = make_rig(k, (640, 480), baseline, right_rotation_deg=(0.5, -1.0, 0.3))
    views = render_chessboard_pairs(
        np.random.default_rng(seed), rig, pairs, blur_sigma=blur, noise_sigma=noise
    )
    c = calibrate_stereo([(v.left, v.right) for v in views])
    f_err = 100 * max(
        abs(c.K_left[0, 0] / f - 1),
        abs(c.K_left[1, 1] / f - 1),
        abs(c.K_right[0, 0] / f - 1),
        abs(c.K_right[1, 1] / f - 1),
    )
    b_err = 100 * abs(c.baseline / baseline - 1)
    return [
        Figure(f"{label}: pairs used", len(c.used), f"of {pairs}", "", None),
        Figure(f"{label}: focal error (worst of fx, fy)", f_err, "%", "< 0.5 %", f_err < 0.5),
        Figure(f"{label}: baseline error", b_err, "%", "< 1 %", b_err < 1.0),
        Figure(f"{label}: RMS stereo", c.rms, "px", "< 0.5 px", c.rms < 0.5),
    ]


def bench_euroc(root: Path) -> list[Figure]:
    left, right = euroc_camera_infos(root / "cam0" / "sensor.yaml", root / "cam1" / "sensor.yaml")
    ml, mr = rectify_maps(left), rectify_maps(right)
    rect, raw = [], []
    for p in sorted((root / "cam0" / "data").glob("*.png")):
        a = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        b = cv2.imread(str(root / "cam1" / "data" / p.name), cv2.IMREAD_GRAYSCALE)
        if a is None or b is None:
            continue
        rect.append(
            rectified_row_errors(
                cv2.remap(a, *ml, cv2.INTER_LINEAR), cv2.remap(b, *mr, cv2.INTER_LINEAR)
            )
        )
        raw.append(rectified_row_errors(a, b))
    r, q = np.concatenate(rect), np.concatenate(raw)
    return [
        Figure("EuRoC frames", len(rect), "pairs", "", None),
        Figure("EuRoC calibrated baseline", right.baseline * 1000, "mm", "", None),
        Figure("EuRoC SIFT matches (rectified)", len(r), "matches", "", None),
        Figure(
            "EuRoC row error median (rectified)",
            float(np.median(r)),
            "px",
            "< 0.5 px",
            float(np.median(r)) < 0.5,
        ),
        Figure(
            "EuRoC row error p95 (rectified)",
            float(np.percentile(r, 95)),
            "px",
            "< 1.5 px",
            float(np.percentile(r, 95)) < 1.5,
        ),
        Figure("EuRoC row error median (raw)", float(np.median(q)), "px", "", None),
    ]


def run(args: argparse.Namespace) -> int:
    sections: list[Section] = [
        ("rendered, clean", lambda: bench_rendered(args.pairs, args.seed, 0.6, 2.0, "clean")),
        ("rendered, hard", lambda: bench_rendered(args.pairs, args.seed + 1, 1.2, 5.0, "hard")),
    ]
    euroc = SHARED_DATA / "euroc_v101"
    if euroc.is_dir():
        sections.append(("EuRoC V1_01", lambda: bench_euroc(euroc)))
    elif not args.json:
        print(f"(EuRoC data not found at {euroc}: skipped)")
    return run_sections(sections, as_json=args.json, unit_width=10, bar_width=12)
