"""Headless runs: the whole robot without the web server, in simulated time.

``run_headless`` builds the robot from the config, starts a task, runs it
for a simulated duration as fast as the CPU allows and returns the JSON
report: run figures, counters, per-stage timings and ground-truth metrics
from the evaluators of the stages that ran.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from robot.core.config import Config, config_as_dict
from robot.runtime.build import Assembly, build
from robot.runtime.commands import StartTask
from robot.runtime.loop import run_sim_time
from robot.runtime.snapshot import Snapshot

WALL_CLOCK_KEYS = ("wall_seconds", "real_time_factor", "stage_ms_median", "grid_update_ms_median")
"""Report keys that depend on the machine, not on the seed."""


class Evaluator(Protocol):
    """Measures a run against the simulator's ground truth."""

    def observe(self, snapshot: Snapshot, assembly: Assembly) -> None:
        """Look at one tick's snapshot (called every tick)."""
        ...

    def metrics(self, assembly: Assembly) -> dict[str, Any]:
        """Top-level report keys (JSON-ready values)."""
        ...


@dataclass(frozen=True)
class HeadlessResult:
    report: dict[str, Any]
    """The JSON report."""
    assembly: Assembly
    """The robot that ran (for saving maps and further checks)."""


def run_headless(
    config: Config,
    *,
    task: str | None = None,
    duration: float | None = None,
    evaluators: list[Evaluator] | None = None,
    on_tick: Callable[[Snapshot], None] | None = None,
) -> HeadlessResult:
    """Run ``task`` for ``duration`` simulated seconds and build the report."""
    if config.base.kind != "sim":
        raise ValueError(
            f"headless runs need the simulator: base.kind must be 'sim' (got {config.base.kind!r})"
        )
    task_name = task if task is not None else config.headless.task
    sim_seconds = duration if duration is not None else config.headless.duration
    assembly = build(config, render_only_needed=True)
    robot = assembly.robot
    robot.open(0.0)
    if task_name != "idle":
        if task_name not in robot.task_names:
            raise ValueError(
                f"task '{task_name}' is not available (available: {', '.join(robot.task_names)})"
            )
        robot.commands.put(StartTask(task_name), "headless")  # type: ignore[arg-type]
    evals = list(evaluators or [])
    if not evals:
        from robot.runtime.evaluation import default_evaluators

        evals = default_evaluators(assembly)

    def tick(snap: Snapshot) -> None:
        for ev in evals:
            ev.observe(snap, assembly)
        if on_tick is not None:
            on_tick(snap)

    wall0 = time.perf_counter()
    snap = run_sim_time(robot, sim_seconds, on_tick=tick)
    wall = time.perf_counter() - wall0

    timings = robot.pipeline.timings_ms()
    report: dict[str, Any] = {
        "world": config.sim.world,
        "task": task_name,
        "seed": config.sim.seed,
        "sim_seconds": round(snap.t, 6),
        "wall_seconds": round(wall, 3),
        "real_time_factor": round(snap.t / wall, 2) if wall > 0 else None,
        "distance_m": round(snap.stats.distance_m, 4),
        "collisions": snap.stats.collisions,
        "bumper_hits": snap.stats.bumper_hits,
        "sensor_sets": snap.stats.sensor_sets,
        "ticks": snap.stats.ticks,
        "final_pose": _pose_dict(snap),
        "stage_ms_median": {k: round(float(np.median(v)), 3) for k, v in timings.items() if v},
    }
    for ev in evals:
        report.update(ev.metrics(assembly))
    report["events"] = [f"{e.t:.1f}s {e.level}: {e.text}" for e in snap.events]
    report["config"] = config_as_dict(config)
    robot.close()
    return HeadlessResult(report, assembly)


def _pose_dict(snap: Snapshot) -> dict[str, Any]:
    out: dict[str, Any] = {
        "odom": {
            "x": round(snap.base.odom.x, 4),
            "y": round(snap.base.odom.y, 4),
            "theta": round(snap.base.odom.theta, 4),
        },
    }
    if snap.truth_pose is not None:
        p = snap.truth_pose
        out["true"] = {"x": round(p.x, 4), "y": round(p.y, 4), "theta": round(p.theta, 4)}
    return out


def write_report(report: dict[str, Any], path: str | Path) -> None:
    """Write the report as indented JSON."""
    Path(path).write_text(json.dumps(report, indent=2, sort_keys=False) + "\n", encoding="utf-8")


def comparable(report: dict[str, Any]) -> dict[str, Any]:
    """The report without the wall-clock keys (for determinism checks)."""
    return {k: v for k, v in report.items() if k not in WALL_CLOCK_KEYS}
