"""Fixtures for the hardware tests: an emulated Create 2 on a real pty."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import pytest

from robot.hardware.create2_emulator import Create2Emulator


def wait_until(pred: Callable[[], bool], timeout: float = 5.0, step: float = 0.01) -> bool:
    """Poll ``pred`` until it holds or ``timeout`` (generous, for a loaded machine) passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(step)
    return pred()


@pytest.fixture()
def emulator() -> Iterator[Create2Emulator]:
    emu = Create2Emulator().start()
    try:
        yield emu
    finally:
        emu.stop()
