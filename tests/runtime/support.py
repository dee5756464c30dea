"""Shared builders for the runtime tests."""

from __future__ import annotations

from dataclasses import replace

from robot.core.geometry import SE2
from robot.core.messages import BaseState, Bumpers


def base_state(t: float = 0.0, odom: SE2 | None = None, **kw: object) -> BaseState:
    """A healthy simulated base at rest at ``odom`` (default the origin), time ``t``;
    ``kw`` replaces any other field."""
    base = BaseState(
        t=t,
        odom=odom if odom is not None else SE2(),
        v=0.0,
        w=0.0,
        bumpers=Bumpers(),
        wheel_drop=False,
        battery_mah=2000.0,
        capacity_mah=2696.0,
        voltage_mv=14800.0,
        mode="sim",
        connected=True,
    )
    return replace(base, **kw)  # type: ignore[arg-type]
