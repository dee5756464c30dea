"""``launch.py base-check`` against the emulated Create 2."""

from __future__ import annotations

import argparse
import json

import pytest

from robot.hardware import create2_protocol as oi
from robot.hardware.base_check import add_base_check_args, run_base_check
from robot.hardware.create2_emulator import Create2Emulator


def _args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_base_check_args(parser)
    return parser.parse_args(argv)


def test_json_report_after_driving(
    emulator: Create2Emulator, capsys: pytest.CaptureFixture[str]
) -> None:
    code = run_base_check(
        _args(["--port", emulator.port, "--seconds", "1.2", "--json", "--countdown", "0"])
    )
    out = capsys.readouterr()
    report = json.loads(out.out)  # exactly one JSON object on stdout
    assert code == 0 and report["ok"]
    assert "WARNING" in out.err and "MOVE" in out.err
    for key in (
        "mode",
        "battery_mah",
        "capacity_mah",
        "voltage_mv",
        "left_mm",
        "right_mm",
        "frames_ok",
        "frames_corrupt",
    ):
        assert key in report
    assert report["mode"] == "safe" and report["final_mode"] == "passive"
    assert set(report["bumps"]) == {"left", "right", "wheel_drop_left", "wheel_drop_right"}
    assert set(report["pose"]) == {"x", "y", "theta"}
    true_l, true_r = emulator.true_travel_mm()
    assert report["left_mm"] == pytest.approx(true_l, abs=1.0)
    assert report["right_mm"] == pytest.approx(true_r, abs=1.0)
    assert report["drove"] and report["frames_ok"] > 20 and report["frames_corrupt"] == 0
    # Left stopped and in Passive mode.
    assert emulator.wheel_speeds() == (0, 0) and emulator.mode == oi.MODE_PASSIVE
    assert any(c.opcode == oi.DRIVE_DIRECT for c in emulator.received())


def test_no_drive_never_moves(
    emulator: Create2Emulator, capsys: pytest.CaptureFixture[str]
) -> None:
    code = run_base_check(_args(["--port", emulator.port, "--no-drive", "--seconds", "0.2"]))
    text = capsys.readouterr().out
    assert code == 0 and "mode safe" in text and "passive mode" in text
    drives = [c for c in emulator.received() if c.opcode == oi.DRIVE_DIRECT]
    assert all(c.data == bytes(4) for c in drives)  # only stop commands
    assert emulator.true_travel_mm() == (0.0, 0.0)


def test_bump_stops_the_pattern(
    emulator: Create2Emulator, capsys: pytest.CaptureFixture[str]
) -> None:
    emulator.press_bumpers(True, False)
    code = run_base_check(_args(["--port", emulator.port, "--json", "--countdown", "0"]))
    report = json.loads(capsys.readouterr().out)
    assert code == 1 and "bump" in report["aborted"] and report["bumps"]["left"]
    assert emulator.true_travel_mm() == (0.0, 0.0)


def test_builtin_emulator(capsys: pytest.CaptureFixture[str]) -> None:
    code = run_base_check(_args(["--emulator", "--seconds", "0.8", "--json", "--countdown", "0"]))
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and report["drove"] and report["frames_ok"] > 10


def test_unknown_port_is_a_message(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_base_check(_args(["--port", "/dev/no-such-create2", "--no-drive"])) == 2
    err = capsys.readouterr().err
    assert "base.create2.port" in err and "no-such-create2" in err
