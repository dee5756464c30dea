"""Evaluators that measure a headless run against the simulator's truth.

Each evaluator watches the snapshots of a run and contributes top-level
keys to the JSON report. Which evaluators apply depends on the stages that
ran (see ``default_evaluators``).
"""

from __future__ import annotations

from typing import Any

from robot.runtime.build import Assembly
from robot.runtime.snapshot import Snapshot


class OdometryDrift:
    """Drift of the odometry against the true pose at the end of the run."""

    def __init__(self) -> None:
        self._last: Snapshot | None = None

    def observe(self, snapshot: Snapshot, assembly: Assembly) -> None:
        self._last = snapshot

    def metrics(self, assembly: Assembly) -> dict[str, Any]:
        s = self._last
        if s is None or s.truth_pose is None:
            return {}
        return {"odometry_drift_m": round(s.base.odom.distance_to(s.truth_pose), 4)}


def default_evaluators(assembly: Assembly) -> list[Any]:
    """The evaluators that fit the stages this robot runs."""
    evaluators: list[Any] = [OdometryDrift()]
    stages = assembly.robot.pipeline.stage_names
    if assembly.world is not None and "free_space" in stages:
        from robot.runtime.explore_eval import ExploreEvaluator

        evaluators.append(ExploreEvaluator(assembly))
    if assembly.world is not None and "grid" in stages and "sim_cameras" in assembly.extras:
        from robot.runtime.grid_eval import GridEvaluator

        evaluators.append(GridEvaluator(assembly))
    return evaluators
