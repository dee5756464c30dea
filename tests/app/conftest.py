"""Fixtures of the app tests: a robot on the fakes and a running page server."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from app.server import RobotApp
from robot.core.config import Config
from robot.runtime.build import Assembly
from robot.runtime.commands import Command
from tests.app.support import TOKEN, fake_assembly, small_world, wait_until


@pytest.fixture()
def assembly(config: Config) -> Assembly:
    """A robot on the fake base and cameras, shown in a small world with fake truth."""
    return fake_assembly(config, small_world())


@pytest.fixture()
def app(assembly: Assembly) -> Iterator[RobotApp]:
    """The page server on 127.0.0.1, a free port, token TOKEN."""
    robot_app = RobotApp(assembly, host="127.0.0.1", port=0, token=TOKEN)
    robot_app.start()
    try:
        yield robot_app
    finally:
        robot_app.stop()


class CommandLog:
    """Commands taken off a robot's queue (the tests stand in for the loop)."""

    def __init__(self, assembly: Assembly) -> None:
        self._queue = assembly.robot.commands
        self.items: list[tuple[Command, str]] = []

    def drain(self) -> list[tuple[Command, str]]:
        self.items += self._queue.drain()
        return self.items

    def wait_for(self, kind: type, timeout: float = 10.0) -> tuple[Command, str]:
        def found() -> tuple[Command, str] | None:
            for item in self.drain():
                if isinstance(item[0], kind):
                    return item
            return None

        return wait_until(found, timeout, what=f"a {kind.__name__} command")

    def kinds(self) -> list[type]:
        return [type(c) for c, _ in self.drain()]


@pytest.fixture()
def commands(assembly: Assembly) -> CommandLog:
    return CommandLog(assembly)
