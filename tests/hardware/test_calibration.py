"""Stereo calibration on rendered chessboards and the real EuRoC camera pair."""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import pytest

from robot.core.errors import CalibrationError
from robot.hardware.calibration import (
    add_calibrate_args,
    calibrate_stereo,
    euroc_camera_infos,
    find_image_pairs,
    output_paths,
    read_euroc_sensor,
    rectified_row_errors,
    run_calibrate,
)
from robot.hardware.camera_info import read_camera_info, rectify_maps
from robot.sim.chessboard import ChessboardPair, make_rig, render_chessboard_pairs

F = 500.0
BASELINE = 0.12
K = np.array([[F, 0.0, 319.5], [0.0, F, 239.5], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def rendered() -> list[ChessboardPair]:
    rig = make_rig(K, (640, 480), BASELINE, right_rotation_deg=(0.5, -1.0, 0.3))
    return render_chessboard_pairs(np.random.default_rng(42), rig, 14)


def test_quality_bars_on_rendered_boards(rendered: list[ChessboardPair]) -> None:
    calib = calibrate_stereo([(p.left, p.right) for p in rendered], (9, 6), 0.025)
    assert calib.rejected == () and len(calib.used) == 14
    for k in (calib.K_left, calib.K_right):
        assert k[0, 0] == pytest.approx(F, rel=0.005) and k[1, 1] == pytest.approx(F, rel=0.005)
    assert calib.baseline == pytest.approx(BASELINE, rel=0.01)
    assert calib.rms < 0.5 and calib.rms_left < 0.5 and calib.rms_right < 0.5
    # Rectified: the right camera sits on the rectified +x axis, P[0,3] = -f' B.
    left, right = calib.camera_infos()
    assert right.baseline == pytest.approx(BASELINE, rel=0.01) and left.baseline == 0.0


def test_rectified_rendered_pair_has_rows_aligned(rendered: list[ChessboardPair]) -> None:
    calib = calibrate_stereo([(p.left, p.right) for p in rendered])
    left, right = calib.camera_infos()
    p = rendered[0]
    rl = cv2.remap(p.left, *rectify_maps(left), cv2.INTER_LINEAR)
    rr = cv2.remap(p.right, *rectify_maps(right), cv2.INTER_LINEAR)
    ok_l, cl = cv2.findChessboardCorners(rl, (9, 6))
    ok_r, cr = cv2.findChessboardCorners(rr, (9, 6))
    assert ok_l and ok_r
    rows_l, rows_r = cl.reshape(-1, 2)[:, 1], cr.reshape(-1, 2)[:, 1]
    assert np.median(np.abs(rows_l - rows_r)) < 0.5


def test_unusable_pairs_are_rejected_with_reasons(rendered: list[ChessboardPair]) -> None:
    pairs = [(p.left, p.right) for p in rendered[:8]]
    blank = np.full_like(rendered[0].left, 128)
    blurry = (
        cv2.GaussianBlur(rendered[0].left, (0, 0), 3),
        cv2.GaussianBlur(rendered[0].right, (0, 0), 3),
    )
    small = (rendered[1].left[:400, :600].copy(), rendered[1].right[:400, :600].copy())
    mixed = (rendered[2].left, rendered[2].right[:, :600].copy())
    pairs += [(blank, rendered[0].right), blurry, small, mixed]
    names = [f"ok{i}" for i in range(8)] + ["blank", "blurry", "small", "mixed"]
    calib = calibrate_stereo(pairs, names=names)
    reasons = {r.name: r.reason for r in calib.rejected}
    assert set(reasons) >= {"blank", "small", "mixed"}
    assert "no 9x6 chessboard" in reasons["blank"] and "left image" in reasons["blank"]
    assert "differs from the first" in reasons["small"]
    assert "sizes differ" in reasons["mixed"]
    assert reasons["blurry"].startswith("blurry: board edges")
    assert calib.rms < 0.5


def test_too_few_pairs_is_an_error_listing_reasons(rendered: list[ChessboardPair]) -> None:
    blank = np.zeros_like(rendered[0].left)
    with pytest.raises(CalibrationError, match="usable pairs.*no 9x6 chessboard"):
        calibrate_stereo([(blank, blank)] * 3 + [(rendered[0].left, rendered[0].right)])


def test_wrong_board_size_finds_nothing(rendered: list[ChessboardPair]) -> None:
    with pytest.raises(CalibrationError, match="no 8x6 chessboard"):
        calibrate_stereo([(p.left, p.right) for p in rendered[:2]], board=(8, 6))


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_calibrate_args(parser)
    return parser.parse_args(argv)


def test_cli_writes_camera_info_files(
    rendered: list[ChessboardPair], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    images = tmp_path / "images"
    images.mkdir()
    for i, p in enumerate(rendered):
        cv2.imwrite(str(images / f"left_{i:03d}.png"), p.left)
        cv2.imwrite(str(images / f"right_{i:03d}.png"), p.right)
    (images / "left_999.png").write_bytes(b"not an image")
    (images / "right_999.png").write_bytes(b"not an image")
    out = tmp_path / "calib" / "calib.yaml"
    args = _parse(
        ["--images", str(images), "--board", "9x6", "--square", "0.025", "--out", str(out)]
    )
    assert run_calibrate(args) == 0
    summary, left, right = output_paths(out)
    assert (left.name, right.name) == ("calib_left.yaml", "calib_right.yaml")
    assert summary.exists()
    info_r = read_camera_info(right)
    assert info_r.baseline == pytest.approx(BASELINE, rel=0.01)
    assert read_camera_info(left).K[0, 0] == pytest.approx(F, rel=0.005)
    text = capsys.readouterr().out
    assert "RMS" in text and "rejected 999: cannot read" in text


def test_cli_side_by_side_and_subfolders(rendered: list[ChessboardPair], tmp_path: Path) -> None:
    sbs = tmp_path / "sbs"
    sbs.mkdir()
    sub = tmp_path / "sub"
    (sub / "left").mkdir(parents=True)
    (sub / "right").mkdir()
    for i, p in enumerate(rendered[:8]):
        cv2.imwrite(str(sbs / f"frame{i}.png"), np.hstack([p.left, p.right]))
        cv2.imwrite(str(sub / "left" / f"{i}.png"), p.left)
        cv2.imwrite(str(sub / "right" / f"{i}.png"), p.right)
    assert len(find_image_pairs(sub)) == 8
    assert (
        run_calibrate(
            _parse(["--images", str(sbs), "--side-by-side", "--out", str(tmp_path / "a.yaml")])
        )
        == 0
    )
    assert read_camera_info(tmp_path / "a_right.yaml").baseline == pytest.approx(BASELINE, rel=0.01)


def test_cli_failure_is_a_message_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "empty").mkdir()
    assert run_calibrate(_parse(["--images", str(tmp_path / "empty")])) == 2
    assert "calibration failed" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _parse(["--images", "x", "--board", "nine"])


@pytest.mark.data
def test_euroc_rectification_puts_sift_matches_on_rows(shared_data: Path) -> None:
    root = shared_data / "euroc_v101"
    cam0 = read_euroc_sensor(root / "cam0" / "sensor.yaml")
    assert (cam0.width, cam0.height) == (752, 480)
    left, right = euroc_camera_infos(root / "cam0" / "sensor.yaml", root / "cam1" / "sensor.yaml")
    assert right.baseline == pytest.approx(0.110, abs=0.002)  # the VI-sensor's 11 cm
    name = sorted((root / "cam0" / "data").iterdir())[0].name
    a = cv2.imread(str(root / "cam0" / "data" / name), cv2.IMREAD_GRAYSCALE)
    b = cv2.imread(str(root / "cam1" / "data" / name), cv2.IMREAD_GRAYSCALE)
    ra = cv2.remap(a, *rectify_maps(left), cv2.INTER_LINEAR)
    rb = cv2.remap(b, *rectify_maps(right), cv2.INTER_LINEAR)
    rect = rectified_row_errors(ra, rb)
    raw = rectified_row_errors(a, b)
    assert len(rect) > 100
    assert np.median(rect) < 0.5 and np.percentile(rect, 95) < 1.5
    assert np.median(raw) > 5.0  # without rectification the rows disagree


def test_euroc_reader_rejects_other_files(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text("%YAML:1.0\nsensor_type: imu\n")
    with pytest.raises(CalibrationError, match="EuRoC"):
        read_euroc_sensor(tmp_path / "s.yaml")
