"""The small interfaces the simulator and the hardware both implement.

The stack talks only to these; it cannot tell whether it drives the
simulator or a real Create 2 with real cameras. ``tests/conformance`` runs
one suite over every implementation.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from robot.core.messages import BaseState, DeviceHealth, SensorFrames, VelocityCommand


@runtime_checkable
class Base(Protocol):
    """A mobile base that takes body velocities and reports its state.

    Contract shared by every implementation:
    - ``command`` is clipped to the configured speed limits and is valid for
      the base's watchdog period only: without a new command the wheels stop.
    - ``read`` never blocks for long; when the link is lost it returns a
      state with ``connected=False`` instead of raising.
    - ``close`` stops the wheels and leaves the base in a safe, passive mode.
    """

    def open(self, t: float) -> None:
        """Connect and get ready to drive."""
        ...

    def command(self, cmd: VelocityCommand, t: float) -> None:
        """Ask for body velocity ``cmd`` from time ``t`` on."""
        ...

    def read(self, t: float) -> BaseState:
        """Latest state of the base at (or just before) time ``t``."""
        ...

    def health(self) -> DeviceHealth:
        """Whether the base is connected and reporting."""
        ...

    def close(self) -> None:
        """Stop, go passive, release the port."""
        ...


@runtime_checkable
class CameraSource(Protocol):
    """Delivers time-stamped, rectified sensor sets."""

    def grab(self, t: float) -> SensorFrames | None:
        """Newest complete sensor set at time ``t``, or None when none is new.

        A source that has lost a camera returns None (or frames with old
        stamps) and reports it in :meth:`health`; it never raises for an
        unplugged device after it was opened.
        """
        ...

    def health(self) -> DeviceHealth:
        """Whether every camera delivers fresh frames."""
        ...

    def close(self) -> None:
        """Release the devices."""
        ...
