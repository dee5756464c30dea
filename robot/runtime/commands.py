"""Commands to the runtime, and the thread-safe queue that carries them.

The web page (or a test, or the headless CLI) never touches the stages: it
puts one of these on the Robot's queue, and the runtime loop applies them
at the start of its next tick, in order.
"""

from __future__ import annotations

import queue
from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class ManualDrive:
    """Drive by hand while the command is renewed (a held button or key).

    ``linear`` and ``angular`` are fractions of the configured manual speed
    and turn rate; values outside [-1, 1] are clipped. The command expires
    after ``limits.command_ttl`` seconds unless renewed.
    """

    linear: float
    """-1 (full back) .. 1 (full forward)."""
    angular: float
    """-1 (full right turn) .. 1 (full left turn)."""


@dataclass(frozen=True)
class Stop:
    """Stop moving: cancels manual drive and any running task."""


@dataclass(frozen=True)
class EStop:
    """Engage or release the emergency stop (latched until released)."""

    engaged: bool


@dataclass(frozen=True)
class StartTask:
    """Start an autonomous task."""

    name: Literal["explore", "serve", "drive"]


@dataclass(frozen=True)
class StopTask:
    """Stop the running task and stand still."""


@dataclass(frozen=True)
class SetHome:
    """Make the robot's current pose the home base."""


@dataclass(frozen=True)
class RefillTray:
    """The tray has been refilled (at the home base)."""


Command = ManualDrive | Stop | EStop | StartTask | StopTask | SetHome | RefillTray


class CommandQueue:
    """A multi-producer, single-consumer queue of commands.

    ``put`` is safe from any thread (Viser callbacks run in a thread pool);
    only the runtime loop calls ``drain``.
    """

    def __init__(self, maxsize: int = 1000) -> None:
        self._q: queue.Queue[tuple[Command, str]] = queue.Queue(maxsize=maxsize)

    def put(self, command: Command, source: str = "") -> bool:
        """Enqueue ``command``; returns False (and drops it) when full.

        ``source`` names who sent it (e.g. 'client 3'), for the event log.
        """
        try:
            self._q.put_nowait((command, source))
        except queue.Full:
            return False
        return True

    def drain(self) -> list[tuple[Command, str]]:
        """Take every queued command, oldest first."""
        out: list[tuple[Command, str]] = []
        while True:
            try:
                out.append(self._q.get_nowait())
            except queue.Empty:
                return out
