"""Helpers for the app tests: a small world built in code, a robot on the
fakes, and a minimal viser protocol client (a 'page' without a browser).

The protocol client lets tests act exactly like another browser tab would:
it connects to the server's websocket, receives the GUI it is given, and
can send any message, including forged ones.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import msgspec
import numpy as np
import viser
import viser._messages as vm
import websockets.sync.client
import zstandard

from app.controls import (
    DRIVE_BUTTONS,
    REFILL_LABEL,
    SET_HOME_LABEL,
    STOP_LABEL,
    STOP_TASK_LABEL,
    TOKEN_LABEL,
)
from app.server import RobotApp
from robot.core.camera import Rig
from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.gridmap import GridMap
from robot.runtime.build import Assembly
from robot.runtime.pipeline import Pipeline
from robot.runtime.robot import Robot
from robot.sim.world import Box, Door, HomeBase, Person, Pillar, Surface, Wall, World
from tests.fakes import FakeBase, FakeCameras

TOKEN = "test-token-3f9a"
"""The control token of the apps in these tests."""


def _door(
    wall: Wall, name: str, offset: float, width: float, open_deg: float, hinge_at_start: bool = True
) -> Door:
    """A door with the hinge and closed angle derived as the world loader does."""
    a, b = wall.points[0], wall.points[1]
    u = (b - a) / np.linalg.norm(b - a)
    near = a + u * offset
    far = a + u * (offset + width)
    angle = math.atan2(u[1], u[0])
    hinge = near if hinge_at_start else far
    closed = angle if hinge_at_start else angle + math.pi
    return Door(
        name,
        wall.name,
        offset,
        width,
        2.0,
        open_deg,
        hinge_at_start,
        Surface("door", 90.0, (120, 80, 50)),
        hinge=(float(hinge[0]), float(hinge[1])),
        closed_angle=closed,
    )


def small_world() -> World:
    """An 8 x 6 m room with a door, a pillar, furniture, two people, a home base."""
    wall_s = Surface("posters", 170.0, (200, 195, 185))
    outer = Wall(
        "outer", np.array([[0.0, 0.0], [8.0, 0.0], [8.0, 6.0], [0.0, 6.0], [0.0, 0.0]]), 2.5, wall_s
    )
    inner = Wall(
        "inner", np.array([[5.0, 0.0], [5.0, 6.0]]), 2.5, Surface("brick", 120.0, (170, 90, 70))
    )
    door = _door(inner, "d1", 2.0, 0.9, 70.0)
    return World(
        name="test room",
        source="tests/app/support.py",
        start=SE2(2.0, 3.0, 0.0),
        walls=(outer, inner),
        doors=(door,),
        pillars=(Pillar("p1", (3.5, 4.5), 0.2, 2.5, Surface("plain", 240.0, (245, 245, 245))),),
        boxes=(
            Box(
                "t1",
                "table",
                (1.5, 1.2),
                (1.2, 0.8),
                0.3,
                0.75,
                Surface("wood", 100.0, (140, 100, 60)),
                top=Surface("plain", 200.0, (220, 220, 210)),
            ),
            Box(
                "c1",
                "display_case",
                (6.5, 4.5),
                (1.0, 0.5),
                0.0,
                1.0,
                Surface("glass", 200.0, (180, 210, 230)),
            ),
        ),
        people=(
            Person("alice", (6.5, 1.5), "g1"),
            Person("bob", (7.0, 2.0), "g1", shirt=(150, 30, 30)),
        ),
        home=HomeBase(SE2(1.0, 5.0, -math.pi / 2.0)),
    )


def map_world(shape: tuple[int, int] = (60, 80), resolution: float = 0.05) -> World:
    """A world made of grid cells: an outer ring of solid cells and a block."""
    cells = np.zeros(shape, dtype=np.int8)
    cells[:2, :] = cells[-2:, :] = 100
    cells[:, :2] = cells[:, -2:] = 100
    cells[20:30, 30:50] = 100
    cells[40:, 60:] = -1  # unknown counts as solid
    grid = GridMap(cells, resolution, (-1.0, -1.5, 0.0))
    return World(
        name="grid room", source="tests/app/map.yaml", start=SE2(0.5, 0.0, 0.0), solid=grid
    )


class FakeTruth:
    """Ground truth for a FakeBase robot: its pose placed at the world's start."""

    def __init__(self, base: FakeBase, start: SE2) -> None:
        self._base = base
        self._start = start
        self.refills = 0

    def true_pose(self) -> SE2:
        return self._start @ self._base.pose

    def true_distance_m(self) -> float:
        return 0.0

    def contacts(self) -> int:
        return 0

    def refill_tray(self) -> None:
        self.refills += 1


def fake_assembly(
    config: Config,
    world: World | None = None,
    *,
    truth: bool = True,
    pipeline: Pipeline | None = None,
) -> Assembly:
    """A Robot on FakeBase/FakeCameras, with ``world`` (and fake truth) for display."""
    base = FakeBase(config)
    cameras = FakeCameras(config)
    sim_truth = FakeTruth(base, world.start) if (truth and world is not None) else None
    robot = Robot(
        config,
        base,
        cameras,
        pipeline=pipeline,
        truth=sim_truth,
        tasks={"drive": _idle_task_factory},
    )
    return Assembly(
        robot,
        config,
        Rig.from_config(config.rig),
        world,
        True,
        extras={"fake_base": base, "fake_truth": sim_truth},
    )


class FakeStage:
    """A pipeline stage whose output is ``make(frames, base)``: constructed
    messages in the place of a real stage's."""

    def __init__(self, name: str, make: Callable[[Any, Any], Any]) -> None:
        self.name = name
        self.cameras: tuple[str, ...] = ()
        self._make = make

    def run(self, frames: Any, base: Any, t: float, layers: Any) -> Any:
        del t, layers
        return self._make(frames, base)

    def reset(self) -> None:
        pass


def _idle_task_factory() -> Any:
    from robot.core.messages import VelocityCommand
    from robot.runtime.tasks import TaskOutput

    class Idle:
        name = "drive"

        def update(self, inputs: Any) -> TaskOutput:
            del inputs
            return TaskOutput(VelocityCommand(0.0, 0.0), "idle test task")

    return Idle()


def wait_until(predicate: Callable[[], Any], timeout: float = 10.0, what: str = "condition") -> Any:
    """Poll ``predicate`` until it returns something truthy (or fail after ``timeout``)."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


# --------------------------------------------------------------------------- protocol client


def decode_frame(data: bytes) -> list[dict[str, Any]]:
    """Messages of one server->client websocket frame (viser 1.1 wire format)."""
    inner_size = int.from_bytes(data[0:8], "little")
    compressed_size = int.from_bytes(data[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(
        data[16 : 16 + compressed_size], max_output_size=inner_size
    )
    return list(msgspec.msgpack.decode(inner)["messages"])


class ProtocolClient:
    """A viser page without a browser: receives the GUI, sends raw messages."""

    def __init__(self, port: int) -> None:
        self._ws = websockets.sync.client.connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,
            open_timeout=10,
        )
        self._lock = threading.Lock()
        self.gui: dict[str, dict[str, Any]] = {}
        """GUI elements this page has, by uuid (the create messages)."""
        self._closed = False
        self._thread = threading.Thread(target=self._receive, daemon=True)
        self._thread.start()
        # A page counts as connected once it reports its camera.
        self.send(
            vm.ViewerCameraMessage(
                wxyz=(1.0, 0.0, 0.0, 0.0),
                position=(0.0, 0.0, 5.0),
                fov=1.0,
                near=0.01,
                far=100.0,
                image_height=480,
                image_width=640,
                look_at=(0.0, 0.0, 0.0),
                up_direction=(0.0, 0.0, 1.0),
            )
        )

    def _receive(self) -> None:
        try:
            for data in self._ws:
                if not isinstance(data, bytes):
                    continue
                for msg in decode_frame(data):
                    self._handle(msg)
        except websockets.exceptions.ConnectionClosed:
            pass

    def _handle(self, msg: dict[str, Any]) -> None:
        kind = msg.get("type", "")
        with self._lock:
            if (
                kind.startswith("Gui")
                and kind.endswith("Message")
                and "props" in msg
                and "uuid" in msg
            ):
                self.gui[msg["uuid"]] = msg
            elif kind == "GuiRemoveMessage":
                self.gui.pop(msg["uuid"], None)
            elif kind == "GuiUpdateMessage" and msg.get("uuid") in self.gui:
                self.gui[msg["uuid"]].setdefault("props", {}).update(msg.get("updates", {}))

    def send(self, message: vm.Message) -> None:
        self._ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))

    def elements(self, kind: str) -> dict[str, str]:
        """label -> uuid of this page's elements of one type (e.g. 'GuiButtonMessage')."""
        with self._lock:
            return {
                str(m["props"].get("label")): uuid
                for uuid, m in self.gui.items()
                if m["type"] == kind
            }

    def buttons(self) -> dict[str, str]:
        return self.elements("GuiButtonMessage")

    def type_text(self, label: str, text: str) -> None:
        """Set the text field ``label`` as typing into it would."""
        uuid = wait_until(lambda: self.elements("GuiTextMessage").get(label), what=label)
        self.send(vm.GuiUpdateMessage(uuid, {"value": text}))

    def click(self, uuid: str) -> None:
        self.send(vm.GuiUpdateMessage(uuid, {"value": True}))

    def hold(self, uuid: str, frequency: float = 10.0) -> None:
        """One hold tick of a button (a browser sends these at ``frequency``)."""
        self.send(vm.GuiButtonHoldMessage(uuid, frequency))

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._ws.close()
            self._thread.join(timeout=5.0)


# --------------------------------------------------------------------------- pages of an app


ROBOT_BUTTONS = {b.label for b in DRIVE_BUTTONS} | {
    STOP_LABEL,
    SET_HOME_LABEL,
    REFILL_LABEL,
    STOP_TASK_LABEL,
}


def connect(app: RobotApp) -> ProtocolClient:
    """A page connected to ``app`` (it has received its token field)."""
    page = ProtocolClient(app.port)
    wait_until(lambda: TOKEN_LABEL in page.elements("GuiTextMessage"), what="the token field")
    return page


def unlock(app: RobotApp, page: ProtocolClient) -> dict[str, str]:
    """Enter TOKEN on ``page``; returns its buttons (label -> uuid) once the controls came."""
    page.type_text(TOKEN_LABEL, TOKEN)
    return wait_until(
        lambda: (b := page.buttons()) and set(b) >= ROBOT_BUTTONS and b, what="the robot controls"
    )


def controls_of(app: RobotApp, page_count: int = 1) -> list[Any]:
    """Server-side controls of the connected pages, oldest first."""
    assert app.access is not None
    ids = wait_until(
        lambda: len(app.server.get_clients()) >= page_count and sorted(app.server.get_clients()),
        what="pages",
    )
    return [app.access.controls(i) for i in ids]
