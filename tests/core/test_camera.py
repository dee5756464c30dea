"""Pinhole cameras, mounts and the trinocular head."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robot.core.camera import CameraMount, MountedCamera, PinholeCamera, Rig
from robot.core.config import Config


def test_project_backproject_round_trip() -> None:
    k = PinholeCamera(320, 240, 160.0, 160.0, 159.5, 60.0)
    pts = np.array([[0.5, -0.2, 3.0], [-1.0, 0.4, 2.0]])
    uv, front = k.project(pts)
    assert front.all()
    np.testing.assert_allclose(k.backproject(uv, pts[:, 2]), pts, atol=1e-12)


def test_points_behind_camera_are_flagged() -> None:
    k = PinholeCamera(320, 240, 160.0, 160.0, 159.5, 119.5)
    uv, front = k.project([[0.0, 0.0, -1.0]])
    assert not front[0] and np.isnan(uv).all()


def test_level_camera_axes(config: Config) -> None:
    rig = Rig.from_config(config.rig)
    ref = rig.stereo.reference
    # Optical z (forward) is robot +x; optical x (right) is robot -y; optical y (down) robot -z.
    r = ref.mount.rotation()
    np.testing.assert_allclose(r @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(r @ [1, 0, 0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, -1], atol=1e-12)
    assert ref.horizon_row() == pytest.approx(config.rig.stereo.camera.cy)


def test_trinocular_geometry(config: Config) -> None:
    head = Rig.from_config(config.rig).stereo
    b = config.rig.stereo.baseline_right
    # The right camera sits b metres to the robot's right of the reference.
    np.testing.assert_allclose(
        head.right.mount.position - head.reference.mount.position, [0.0, -b, 0.0], atol=1e-12
    )
    assert head.top is not None
    np.testing.assert_allclose(
        head.top.mount.position - head.reference.mount.position,
        [0.0, 0.0, config.rig.stereo.baseline_top],
        atol=1e-12,
    )
    # A point 3 m ahead: its disparity is fx*b/Z in the right image and in the top image.
    p_robot = head.reference.to_robot([[0.2, 0.1, 3.0]])
    k = head.intrinsics
    u_ref, v_ref = k.project(head.reference.from_robot(p_robot))[0][0]
    u_r, v_r = k.project(head.right.from_robot(p_robot))[0][0]
    u_t, v_t = k.project(head.top.from_robot(p_robot))[0][0]
    d = head.disparity_from_depth(3.0)
    assert u_ref - u_r == pytest.approx(d)
    assert v_r == pytest.approx(v_ref)
    assert v_t - v_ref == pytest.approx(d * head.top_ratio)
    assert u_t == pytest.approx(u_ref)
    np.testing.assert_allclose(head.triangulate([u_ref], [v_ref], [d]), [[0.2, 0.1, 3.0]])


@given(st.floats(-80, 80), st.floats(-60, 60))
def test_mount_rotation_is_orthonormal(yaw_deg: float, pitch_deg: float) -> None:
    m = CameraMount(0.1, 0.0, 1.0, math.radians(yaw_deg), math.radians(pitch_deg))
    r = m.rotation()
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    cam = MountedCamera("c", PinholeCamera(10, 10, 5, 5, 4.5, 4.5), m)
    p = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(cam.to_robot(cam.from_robot(p)), p, atol=1e-9)


def test_pitched_camera_horizon_moves_up() -> None:
    m = MountedCamera(
        "c",
        PinholeCamera(320, 240, 200, 200, 159.5, 119.5),
        CameraMount(0, 0, 1.2, 0, math.radians(10)),
    )
    assert m.horizon_row() == pytest.approx(119.5 - 200 * math.tan(math.radians(10)))
    # A point on the horizon plane far ahead projects to the horizon row.
    uv, _ = m.intrinsics.project(m.from_robot([[100.0, 0.0, 1.2]]))
    assert uv[0, 1] == pytest.approx(m.horizon_row(), abs=1e-9)


def test_bad_intrinsics() -> None:
    with pytest.raises(ValueError, match="focal"):
        PinholeCamera(10, 10, 0.0, 1.0, 5, 5)
