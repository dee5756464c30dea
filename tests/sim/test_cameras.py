"""Simulated cameras: the CameraSource contract, rate, ground truth, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.interfaces import CameraSource
from robot.core.messages import SensorFrames
from robot.sim.cameras import SimCameras
from robot.sim.tray import Tray
from robot.sim.world import World
from tests.sim.test_render import cross_wall, world_of


@pytest.fixture(scope="module")
def world() -> World:
    return world_of(cross_wall(3.0), cross_wall(-3.0, name="back"))


def test_grab_delivers_complete_sets_at_the_camera_rate(config: Config, world: World) -> None:
    rng = np.random.default_rng(0)
    cams = SimCameras(config, world, lambda: SE2(0.0, 0.0, 0.0), rng, tray=Tray.full(rng))
    assert isinstance(cams, CameraSource)
    period = 1.0 / config.rates.camera_hz
    f = cams.grab(0.0)
    assert isinstance(f, SensorFrames)
    s = config.rig.stereo.camera
    assert f.ref.shape == f.right.shape == (s.height, s.width) and f.ref.dtype == np.uint8
    assert f.top is not None and f.top.shape == (s.height, s.width)
    assert f.colour is not None
    assert f.colour.shape == (config.rig.colour.height, config.rig.colour.width, 3)
    assert f.tray is not None and f.tray.shape == (config.rig.tray.height, config.rig.tray.width, 3)
    assert f.t == f.colour_t == f.tray_t == 0.0
    assert cams.grab(0.5 * period) is None
    assert cams.grab(period) is not None
    assert cams.grab(1.5 * period) is None
    # Late calls do not pile up: one set, then the rate again.
    assert cams.grab(10 * period) is not None
    assert cams.grab(10.5 * period) is None
    assert cams.grab(11 * period) is not None
    health = cams.health()
    assert health.ok and "4 sets" in health.message
    cams.close()
    assert cams.grab(20 * period) is None and not cams.health().ok


def test_truth_is_the_last_grabbed_pose_and_its_depth(config: Config, world: World) -> None:
    pose = [SE2(0.0, 0.0, 0.0)]
    cams = SimCameras(config, world, lambda: pose[0], np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="no sensor set grabbed yet"):
        cams.truth_depth()
    assert cams.last_pose is None
    f = cams.grab(0.0)
    assert f is not None and f.tray is None
    pose[0] = SE2(1.0, 0.0, 0.0)  # the robot moves on; the truth stays with the set
    depth = cams.truth_depth()
    ref = config.rig.stereo.camera
    row, col = 30, int(round(ref.cx or 0))
    assert depth[row, col] == pytest.approx(3.0 - ref.position[0], abs=1e-4)
    assert cams.last_pose == SE2(0.0, 0.0, 0.0) and cams.last_time == 0.0
    cams.grab(1.0)
    assert cams.truth_depth()[row, col] == pytest.approx(2.0 - ref.position[0], abs=1e-4)
    assert cams.truth_depth("top").shape == depth.shape


def test_same_seed_same_frames(config: Config, world: World) -> None:
    cfg = dataclasses.replace(config, sim=dataclasses.replace(config.sim, image_noise=2.0))

    def frames(seed: int) -> SensorFrames:
        rng = np.random.default_rng(seed)
        cams = SimCameras(cfg, world, lambda: SE2(0.2, 0.1, 0.3), rng, tray=Tray.full(rng))
        f = cams.grab(0.0)
        assert f is not None
        return f

    a, b, c = frames(4), frames(4), frames(5)
    for name in ("ref", "right", "top", "colour", "tray"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
        assert not np.array_equal(getattr(a, name), getattr(c, name))


def test_only_the_requested_cameras_are_rendered(config: Config, world: World) -> None:
    rng = np.random.default_rng(0)
    cams = SimCameras(config, world, lambda: SE2(), rng, tray=Tray.full(rng), cameras={"top"})
    f = cams.grab(0.0)
    assert f is not None and f.top is not None
    assert f.colour is None and f.tray is None
    assert cams.cameras == {"ref", "right", "top"}
    with pytest.raises(ValueError, match="unknown cameras"):
        SimCameras(config, world, lambda: SE2(), rng, cameras={"thermal"})
