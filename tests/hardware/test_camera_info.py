"""ROS camera_info YAML: round trip and every kind of bad file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from robot.core.errors import CalibrationError
from robot.hardware.camera_info import (
    CameraInfo,
    camera_info_to_dict,
    read_camera_info,
    rectify_maps,
    write_camera_info,
)


def _info(baseline: float = 0.12) -> CameraInfo:
    k = np.array([[400.0, 0.0, 319.5], [0.0, 401.0, 239.5], [0.0, 0.0, 1.0]])
    p = np.hstack([k, np.zeros((3, 1))])
    p[0, 3] = -400.0 * baseline
    return CameraInfo(
        640, 480, "right", k, np.array([-0.2, 0.05, 0.001, -0.001, 0.0]), "plumb_bob", np.eye(3), p
    )


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "right.yaml"
    write_camera_info(path, _info())
    data = yaml.safe_load(path.read_text())
    assert data["camera_matrix"]["rows"] == 3 and len(data["projection_matrix"]["data"]) == 12
    got = read_camera_info(path)
    assert got.baseline == pytest.approx(0.12)
    np.testing.assert_allclose(got.K, _info().K)
    np.testing.assert_allclose(got.D, _info().D)
    assert got.size == (640, 480) and got.distortion_model == "plumb_bob"


def test_reads_a_ros_written_file(tmp_path: Path) -> None:
    # As written by ROS camera_calibration (block style, narrow columns).
    text = """image_width: 4
image_height: 3
camera_name: narrow_stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [2.0, 0, 1.5, 0, 2.0, 1.0, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0, 0, 0, 0, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [2.0, 0, 1.5, 0, 0, 2.0, 1.0, 0, 0, 0, 1, 0]
"""
    path = tmp_path / "left.yaml"
    path.write_text(text)
    info = read_camera_info(path)
    assert info.camera_name == "narrow_stereo/left" and info.baseline == 0.0


@pytest.mark.parametrize(
    ("change", "key"),
    [
        (lambda d: d.pop("camera_matrix"), "camera_matrix"),
        (lambda d: d["projection_matrix"].update(rows=4), "projection_matrix"),
        (lambda d: d.update(image_width=-3), "image_width"),
        (lambda d: d.update(distortion_model="fancy"), "distortion_model"),
        (lambda d: d["distortion_coefficients"].update(data=[0.1, 0.2]), "distortion_coefficients"),
        (
            lambda d: d["rectification_matrix"].update(data=[2, 0, 0, 0, 1, 0, 0, 0, 1]),
            "rectification_matrix",
        ),
        (lambda d: d["camera_matrix"].update(data=["a"] * 9), "camera_matrix.data"),
    ],
)
def test_bad_files_name_file_and_key(tmp_path: Path, change, key: str) -> None:  # noqa: ANN001
    data = camera_info_to_dict(_info())
    change(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CalibrationError) as e:
        read_camera_info(path)
    assert str(path) in str(e.value) and key in str(e.value)


def test_missing_and_unparsable_files(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match="cannot read"):
        read_camera_info(tmp_path / "none.yaml")
    (tmp_path / "x.yaml").write_text("a: [1, 2\n")
    with pytest.raises(CalibrationError, match="not valid YAML"):
        read_camera_info(tmp_path / "x.yaml")


def test_rectify_maps_of_an_ideal_camera_is_identity() -> None:
    info = _info()
    info = CameraInfo(
        info.width, info.height, "c", info.K, np.zeros(5), "plumb_bob", np.eye(3), info.P
    )
    m1, _ = rectify_maps(info)
    assert m1.shape == (480, 640, 2)
    assert m1[100, 200].tolist() == [200, 100]
