"""Door-entry benchmark: can the explorer get through a world's open doorways?

Whole explorations are chaotic: a change anywhere moves the path, and the
coverage of three seeds then says little about one manoeuvre. This bench
isolates the hardest one, passing a doorway that leaves the 65 cm robot a
few centimetres a side. For every open door of the world and each side of
it where the robot fits (:func:`door_cases`), the robot starts
``--distance`` in front of the doorway's middle, facing it, and explores for
``--duration`` simulated seconds (edge pipeline only, seed 1). A case
passes when the true pose gets ``--beyond`` past the door's line on the far
side. Starting in the corridor it should enter the room it faces; starting
in a room it explores the room first and then has to find its way out.

    python launch.py bench doors --world office [--side outside|inside|both]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robot.bench import add_config_args, config_overrides
from robot.core.config import load_config
from robot.sim import truth
from robot.sim.world import World


@dataclass(frozen=True)
class DoorCase:
    """One start in front of one doorway."""

    door: str
    """The door's name in the world file."""
    side: int
    """+1: the start lies on the left of the door's jamb-to-jamb direction; -1 the right."""
    start: tuple[float, float, float]
    """Start pose (x m, y m, heading deg), world frame, facing the doorway."""
    middle: NDArray[np.float64]
    """Middle of the doorway (2,), m."""
    normal: NDArray[np.float64]
    """Unit normal of the door's line pointing to the start's side (2,)."""
    outside: bool
    """The start lies on the side the world's start pose is on (the corridor)."""


def door_cases(world: World, radius: float, body_height: float, distance: float) -> list[DoorCase]:
    """The starts ``distance`` in front of every open doorway of ``world``, on
    each side where the robot's centre reaches (and reaches the far side)."""
    res = 0.05
    reach = truth.reachable_centres(world, radius, res, body_height)
    h, w = reach.cells.shape

    def ok(p: NDArray[np.float64]) -> bool:
        j = int(math.floor((p[0] - reach.origin[0]) / res))
        i = int(math.floor((p[1] - reach.origin[1]) / res))
        return 0 <= i < h and 0 <= j < w and int(reach.cells[i, j]) == 0

    start = np.array([world.start.x, world.start.y])
    cases: list[DoorCase] = []
    for door in world.doors:
        if not door.is_open:
            continue
        a, b = door.gap_segment()
        middle = 0.5 * (a + b)
        u = (b - a) / float(np.linalg.norm(b - a))
        n = np.array([-u[1], u[0]])
        home = 1 if float((start - middle) @ n) > 0.0 else -1
        for side in (1, -1):
            p = middle + side * distance * n
            if not ok(p) or not ok(middle - side * distance * n):
                continue
            heading = math.degrees(math.atan2(-side * n[1], -side * n[0]))
            cases.append(
                DoorCase(
                    door.name,
                    side,
                    (float(p[0]), float(p[1]), heading),
                    middle,
                    side * n,
                    side == home,
                )
            )
    return cases


def add_args(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench doors``."""
    parser.add_argument("--world", default="office", help="world name or path (default office)")
    parser.add_argument(
        "--side",
        choices=["outside", "inside", "both"],
        default="both",
        help="starts on the world start's side of each door (outside), the other side, or both",
    )
    parser.add_argument("--doors", default=None, help="comma-separated door names (default: all)")
    parser.add_argument("--duration", type=float, default=150.0, help="simulated s per case")
    parser.add_argument("--distance", type=float, default=1.2, help="start distance, m")
    parser.add_argument("--beyond", type=float, default=0.6, help="m past the line to pass")
    add_config_args(parser)


def run(args: argparse.Namespace) -> int:
    """Run every case and print a line each and the totals; 0 when all pass."""
    from robot.runtime.headless import run_headless
    from robot.sim.worldfile import load_world

    overrides = config_overrides(args)
    overrides.update({"sim.world": args.world, "perception.dense_stereo.enabled": False})
    base = load_config(args.config, overrides)
    world = load_world(args.world)
    cases = [
        c
        for c in door_cases(world, base.body.radius, base.body.height, args.distance)
        if (args.side == "both" or c.outside == (args.side == "outside"))
        and (args.doors is None or c.door in args.doors.split(","))
    ]
    if not cases:
        print(f"no open doorway in {args.world} with room for the robot on a side")
        return 2
    # past_m: farthest the true pose got past the door's line (negative: short of it).
    print(f"{'door':>10} {'start':>8} {'through_s':>9} {'past_m':>7} {'collide':>7}")
    passed = collisions = 0
    for case in cases:
        cfg = load_config(args.config, {**overrides, "sim.start": list(case.start), "sim.seed": 1})
        state: dict[str, Any] = {"through": None, "beyond": -math.inf}

        def watch(snap: Any, case: DoorCase = case, state: dict[str, Any] = state) -> None:
            pose = snap.truth_pose
            if pose is None:
                return
            past = -float((pose.translation - case.middle) @ case.normal)
            state["beyond"] = max(state["beyond"], past)
            if past > args.beyond and state["through"] is None:
                state["through"] = snap.t

        report = run_headless(cfg, task="explore", duration=args.duration, on_tick=watch).report
        through = state["through"]
        passed += through is not None
        collisions += int(report["collisions"])
        where = "outside" if case.outside else "inside"
        shown = "-" if through is None else f"{through:.1f}"
        print(
            f"{case.door:>10} {where:>8} {shown:>9} {state['beyond']:>7.2f} "
            f"{report['collisions']:>7}",
            flush=True,
        )
    print(f"through {passed} of {len(cases)} doorways, {collisions} collisions")
    return 0 if passed == len(cases) and collisions == 0 else 1
