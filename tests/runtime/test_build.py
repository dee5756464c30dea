"""Building robots from the config: simulator, and the serial path to an emulated Create 2."""

from __future__ import annotations

import time

import pytest

from robot.core.config import load_config
from robot.core.errors import WorldError
from robot.runtime.build import build
from robot.runtime.commands import ManualDrive
from robot.runtime.loop import PacedRunner


def test_sim_build_uses_start_override() -> None:
    cfg = load_config(overrides={"sim.start": [3.0, 1.2, 90.0]})
    asm = build(cfg)
    try:
        snap = asm.robot.tick(0.0)
        assert snap.truth_pose is not None
        assert (snap.truth_pose.x, snap.truth_pose.y) == pytest.approx((3.0, 1.2))
        assert snap.base.odom.theta == pytest.approx(1.5707963, abs=1e-6)
    finally:
        asm.close()


def test_bad_world_name_is_a_clear_error() -> None:
    with pytest.raises(WorldError, match="no-such-world"):
        build(load_config(overrides={"sim.world": "no-such-world"}))


@pytest.mark.slow
def test_emulated_create2_drives_the_simulated_body() -> None:
    """The whole serial path: runtime -> driver -> pty -> emulator -> simulated body."""
    cfg = load_config(overrides={"base.kind": "create2-emulator"})
    asm = build(cfg)
    assert not asm.simulated_time
    body = asm.extras["sim_body"]
    start = body.pose
    runner = PacedRunner(asm.robot, simulated=False)
    runner.start()
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and body.pose.distance_to(start) < 0.1:
            asm.robot.commands.put(ManualDrive(1.0, 0.0), "test")
            time.sleep(0.1)
        # The odometry reaches the snapshot through the serial sensor stream,
        # a few packets behind the body (more on a slow, loaded machine).
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            snap = asm.robot.latest()
            if snap is not None and snap.base.odom.distance_to(start) > 0.05:
                break
            asm.robot.commands.put(ManualDrive(1.0, 0.0), "test")
            time.sleep(0.1)
    finally:
        runner.stop()
    assert runner.error is None
    assert body.pose.distance_to(start) >= 0.1, "the emulated base never moved the body"
    assert snap is not None and snap.base.mode in ("safe", "full", "passive")
    assert snap.base.odom.distance_to(start) > 0.05


def test_headless_build_renders_only_the_cameras_the_stages_read() -> None:
    edges_only = load_config(
        overrides={"perception.edges.enabled": True, "perception.dense_stereo.enabled": False}
    )
    asm = build(edges_only, render_only_needed=True)
    try:
        assert asm.robot.pipeline.cameras_needed == {"ref", "right"}
        assert asm.extras["sim_cameras"].cameras == {"ref", "right"}
    finally:
        asm.close()
    dense = load_config(overrides={"perception.dense_stereo.enabled": True})
    full = build(dense)
    try:
        assert "top" in full.robot.pipeline.cameras_needed
        assert full.extras["sim_cameras"].cameras == {"ref", "right", "top", "colour", "tray"}
    finally:
        full.close()


def test_the_feature_compass_runs_before_the_wall_model_when_enabled() -> None:
    on = build(load_config(overrides={"perception.dense_stereo.enabled": False}))
    try:
        names = list(on.robot.pipeline.stage_names)
        assert names.index("matches") < names.index("compass") < names.index("walls")
    finally:
        on.close()
    off = build(
        load_config(
            overrides={
                "perception.dense_stereo.enabled": False,
                "perception.visual_compass.enabled": False,
            }
        )
    )
    try:
        assert "compass" not in off.robot.pipeline.stage_names
    finally:
        off.close()
