"""Error types that name the file and item at fault.

Every loader in the project (config, world, map, calibration) raises one of
these instead of letting a numpy or YAML exception escape, so a user sees
which file and which entry to fix.
"""

from __future__ import annotations

import math
from pathlib import Path


class RobotError(Exception):
    """Base class of the project's user-facing errors."""


class InputError(RobotError):
    """A file or value given by the user is wrong.

    The message reads ``<source>: <item>: <problem>`` so that it points at
    the exact place to fix, e.g. ``config.yaml: limits.max_speed: must be
    > 0, got -1``.
    """

    def __init__(self, source: str | Path, item: str, problem: str) -> None:
        self.source = str(source)
        self.item = item
        self.problem = problem
        where = f"{self.source}: {item}" if item else self.source
        super().__init__(f"{where}: {problem}")


class ConfigError(InputError):
    """A bad configuration file or command-line override."""


class WorldError(InputError):
    """A bad world file or map used as a world."""


class MapError(InputError):
    """A bad occupancy map file (ROS map_server format)."""


class CalibrationError(InputError):
    """A bad camera calibration file or unusable calibration images."""


class DeviceError(RobotError):
    """A hardware device is missing, unplugged or speaks garbage."""


def check_stage_input(
    where: str, name: str, value: object, cls: type, what: str | None = None
) -> None:
    """Raise ValueError naming ``where`` and ``name`` unless ``value`` is a ``cls``
    (``what`` words the expected type, default "a <class name>").

    Stages call this on their inputs so that a wrong message type fails at
    the stage boundary with a clear message, not deep inside numpy.
    """
    if not isinstance(value, cls):
        expected = what if what is not None else f"a {cls.__name__}"
        raise ValueError(f"{where}: {name} must be {expected}, got {type(value).__name__}")


def check_stage_time(where: str, t: float) -> None:
    """Raise ValueError naming ``where`` unless the stage time ``t`` is finite."""
    if not math.isfinite(t):
        raise ValueError(f"{where}: time t must be finite, got {t}")
