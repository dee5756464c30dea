"""Runners that drive ``Robot.tick``: as fast as possible, or paced.

Time lives here and nowhere else in the stack. In simulated time the robot
time advances by one control period per tick; paced runs sleep so that
robot time follows the wall clock (the web app); hardware runs use the
monotonic clock as robot time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from robot.runtime.robot import Robot
from robot.runtime.snapshot import Snapshot


def run_sim_time(
    robot: Robot,
    duration: float,
    *,
    start: float = 0.0,
    on_tick: Callable[[Snapshot], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> Snapshot:
    """Run ``duration`` simulated seconds as fast as the CPU allows.

    Ticks happen at exactly ``start + k / control_hz`` so that a run is a
    pure function of its config and seed.
    """
    if duration <= 0:
        raise ValueError(f"run_sim_time: duration must be > 0, got {duration}")
    hz = robot.config.rates.control_hz
    steps = max(1, int(round(duration * hz)))
    snap: Snapshot | None = None
    for k in range(steps + 1):
        t = start + k / hz
        snap = robot.tick(t, wall=time.perf_counter())
        if on_tick is not None:
            on_tick(snap)
        if should_stop is not None and should_stop():
            break
    assert snap is not None
    return snap


class PacedRunner:
    """Runs the robot in a background thread, paced to the wall clock.

    With ``simulated=True`` the robot time starts at 0 and advances one
    control period per tick; the runner sleeps so that it keeps up with the
    wall clock (if the CPU cannot keep up, the simulation runs slower than
    real time instead of skipping). With ``simulated=False`` the robot time
    is the monotonic clock (real hardware).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        simulated: bool = True,
        on_error: Callable[[BaseException], None] | None = None,
    ) -> None:
        self._robot = robot
        self._simulated = simulated
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._on_error = on_error
        self.error: BaseException | None = None

    def start(self) -> None:
        if self._thread is not None:
            raise RuntimeError("PacedRunner already started")
        self._thread = threading.Thread(target=self._run, name="robot-loop", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        self._robot.close()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        hz = self._robot.config.rates.control_hz
        period = 1.0 / hz
        wall0 = time.monotonic()
        k = 0
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                t = k * period if self._simulated else now
                self._robot.tick(t, wall=now)
                k += 1
                target = wall0 + k * period
                delay = target - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
                elif delay < -1.0:
                    # Fell far behind (a debugger, a loaded machine): do not
                    # try to catch up in a burst, restart the pacing.
                    wall0 = time.monotonic() - k * period
        except BaseException as exc:  # reported to the app, never silently lost
            self.error = exc
            if self._on_error is not None:
                self._on_error(exc)
            raise
