"""Status text, event log and camera images (no browser)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from app.panels import as_rgb, events_markdown, status_markdown
from robot.core.camera import TrinocularHead
from robot.core.geometry import SE2
from robot.core.messages import Bumpers
from robot.mapping.walls import WallMapper
from robot.perception.visual_compass import CompassTurn
from robot.runtime.commands import EStop, ManualDrive
from robot.runtime.snapshot import Event
from tests.mapping.support import make_matches


def test_status_before_the_first_tick() -> None:
    assert "Waiting" in status_markdown(None)
    text = status_markdown(None, problem="the robot loop stopped: boom")
    assert "Problem:** the robot loop stopped: boom" in text


def test_status_shows_pose_speed_time_health_and_safety(assembly) -> None:
    robot = assembly.robot
    robot.tick(0.0)
    robot.commands.put(ManualDrive(1.0, 0.0))
    for k in range(1, 6):  # within the command's lifetime (limits.command_ttl)
        snap = robot.tick(k * 0.05)
    text = status_markdown(snap)
    o = snap.base.odom
    assert f"x {o.x:.2f} m" in text and o.x > 0.0
    assert "True pose (sim)" in text
    assert "Mode:** manual" in text
    assert "Battery:** 2000 / 2696 mAh" in text
    assert "robot time" in text and "real time" in text
    assert "Base:** ok" in text and "Cameras:** ok" in text
    assert "Safety:**" in text
    assert "bumper hits" in text


def test_status_shows_the_wall_model_pose_and_the_feature_compass(assembly, config) -> None:
    snap = assembly.robot.tick(0.0)
    head = TrinocularHead.from_config(config.rig)
    walls = WallMapper(config.mapping.walls, head).update(
        make_matches(head, [[1.0, 0.3], [1.2, -0.3]]), SE2(1.5, -0.25, 0.5), 0.0
    )
    assert "Pose (wall model)" not in status_markdown(snap)
    turn = CompassTurn(0.3, math.radians(0.25), 1e-6, 40, 55, 210)
    text = status_markdown(dataclasses.replace(snap, layers={"walls": walls, "compass": turn}))
    assert "Pose (wall model):** x 1.50 m, y -0.25 m, heading 28.6°" in text
    assert "Feature compass:** turn error +0.25° (40 pairs of 55 tracked, 210 features)" in text
    none = dataclasses.replace(turn, turn=None, pairs=0)
    text = status_markdown(dataclasses.replace(snap, layers={"compass": none}))
    assert "Feature compass:** no measurement (0 pairs of 55 tracked, 210 features)" in text


def test_status_shows_estop_and_bumpers(assembly) -> None:
    robot = assembly.robot
    robot.tick(0.0)
    robot.commands.put(EStop(True))
    snap = robot.tick(0.05)
    text = status_markdown(snap)
    assert "E-STOP ENGAGED" in text
    assert "E-stop engaged" in text  # the safety layer's stop reason
    bumped = dataclasses.replace(
        snap, base=dataclasses.replace(snap.base, bumpers=Bumpers(True, False))
    )
    assert "PRESSED (left)" in status_markdown(bumped)


def test_events_newest_first_with_warnings_in_bold_and_text_escaped() -> None:
    events = (
        Event(1.0, "info", "robot started"),
        Event(2.0, "warning", "bumper hit *x*"),
        Event(3.0, "info", "<b>tag</b> [link](http://x)"),
    )
    text = events_markdown(events)
    lines = text.split("  \n")
    assert "tag" in lines[0] and "robot started" in lines[2]
    assert lines[1].startswith("**") and "\\*x\\*" in lines[1]
    assert "<b>" not in text and "\\[link\\]" in text
    assert events_markdown(()) == "No events yet."
    assert (
        len(
            events_markdown(tuple(Event(i, "info", str(i)) for i in range(20)), shown=5).split(
                "  \n"
            )
        )
        == 5
    )


def test_as_rgb_converts_grey_colour_and_missing_images() -> None:
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)
    rgb = as_rgb(grey, (3, 4), 1.0, "x")
    assert rgb.shape == (3, 4, 3) and (rgb[..., 0] == grey).all() and (rgb[..., 2] == grey).all()
    colour = np.zeros((3, 4, 3), np.uint8)
    assert as_rgb(colour, (3, 4), 1.0, "x").shape == (3, 4, 3)
    card = as_rgb(None, (40, 60), 1.0, "no top camera")
    assert card.shape == (40, 60, 3) and card.dtype == np.uint8
    assert as_rgb(grey, (3, 4), 2.0, "x").shape == (6, 8, 3)
    with pytest.raises(ValueError, match="as_rgb"):
        as_rgb(np.zeros((3, 4, 2), np.uint8), (3, 4), 1.0, "x")


def test_status_shows_the_task_status_and_exploration_progress(assembly) -> None:
    snap = assembly.robot.tick(0.0)
    exploring = dataclasses.replace(snap, mode="explore", task_status="moving to a *frontier*")
    text = status_markdown(exploring, progress="12.3 m² explored, coverage 45.0 %")
    assert "**Mode:** explore  \n" in text
    assert "**Task status:** moving to a \\*frontier\\*" in text
    assert "**Exploration:** 12.3 m² explored, coverage 45.0 %" in text
    plain = status_markdown(snap)
    assert "Task status" not in plain and "Exploration" not in plain


def test_as_rgb_draws_annotations_on_a_copy_before_scaling() -> None:
    colour = np.zeros((4, 6, 3), np.uint8)
    seen: list[tuple[int, ...]] = []

    def mark(img) -> None:
        seen.append(img.shape)
        img[1, 2] = (255, 0, 0)

    out = as_rgb(colour, (4, 6), 2.0, "x", [mark])
    assert seen == [(4, 6, 3)]  # drawn at the sensor's size
    assert out.shape == (8, 12, 3) and out[2:4, 4:6, 0].max() > 0
    assert not colour.any()  # the sensor image is untouched
