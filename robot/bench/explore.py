"""Benchmark of exploration: headless runs over worlds and seeds against the bars.

``python launch.py bench explore`` runs the 'explore' task headless (edge
pipeline only: ``perception.dense_stereo.enabled`` and
``perception.visual_compass.enabled`` false; ``--dense`` and ``--compass``
keep them) on each world and
seed for the world's duration and prints one row per run: coverage, the time
to 80 % coverage, false free space, collisions, distance, edge-match
precision, matches per frame, spine error, door precision and recall, the
real-time factor, the wall model's pose error (median and largest over the
run, cm), and whether the task ended (nothing new reachable). Then
a per-stage timing table over all runs (``Pipeline.timings_ms``) and the
quality bars of issue 3 with PASS/FAIL.

Worlds: ``hallway`` (600 s, seeds 1-3 by default), ``office`` (1200 s) and
``willow`` (the Willow Garage map in ``../shared/data/maps/willow``,
1800 s; skipped when absent); any other world name or path with
``--duration``. ``--quick`` shortens every run to 120 s (no bars).
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robot.bench import add_config_args, config_overrides
from robot.core.config import REPO_ROOT, load_config

WILLOW = (
    Path(os.environ.get("ROBOT_SHARED_DATA", str(REPO_ROOT.parent / "shared" / "data")))
    / "maps"
    / "willow"
    / "willow-full-0.05.yaml"
)
"""The Willow Garage office map (a laser SLAM map) used as a world."""


@dataclass(frozen=True)
class WorldRun:
    """One world of the benchmark and its bars."""

    name: str
    world: str
    """sim.world value (name or path)."""
    duration: float
    """Simulated seconds per run."""
    min_coverage: float | None
    """Coverage bar (None: no bar)."""


WORLDS = {
    "hallway": WorldRun("hallway", "hallway", 600.0, 0.8),
    "office": WorldRun("office", "office", 1200.0, 0.7),
    "willow": WorldRun("willow", str(WILLOW), 1800.0, 0.3),
}

COLUMNS = (
    ("world", 8, "{:<8}"),
    ("seed", 4, "{:>4}"),
    ("sim_s", 6, "{:>6.0f}"),
    ("rtf", 5, "{:>5.1f}"),
    ("coverage", 8, "{:>8.3f}"),
    ("t80_s", 6, "{:>6}"),
    ("false_m2", 8, "{:>8.2f}"),
    ("collide", 7, "{:>7}"),
    ("dist_m", 6, "{:>6.1f}"),
    ("prec", 6, "{:>6.3f}"),
    ("m/frame", 7, "{:>7.1f}"),
    ("spine_cm", 8, "{:>8}"),
    ("door_p", 6, "{:>6}"),
    ("door_r", 6, "{:>6}"),
    ("pose_cm", 7, "{:>7}"),
    ("max_cm", 6, "{:>6}"),
    ("done", 5, "{:>5}"),
)
"""Columns of the run table: key, width, format."""


def add_args(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench explore``."""
    parser.add_argument(
        "--worlds",
        default="hallway,office,willow",
        help="comma-separated worlds: hallway, office, willow or a world name/path",
    )
    parser.add_argument(
        "--seeds", default=None, help="comma-separated seeds (default: hallway 1,2,3; others 1)"
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated seconds per run (default: the world's bar)",
    )
    parser.add_argument("--quick", action="store_true", help="120 s runs, no bars")
    parser.add_argument(
        "--dense",
        action="store_true",
        help="keep dense stereo on (default: edge pipeline only)",
    )
    parser.add_argument(
        "--compass",
        action="store_true",
        help="keep the feature compass on (default: edge pipeline only)",
    )
    add_config_args(parser)
    parser.add_argument(
        "--json", default=None, metavar="FILE", help="also write every run's report"
    )
    parser.add_argument(
        "--pictures",
        default=None,
        metavar="DIR",
        help="also draw each run's end state against the truth (DIR/WORLD_seedN.png) and "
        "log the planner's modes (DIR/WORLD_seedN.log)",
    )


def _runs(args: argparse.Namespace) -> list[tuple[WorldRun, int]]:
    out = []
    for name in [w.strip() for w in args.worlds.split(",") if w.strip()]:
        wr = WORLDS.get(name, WorldRun(name, name, 600.0, None))
        if name == "willow" and not WILLOW.is_file():
            print(f"willow: no map at {WILLOW}, skipped")
            continue
        if args.seeds:
            seeds = [int(s) for s in args.seeds.split(",")]
        else:
            seeds = [1, 2, 3] if name == "hallway" else [1]
        duration = args.duration or wr.duration
        if args.quick:
            duration = min(duration, 120.0)
        wr = WorldRun(wr.name, wr.world, duration, None if args.quick else wr.min_coverage)
        out += [(wr, s) for s in seeds]
    return out


def _cell(value: Any, width: int, spec: str) -> str:
    try:
        return spec.format(value)
    except (ValueError, TypeError):
        return f"{value!s:>{width}}"


def _cm(metres: float | None) -> str:
    return "-" if metres is None else f"{100.0 * metres:.1f}"


def _row(wr: WorldRun, seed: int, r: dict[str, Any], done: bool) -> dict[str, Any]:
    return {
        "world": wr.name,
        "seed": seed,
        "sim_s": r["sim_seconds"],
        "rtf": r.get("real_time_factor") or 0.0,
        "coverage": r.get("coverage", 0.0),
        "t80_s": "-"
        if r.get("time_to_coverage_80_s") is None
        else f"{r['time_to_coverage_80_s']:.0f}",
        "false_m2": r.get("free_space_false_m2", 0.0),
        "collide": r.get("collisions", 0),
        "dist_m": r.get("distance_m", 0.0),
        "prec": r.get("edge_match_precision") or 0.0,
        "m/frame": r.get("matches_per_frame", 0.0),
        "spine_cm": "-"
        if r.get("spine_error_cm_median") is None
        else f"{r['spine_error_cm_median']:.1f}",
        "door_p": "-" if r.get("door_precision") is None else f"{r['door_precision']:.2f}",
        "door_r": "-" if r.get("door_recall") is None else f"{r['door_recall']:.2f}",
        "pose_cm": _cm(r.get("model_pose_error_m_median")),
        "max_cm": _cm(r.get("model_pose_error_m_max")),
        "done": "yes" if done else "no",
    }


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print the tables; 0 when every bar holds, 1 otherwise."""
    from robot.runtime.headless import run_headless

    overrides = config_overrides(args)
    runs = _runs(args)
    if not runs:
        print("nothing to run")
        return 2
    rows: list[dict[str, Any]] = []
    reports: list[dict[str, Any]] = []
    timings: dict[str, list[float]] = {}
    print(" ".join(f"{name:>{width}}" for name, width, _ in COLUMNS))
    for wr, seed in runs:
        over = dict(overrides)
        over["sim.world"] = wr.world
        over["sim.seed"] = seed
        if not args.dense:
            over["perception.dense_stereo.enabled"] = False
        if not args.compass:
            over["perception.visual_compass.enabled"] = False
        cfg = load_config(args.config, over)
        finished: list[bool] = [False]
        seen = _EndState()

        def watch(snap: Any, finished: list[bool] = finished, seen: _EndState = seen) -> None:
            if any("finished" in e.text for e in snap.events[-3:]):
                finished[0] = True
            if args.pictures:
                seen.observe(snap)

        result = run_headless(cfg, task="explore", duration=wr.duration, on_tick=watch)
        r = result.report
        if args.pictures:
            _picture(Path(args.pictures) / f"{wr.name}_seed{seed}.png", result, seen)
        for name, values in result.assembly.robot.pipeline.timings_ms().items():
            timings.setdefault(name, []).extend(values)
        row = _row(wr, seed, r, finished[0])
        rows.append(row)
        reports.append({k: v for k, v in r.items() if k != "config"})
        print(" ".join(_cell(row[name], w, spec) for name, w, spec in COLUMNS), flush=True)

    print()
    print(f"{'stage':<12}{'median ms':>10}{'p90 ms':>10}{'max ms':>10}")
    for name, values in timings.items():
        v = np.asarray(values)
        print(f"{name:<12}{np.median(v):>10.3f}{np.percentile(v, 90):>10.3f}{v.max():>10.3f}")

    ok = _bars(runs, reports)
    if args.json:
        Path(args.json).write_text(json.dumps(reports, indent=2) + "\n", encoding="utf-8")
    return 0 if ok else 1


@dataclass
class _EndState:
    """What the end-state picture needs from the run: the true path, the
    newest free space, wall model and frontiers, and the planner's changes
    of mode and status (time s, mode, status, goal)."""

    path: list[tuple[float, float]] = field(default_factory=list)
    snap: Any = None
    frontiers: Any = None
    log: list[tuple[float, str, str, Any]] = field(default_factory=list)

    def observe(self, snap: Any) -> None:
        self.snap = snap
        if snap.truth_pose is not None:
            p = (float(snap.truth_pose.x), float(snap.truth_pose.y))
            if not self.path or abs(p[0] - self.path[-1][0]) + abs(p[1] - self.path[-1][1]) > 0.02:
                self.path.append(p)
        plan = snap.layers.get("plan")
        if plan is not None and getattr(plan, "frontiers", None) is not None:
            self.frontiers = plan.frontiers
        changed = plan is not None and (
            not self.log or self.log[-1][1:3] != (plan.mode, plan.status)
        )
        if changed:
            goal = None if plan.goal is None else [round(float(v), 2) for v in plan.goal]
            self.log.append((round(float(snap.t), 1), plan.mode, plan.status, goal))


def _picture(out: Path, result: Any, seen: _EndState) -> None:
    """Write the end state of one run (:func:`end_state_picture`) to ``out``."""
    import cv2

    from robot.bench.explore_picture import end_state_picture
    from robot.mapping.free_space import FreeSpace
    from robot.mapping.walls import WallModel

    snap = seen.snap
    world = result.assembly.world
    free = None if snap is None else snap.layers.get("free_space")
    if world is None or not isinstance(free, FreeSpace):
        print(f"no end-state picture for {out.name}: no free space")
        return
    walls = snap.layers.get("walls")
    cfg = result.assembly.config
    img = end_state_picture(
        world,
        free,
        radius=cfg.body.radius,
        body_height=cfg.body.height,
        path=np.array(seen.path, dtype=np.float64).reshape(-1, 2),
        walls=walls if isinstance(walls, WallModel) else None,
        frontiers=seen.frontiers,
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), img):
        print(f"could not write {out}")
    lines = [f"{t:8.1f}  {mode:<8} {status}  goal {goal}" for t, mode, status, goal in seen.log]
    out.with_suffix(".log").write_text("\n".join(lines) + "\n", encoding="utf-8")


def _bars(runs: list[tuple[WorldRun, int]], reports: list[dict[str, Any]]) -> bool:
    """Print the quality bars of issue 3; True when all that apply hold."""
    print()
    verdicts: list[tuple[str, bool]] = []
    for (wr, seed), r in zip(runs, reports, strict=True):
        if wr.min_coverage is None:
            continue
        tag = f"{wr.name} seed {seed}"
        verdicts.append(
            (f"{tag}: collisions {r.get('collisions')} == 0", r.get("collisions", 1) == 0)
        )
        cov = r.get("coverage", 0.0)
        verdicts.append((f"{tag}: coverage {cov:.3f} >= {wr.min_coverage}", cov >= wr.min_coverage))
        if wr.name == "hallway":
            false = r.get("free_space_false_m2", 1e9)
            verdicts.append((f"{tag}: free_space_false_m2 {false:.2f} < 0.5", false < 0.5))
            prec = r.get("edge_match_precision") or 0.0
            verdicts.append((f"{tag}: edge_match_precision {prec:.3f} >= 0.95", prec >= 0.95))
            for key in ("door_precision", "door_recall"):
                v = r.get(key)
                verdicts.append((f"{tag}: {key} {v} >= 0.8", v is not None and v >= 0.8))
            sp = r.get("spine_error_cm_median")
            verdicts.append((f"{tag}: spine_error_cm_median {sp} < 5", sp is not None and sp < 5.0))
        rtf = r.get("real_time_factor") or 0.0
        verdicts.append(
            (f"{tag}: real_time_factor {rtf:.1f} >= 10 (machine-dependent)", rtf >= 10.0)
        )
    for text, ok in verdicts:
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    return all(ok for _, ok in verdicts)
