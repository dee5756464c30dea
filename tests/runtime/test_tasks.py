"""The scripted drive: its settle time, its legs and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from robot.runtime.tasks import DriveSegment, ScriptedDrive, TaskInputs
from tests.runtime.support import base_state


def inputs(t: float) -> TaskInputs:
    return TaskInputs(t, base_state(t))


def drive(settle: float) -> ScriptedDrive:
    script = (DriveSegment(0.2, 0.0, 1.0), DriveSegment(0.0, 0.1, 1.0))
    return ScriptedDrive(
        script, np.random.default_rng(0), backoff_speed=0.1, turn_rate=0.1, settle=settle
    )


def test_it_stands_still_for_the_settle_time_then_drives_the_legs() -> None:
    task = drive(2.0)
    t0 = 5.0  # the task starts later than the robot
    for t in np.arange(t0, t0 + 2.0, 0.1):
        out = task.update(inputs(float(t)))
        assert out.command.is_stop, t
    legs = [task.update(inputs(t0 + 2.0 + dt)).command for dt in (0.05, 1.05, 2.05)]
    assert [(c.v, c.w) for c in legs] == [(0.2, 0.0), (0.0, 0.1), (0.2, 0.0)]


def test_without_settle_it_drives_at_once() -> None:
    assert drive(0.0).update(inputs(0.0)).command.v == pytest.approx(0.2)


@pytest.mark.parametrize("settle", [-1.0, float("nan"), float("inf")])
def test_a_bad_settle_time_is_named(settle: float) -> None:
    with pytest.raises(ValueError, match="settle"):
        drive(settle)
