"""Error types that name the file and item at fault.

Every loader in the project (config, world, map, calibration) raises one of
these instead of letting a numpy or YAML exception escape, so a user sees
which file and which entry to fix.
"""

from __future__ import annotations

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
