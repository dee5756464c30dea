"""The world file loader (robot/sim/worldfile.py): good files and every kind of bad one."""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from robot.core.errors import InputError, WorldError
from robot.core.geometry import SE2
from robot.sim.worldfile import builtin_worlds, load_world


def good() -> dict[str, Any]:
    """A small valid world: an 8 x 5 m room, a stub wall, two doors, a pillar, a table,
    a group of two people and a home base."""
    person = {"skin": [200, 150, 120], "shirt": [30, 60, 120], "trousers": [40, 40, 40]}
    return {
        "name": "test",
        "description": "a test room",
        "ceiling_height": 2.5,
        "floor": {"texture": "tiles", "grey": 120, "rgb": [150, 140, 125], "seed": 1},
        "ceiling": {"texture": "panels", "grey": 200},
        "surfaces": {
            "wall": {"texture": "posters", "grey": 180, "rgb": [200, 190, 170], "seed": 3},
            "door": {"texture": "door", "grey": 70},
        },
        "start": [1.0, 1.0, 90.0],
        "home": {"pose": [1.0, 3.0, 0.0], "size": [0.7, 0.7]},
        "walls": [
            {
                "name": "outer",
                "points": [[0, 0], [8, 0], [8, 5], [0, 5]],
                "closed": True,
                "surface": "wall",
            },
            {
                "name": "stub",
                "points": [[5, 5], [5, 3.8], [6.2, 3.8]],
                "thickness": 0.12,
                "height": 2.2,
                "surface": {"like": "wall", "seed": 9},
            },
        ],
        "doors": [
            {
                "name": "d1",
                "wall": "outer",
                "offset": 2.0,
                "width": 0.9,
                "height": 2.0,
                "open_deg": 0,
                "hinge": "start",
                "surface": "door",
            },
            {
                "name": "d2",
                "wall": "stub",
                "offset": 0.1,
                "width": 0.9,
                "height": 2.0,
                "open_deg": -90,
                "hinge": "end",
                "surface": "door",
            },
        ],
        "pillars": [
            {
                "name": "p1",
                "center": [6.5, 1.5],
                "radius": 0.3,
                "surface": {"texture": "plain", "grey": 230},
            }
        ],
        "boxes": [
            {
                "name": "table",
                "kind": "table",
                "center": [3.0, 2.5],
                "size": [1.2, 0.8],
                "yaw_deg": 30,
                "height": 0.75,
                "surface": {"like": "wall", "seed": 9},
                "top": {"texture": "wood", "grey": 140},
            }
        ],
        "groups": [
            {
                "name": "g1",
                "people": [
                    {"name": "ann", "position": [4.6, 1.5], **person},
                    {
                        "name": "bob",
                        "position": [5.5, 1.5],
                        "facing_deg": 10,
                        "height": 1.8,
                        **person,
                    },
                ],
            }
        ],
    }


def write(tmp_path: Path, data: Any, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


# --------------------------------------------------------------------------- good files


def test_good_file_loads_with_everything_derived(tmp_path: Path) -> None:
    w = load_world(str(write(tmp_path, good(), "room.yaml")))
    assert w.name == "test" and w.source == str(tmp_path / "room.yaml")
    assert w.start == SE2(1.0, 1.0, math.radians(90.0))
    assert [x.name for x in w.walls] == ["outer", "stub"]
    outer = w.wall("outer")
    assert outer.points.shape == (5, 2) and np.allclose(outer.points[0], outer.points[-1])
    assert outer.height == 2.5 and outer.thickness == 0.1  # defaults: ceiling, 0.1 m
    assert w.wall("stub").surface.seed == 9 and w.wall("stub").surface.texture == "posters"
    d1, d2 = w.door("d1"), w.door("d2")
    assert d1.hinge == (2.0, 0.0) and d1.closed_angle == pytest.approx(0.0)
    assert d1.thickness == 0.04 and not d1.is_open
    # d2 sits on the stub's first segment (running -y), hinged at its far jamb.
    assert d2.hinge == pytest.approx((5.0, 4.0))
    assert d2.closed_angle == pytest.approx(math.pi / 2)
    assert d2.gap_segment() == pytest.approx(np.array([[5.0, 4.0], [5.0, 4.9]]))
    # Swung -90 deg (to the right of the wall's -y direction = -x).
    assert d2.leaf_segment()[1] == pytest.approx(np.array([4.1, 4.0]))
    assert w.boxes[0].yaw == pytest.approx(math.radians(30)) and w.boxes[0].top is not None
    assert w.home is not None and w.home.size == (0.7, 0.7)
    ann, bob = w.people
    assert ann.group == bob.group == "g1"
    assert ann.facing == pytest.approx(0.0)  # towards the group's centre
    assert bob.facing == pytest.approx(math.radians(10)) and bob.height == 1.8
    assert w.groups() == {"g1": (ann, bob)}
    assert w.floor.rgb == (150, 140, 125) and w.ceiling.rgb == (200, 200, 200)


def test_people_and_the_start_may_stand_in_a_doorway(tmp_path: Path) -> None:
    data = good()
    data["doors"][0]["open_deg"] = 90  # d1 swings into the room: its doorway is free
    data["groups"][0]["people"][0]["position"] = [2.45, 0.25]  # in d1's doorway
    data["start"] = [2.45, 0.0, 90.0]
    w = load_world(str(write(tmp_path, data)))
    assert w.people[0].position == (2.45, 0.25) and w.start.x == 2.45


def test_start_override(tmp_path: Path) -> None:
    path = write(tmp_path, good())
    w = load_world(str(path), start=SE2(7.0, 1.0, 0.5))
    assert w.start == SE2(7.0, 1.0, 0.5)
    with pytest.raises(WorldError, match=r"start \(override\): \(3, 2.5\) lies inside table"):
        load_world(str(path), start=SE2(3.0, 2.5, 0.0))


def test_builtin_names() -> None:
    assert {"hallway", "office", "reception"} <= set(builtin_worlds())
    w = load_world("reception")
    assert w.name == "reception" and w.source.endswith("reception.yaml")


def test_unknown_world_and_non_yaml(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match=r"^nowhere: no such world: not a built-in world"):
        load_world("nowhere")
    other = tmp_path / "world.txt"
    other.write_text("name: x")
    with pytest.raises(WorldError, match=r"world\.txt: expected a world \.yaml file"):
        load_world(str(other))


# --------------------------------------------------------------------------- bad files


def _set(path: list[Any], value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(d: dict[str, Any]) -> None:
        node: Any = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return edit


def _del(path: list[Any]) -> Callable[[dict[str, Any]], None]:
    def edit(d: dict[str, Any]) -> None:
        node: Any = d
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]

    return edit


BAD: list[tuple[str, Callable[[dict[str, Any]], None], str, str]] = [
    ("unknown top key", _set(["colour"], 3), "", "unknown key 'colour'"),
    (
        "unknown wall key",
        _set(["walls", 0, "colour"], 3),
        "walls[0] (outer)",
        "unknown key 'colour'",
    ),
    (
        "missing door width",
        _del(["doors", 0, "width"]),
        "doors[0] (d1)",
        "missing required key 'width'",
    ),
    (
        "missing wall surface",
        _del(["walls", 1, "surface"]),
        "walls[1] (stub)",
        "missing required key 'surface'",
    ),
    ("missing start", _del(["start"]), "", "missing required key 'start'"),
    (
        "wrong type",
        _set(["walls", 1, "height"], "tall"),
        "walls[1] (stub)",
        "height: expected a number, got a string ('tall')",
    ),
    (
        "bool for number",
        _set(["pillars", 0, "radius"], True),
        "pillars[0] (p1)",
        "radius: expected a number, got a boolean",
    ),
    (
        "bad point",
        _set(["walls", 1, "points", 1], [5, "x"]),
        "walls[1] (stub)",
        "points[1][1]: expected a number",
    ),
    (
        "wall with one point",
        _set(["walls", 1, "points"], [[5, 5]]),
        "walls[1] (stub)",
        "a wall needs at least 2 points, got 1",
    ),
    (
        "zero-length segment",
        _set(["walls", 1, "points"], [[5, 5], [5, 5], [5, 4]]),
        "walls[1] (stub)",
        "points[1] repeats points[0]",
    ),
    (
        "door wider than its segment",
        _set(["doors", 1, "width"], 1.6),
        "doors[1] (d2)",
        "width 1.6 m exceeds the 1.2 m wall segment it sits on",
    ),
    (
        "door running past its segment",
        _set(["doors", 1, "offset"], 0.5),
        "doors[1] (d2)",
        "runs past the end of its wall segment",
    ),
    (
        "door past the wall's end",
        _set(["doors", 1, "offset"], 3.0),
        "doors[1] (d2)",
        "offset 3 m is past the end of wall stub (2.4 m long)",
    ),
    (
        "door on a missing wall",
        _set(["doors", 0, "wall"], "nope"),
        "doors[0] (d1)",
        "wall 'nope' does not exist",
    ),
    (
        "door taller than its wall",
        _set(["doors", 1, "height"], 2.4),
        "doors[1] (d2)",
        "height 2.4 m exceeds the 2.2 m height of wall stub",
    ),
    (
        "door opening too far",
        _set(["doors", 0, "open_deg"], 150),
        "doors[0] (d1)",
        "open_deg: must be <= 120",
    ),
    (
        "bad hinge",
        _set(["doors", 0, "hinge"], "left"),
        "doors[0] (d1)",
        "hinge: must be 'start' or 'end'",
    ),
    (
        "overlapping doors",
        _set(
            ["doors", 1],
            {
                "name": "d3",
                "wall": "outer",
                "offset": 2.5,
                "width": 0.9,
                "height": 2.0,
                "open_deg": 0,
                "hinge": "start",
                "surface": "door",
            },
        ),
        "doors[1] (d3)",
        "overlaps door d1 on wall outer",
    ),
    (
        "person inside a wall",
        _set(["groups", 0, "people", 0, "position"], [0.1, 1.5]),
        "groups[0] (g1).people[0] (ann)",
        "stands inside wall outer",
    ),
    (
        "person inside a pillar",
        _set(["groups", 0, "people", 0, "position"], [6.5, 1.7]),
        "groups[0] (g1).people[0] (ann)",
        "stands inside pillar p1",
    ),
    (
        "person inside a box",
        _set(["groups", 0, "people", 0, "position"], [3.0, 2.5]),
        "groups[0] (g1).people[0] (ann)",
        "stands inside table table",
    ),
    (
        "person in a door leaf",
        _set(["groups", 0, "people", 0, "position"], [4.5, 4.1]),
        "groups[0] (g1).people[0] (ann)",
        "stands inside door d2",
    ),
    (
        "overlapping people",
        _set(["groups", 0, "people", 1, "position"], [4.9, 1.5]),
        "groups[0] (g1).people[1] (bob)",
        "overlaps person ann (centres 0.30 m apart",
    ),
    (
        "empty group",
        _set(["groups", 0, "people"], []),
        "groups[0] (g1)",
        "people: expected a non-empty list",
    ),
    (
        "start inside a box",
        _set(["start"], [3.0, 2.5, 0.0]),
        "start",
        "(3, 2.5) lies inside table table",
    ),
    ("start inside a pillar", _set(["start"], [6.5, 1.5, 0.0]), "start", "lies inside pillar p1"),
    (
        "start outside the walls' thickness",
        _set(["start"], [0.02, 2.0, 0.0]),
        "start",
        "lies inside wall outer",
    ),
    ("home inside a box", _set(["home", "pose"], [3.0, 2.5, 0.0]), "home", "lies inside"),
    (
        "duplicate wall names",
        _set(["walls", 1, "name"], "outer"),
        "walls[1] (outer)",
        "duplicate name 'outer' (also used by walls[0] (outer))",
    ),
    (
        "door named like a pillar",
        _set(["doors", 0, "name"], "p1"),
        "pillars[0] (p1)",
        "duplicate name 'p1' (also used by doors[0] (p1))",
    ),
    (
        "duplicate person names",
        _set(["groups", 0, "people", 1, "name"], "ann"),
        "groups[0] (g1).people[1] (ann)",
        "duplicate name 'ann' (also used by groups[0] (g1).people[0] (ann))",
    ),
    (
        "unknown texture",
        _set(["surfaces", "wall", "texture"], "stucco"),
        "surfaces.wall",
        "unknown texture 'stucco'",
    ),
    (
        "rgb out of range",
        _set(["surfaces", "wall", "rgb"], [300, 0, 0]),
        "surfaces.wall",
        "rgb[0]: must be in 0..255, got 300",
    ),
    ("grey out of range", _set(["floor", "grey"], 300), "floor", "grey: must be <= 255"),
    (
        "unknown surface name",
        _set(["walls", 0, "surface"], "nope"),
        "walls[0] (outer)",
        "surface: unknown surface 'nope'",
    ),
    (
        "unknown box kind",
        _set(["boxes", 0, "kind"], "sofa"),
        "boxes[0] (table)",
        "kind: must be one of",
    ),
    (
        "negative box size",
        _set(["boxes", 0, "size"], [1.0, -1.0]),
        "boxes[0] (table)",
        "size: both sides must be > 0",
    ),
    ("walls not a list", _set(["walls"], {"a": 1}), "walls", "expected a list, got a mapping"),
]


@pytest.mark.parametrize(("what", "edit", "item", "problem"), BAD, ids=[b[0] for b in BAD])
def test_bad_world_names_file_and_item(
    tmp_path: Path, what: str, edit: Callable[[dict[str, Any]], None], item: str, problem: str
) -> None:
    data = copy.deepcopy(good())
    edit(data)
    path = write(tmp_path, data)
    with pytest.raises(WorldError) as info:
        load_world(str(path))
    msg = str(info.value)
    prefix = f"{path}: {item}: " if item else f"{path}: "
    assert msg.startswith(prefix), msg
    assert problem in msg, msg
    assert isinstance(info.value, InputError)


def test_open_leaf_into_a_wall_is_named(tmp_path: Path) -> None:
    data = good()
    data["doors"][0].update(offset=0.2, open_deg=120)  # swings back through the west wall
    path = write(tmp_path, data)
    with pytest.raises(
        WorldError,
        match=r"doors\[0\] \(d1\): open leaf \(120 deg\) runs into "
        r"wall outer",
    ):
        load_world(str(path))


@pytest.mark.parametrize(
    ("text", "item", "problem"),
    [
        ("name: x\nwalls: [[1, 2\n", "line 3", "not valid YAML"),
        ("name: a\nname: b\n", "line 2", "key 'name' given twice"),
        ("- 1\n- 2\n", "", "expected a mapping of world sections, got a list of 2"),
        ("", "", "expected a mapping of world sections, got nothing (null)"),
    ],
)
def test_bad_yaml(tmp_path: Path, text: str, item: str, problem: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(WorldError) as info:
        load_world(str(path))
    msg = str(info.value)
    assert msg.startswith(f"{path}: {item}" if item else f"{path}: "), msg
    assert problem in msg


def test_unreadable_file(tmp_path: Path) -> None:
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(WorldError, match="binary.yaml: cannot read"):
        load_world(str(path))
