"""Assemble a Robot from the config: simulator or hardware, stages, tasks.

This is the one place that knows which concrete base and camera source a
config asks for. Everything above it (the headless runner, the web app)
gets an :class:`Assembly` and talks to the Robot through its interfaces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot.core.camera import Rig
from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.interfaces import Base, CameraSource
from robot.runtime.pipeline import Pipeline
from robot.runtime.robot import Robot, TaskFactory
from robot.runtime.tasks import ScriptedDrive, default_drive_script
from robot.sim.world import World


@dataclass
class Assembly:
    """A built robot and what the layers above may need to show it."""

    robot: Robot
    config: Config
    rig: Rig
    world: World | None
    """The simulator's world (ground truth, for display); None on hardware."""
    simulated_time: bool
    """True: robot time is simulated (can run faster than real time)."""
    extras: dict[str, Any] = field(default_factory=dict)
    """Implementation objects for evaluation (e.g. 'sim_base', 'sim_cameras')."""

    def close(self) -> None:
        self.robot.close()
        closer = self.extras.get("close")
        if closer is not None:
            closer()


class _SimTruth:
    """Ground truth of the simulator, for the Snapshot and the report."""

    def __init__(self, sim_base: Any, cameras: Any) -> None:
        self._base = sim_base
        self._cameras = cameras

    def true_pose(self) -> SE2:
        return self._base.true_pose

    def true_distance_m(self) -> float:
        return float(self._base.true_distance_m)

    def contacts(self) -> int:
        return int(self._base.contacts)

    def refill_tray(self) -> None:
        tray = getattr(self._cameras, "tray", None)
        if tray is not None:
            tray.refill()


def _parse_start(config: Config) -> SE2 | None:
    if config.sim.start is None:
        return None
    x, y, theta_deg = config.sim.start
    return SE2(x, y, math.radians(theta_deg))


def build_pipeline(config: Config, rig: Rig) -> Pipeline:
    """The stages enabled in config.yaml, in data-flow order."""
    from robot.runtime.stages import make_stages

    return Pipeline(make_stages(config, rig))


def build(
    config: Config, *, world: World | None = None, render_only_needed: bool = False
) -> Assembly:
    """Build the robot that ``config`` describes.

    ``render_only_needed``: the simulator renders only the cameras the
    enabled stages read (headless runs, where nobody looks at the other
    images); the web app renders all of them.
    """
    from robot.sim.worldfile import load_world

    rig = Rig.from_config(config.rig)
    seeds = np.random.SeedSequence(config.sim.seed).spawn(4)
    rng_base, rng_cams, rng_tasks, _rng_stages = (np.random.default_rng(s) for s in seeds)
    kind = config.base.kind
    extras: dict[str, Any] = {}
    pipeline = build_pipeline(config, rig)
    sim_cameras_wanted = pipeline.cameras_needed if render_only_needed else None

    if world is None and (kind != "create2" or config.cameras.kind == "sim"):
        world = load_world(config.sim.world, start=_parse_start(config))

    base: Base
    cameras: CameraSource
    truth = None
    if kind == "sim":
        from robot.sim.base import SimBase
        from robot.sim.cameras import SimCameras
        from robot.sim.tray import Tray

        assert world is not None
        sim_base = SimBase(config, world, rng_base)
        tray = Tray.full(rng_cams)
        cameras = SimCameras(
            config,
            world,
            lambda: sim_base.true_pose,
            rng_cams,
            tray=tray,
            cameras=sim_cameras_wanted,
        )
        base = sim_base
        truth = _SimTruth(sim_base, cameras)
        extras.update(sim_base=sim_base, sim_cameras=cameras)
        simulated = True
    elif kind == "create2-emulator":
        # The serial driver talks to an emulated Create 2 on a pty; the
        # emulator moves the simulator's body, so the cameras see the world.
        from robot.hardware.create2_emulator import EmulatedCreate2Base
        from robot.sim.body import SimBody
        from robot.sim.cameras import SimCameras
        from robot.sim.tray import Tray

        assert world is not None
        body = SimBody(world, config.body, world.start)
        base = EmulatedCreate2Base(config, body=body)
        tray = Tray.full(rng_cams)
        cameras = SimCameras(config, world, lambda: body.pose, rng_cams, tray=tray)
        extras.update(sim_body=body, sim_cameras=cameras)
        simulated = False
    else:
        from robot.hardware.create2 import Create2Base

        base = Create2Base(config)
        if config.cameras.kind == "opencv":
            from robot.hardware.cameras import OpenCVCameras

            cameras = OpenCVCameras(config)
        else:
            raise ValueError(
                "config.yaml: cameras.kind: 'sim' cameras need a simulated base "
                "(base.kind sim or create2-emulator); use cameras.kind: opencv with a real base"
            )
        world = None
        simulated = False

    def drive_task() -> ScriptedDrive:
        return ScriptedDrive(
            default_drive_script(config),
            np.random.default_rng(rng_tasks.integers(2**63)),
            backoff_speed=0.5 * config.limits.max_speed,
            turn_rate=math.radians(config.limits.max_turn_rate_deg),
            settle=config.planning.explore.settle_time,
        )

    tasks: dict[str, TaskFactory] = {"drive": drive_task}
    if config.perception.edges.enabled:
        from robot.runtime.stages import ExploreTask, explore_task

        def make_explore() -> ExploreTask:
            return explore_task(config, np.random.default_rng(rng_tasks.integers(2**63)))

        tasks["explore"] = make_explore
    robot = Robot(
        config,
        base,
        cameras,
        pipeline=pipeline,
        tasks=tasks,
        truth=truth,
    )
    return Assembly(robot, config, rig, world, simulated, extras)
