"""Headless runs: the CLI, the report, and determinism."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from robot.core.config import load_config
from robot.runtime.headless import comparable, run_headless

REPO = Path(__file__).resolve().parents[2]


def _quick_config(**extra: object):
    # Edge and dense stereo stages are measured elsewhere; these tests are
    # about the loop, the report and determinism.
    overrides = {"sim.seed": 4, **extra}
    return load_config(overrides=overrides)


def test_report_has_the_required_keys() -> None:
    report = run_headless(_quick_config(), task="drive", duration=8.0).report
    for key in (
        "sim_seconds",
        "wall_seconds",
        "real_time_factor",
        "distance_m",
        "collisions",
        "bumper_hits",
        "config",
    ):
        assert key in report, key
    assert report["sim_seconds"] == pytest.approx(8.0)
    assert report["distance_m"] > 0.5
    assert report["config"]["sim"]["seed"] == 4
    json.dumps(report)  # JSON-ready


def test_same_seed_same_report() -> None:
    a = run_headless(_quick_config(), task="drive", duration=6.0).report
    b = run_headless(_quick_config(), task="drive", duration=6.0).report
    assert comparable(a) == comparable(b)


def test_different_seed_different_noise() -> None:
    a = run_headless(_quick_config(), task="drive", duration=6.0).report
    b = run_headless(_quick_config(**{"sim.seed": 5}), task="drive", duration=6.0).report
    assert a["final_pose"]["odom"] != b["final_pose"]["odom"]


def test_blind_drive_never_passes_through_walls() -> None:
    # The scripted drive does not look: it bumps into walls, and the bumpers
    # and the body's collisions must stop it every time.
    result = run_headless(_quick_config(), task="drive", duration=60.0)
    sim_base = result.assembly.extras["sim_base"]
    assert result.report["bumper_hits"] >= 1
    assert sim_base.body.clearance((sim_base.true_pose.x, sim_base.true_pose.y)) >= (
        result.assembly.config.body.radius - 1e-6
    )


def test_cli_writes_report(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    proc = subprocess.run(
        [
            sys.executable,
            str(REPO / "launch.py"),
            "--headless",
            "--world",
            "reception",
            "--duration",
            "4",
            "--seed",
            "2",
            "--report",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    assert report["world"] == "reception" and report["seed"] == 2
    assert report["sim_seconds"] == pytest.approx(4.0)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--world", "nowhere"], "nowhere"),
        (["--set", "limits.max_speed=-1"], "limits.max_speed"),
        (["--set", "limits.top_speed=1"], "limits.top_speed: unknown key"),
        (["--start", "1,2"], "--start"),
    ],
)
def test_cli_bad_input_is_one_clear_line(tmp_path: Path, args: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, str(REPO / "launch.py"), "--headless", "--duration", "1", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
