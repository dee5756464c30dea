"""The user journey in a real headless Chromium (see ../shared/docs/browser-testing.md).

An operator opens the page, enters the token, holds a drive button and an
arrow key and sees the robot move in the runtime and on the page; a viewer
in a second page has no drive controls and cannot drive, but its E-stop
stops all motion. The operator starts the exploration and sees the stage
layers (edge matches, wall model, free space, occupancy grid, radial map,
commanded motion) in the 3D view, the disparity image beside the cameras
and the exploration's progress in the status panel.

Locally these tests skip when Chromium or playwright is missing; under CI
(``CI=true``) they fail instead.
"""

from __future__ import annotations

import importlib.util
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from typing import Any

import pytest

from app.server import RobotApp
from robot.core.config import Config
from robot.core.geometry import wrap_angle
from robot.runtime.build import Assembly
from robot.runtime.loop import PacedRunner
from tests.app.conftest import TOKEN
from tests.app.support import fake_assembly, small_world, wait_until

pytestmark = pytest.mark.browser

CHROMIUM = os.environ.get("ROBOT_CHROMIUM", "/usr/bin/chromium")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    # Two pages are open at once: keep the one not in front from being throttled.
    "--disable-background-timer-throttling",
    "--disable-renderer-backgrounding",
    "--disable-backgrounding-occluded-windows",
]
FIRST = 30_000
"""Timeout of the first interactions with a page, ms (software WebGL is slow)."""
FIRST_TICK_S = 300.0
"""Seconds the robot may take for its first tick (kernels compiled on a cold cache)."""


def _unavailable(reason: str) -> None:
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"browser test cannot run under CI: {reason}")
    pytest.skip(f"browser test skipped: {reason}")


@pytest.fixture(scope="module")
def context() -> Iterator[Any]:
    """One headless Chromium with a fresh, empty profile."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("the playwright package is not installed")
    if not (os.path.isfile(CHROMIUM) or shutil.which(CHROMIUM)):
        _unavailable(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="robot-browser-") as profile, sync_playwright() as p:
        try:
            ctx = p.chromium.launch_persistent_context(
                profile,
                executable_path=CHROMIUM,
                headless=True,
                args=FLAGS,
                viewport={"width": 960, "height": 640},
            )
        except Exception as exc:  # the browser itself failed to start
            _unavailable(f"Chromium did not start: {exc}")
        try:
            yield ctx
        finally:
            ctx.close()


def _assembly(config: Config) -> Assembly:
    """The real simulator when it is there, else the fakes in a small world."""
    if importlib.util.find_spec("robot.sim.cameras") is not None:
        from robot.runtime.build import build

        return build(config)
    return fake_assembly(config, small_world())


@pytest.fixture(scope="module")
def running(config: Config) -> Iterator[tuple[RobotApp, Assembly]]:
    """The page server with the robot running paced to the wall clock."""
    assembly = _assembly(config)
    app = RobotApp(assembly, host="127.0.0.1", port=0, token=TOKEN)
    app.start()
    runner = PacedRunner(assembly.robot, simulated=assembly.simulated_time)
    runner.start()
    try:
        # The first tick compiles the numba kernels when their disk cache is
        # cold (a fresh clone: tens of seconds on a slow machine).
        wait_until(assembly.robot.latest, timeout=FIRST_TICK_S, what="the robot's first tick")
        yield app, assembly
    finally:
        runner.stop()
        app.stop()
        assembly.close()


def open_page(context: Any, app: RobotApp) -> Any:
    page = context.new_page()
    page.goto(app.url)
    page.wait_for_function("() => !document.body.innerText.includes('Connecting')", timeout=FIRST)
    page.get_by_role("button", name="E-STOP").wait_for(timeout=FIRST)
    return page


def enter_token(page: Any, token: str) -> None:
    field = page.locator("xpath=//*[text()='Control token']/ancestor::div[.//input][1]//input")
    field.fill(token, timeout=FIRST)


@pytest.fixture(scope="module")
def operator(context: Any, running: tuple[RobotApp, Assembly]) -> Iterator[Any]:
    """A page whose user has entered the token (opened once for the module)."""
    app, _ = running
    page = open_page(context, app)
    assert page.get_by_role("button", name="Forward").count() == 0
    enter_token(page, TOKEN)
    page.get_by_role("button", name="Forward").wait_for(timeout=FIRST)
    try:
        yield page
    finally:
        page.close()


@pytest.fixture(scope="module")
def viewer(context: Any, running: tuple[RobotApp, Assembly]) -> Iterator[Any]:
    """A second page, without the token."""
    app, _ = running
    page = open_page(context, app)
    try:
        yield page
    finally:
        page.close()


def wait_still(assembly: Assembly) -> Any:
    """The newest snapshot once the robot has come to rest."""
    return wait_until(
        lambda: (
            (s := assembly.robot.latest())
            and s.command.is_stop
            and s.base.v == 0.0
            and s.base.w == 0.0
            and s
        ),
        timeout=15,
        what="the robot to stand still",
    )


def release_estop(assembly: Assembly) -> None:
    from robot.runtime.commands import EStop

    assembly.robot.commands.put(EStop(False), "test")
    wait_until(lambda: not assembly.robot.latest().estop, what="E-stop release")


def test_operator_drives_with_buttons_and_keys(operator, running) -> None:
    app, assembly = running
    page = operator
    forward = page.get_by_role("button", name="Forward")
    start = wait_still(assembly)

    # Hold the button until the runtime has the robot moving forward.
    forward.hover(timeout=FIRST)
    page.mouse.down()
    try:
        wait_until(
            lambda: assembly.robot.latest().base.odom.distance_to(start.base.odom) > 0.05,
            timeout=20,
            what="the robot to drive forward",
        )
    finally:
        page.mouse.up()
    moved = wait_still(assembly)  # releasing stops it (the command expires)
    odom = moved.base.odom
    assert odom.distance_to(start.base.odom) > 0.05
    # The page shows the new pose, in the status panel and in the 3D view.
    page.wait_for_function(
        "text => document.body.innerText.includes(text)",
        arg=f"x {odom.x:.2f} m, y {odom.y:.2f} m",
        timeout=FIRST,
    )
    shown = moved.truth_pose if moved.truth_pose is not None else odom
    page.wait_for_function(
        """([x, y]) => { const n = window.__viserMutable.nodeRefFromName['/robot'];
             return n && Math.abs(n.position.x - x) < 0.02
                    && Math.abs(n.position.y - y) < 0.02; }""",
        arg=[shown.x, shown.y],
        timeout=FIRST,
    )
    # The ground truth building is on the page.
    assert page.evaluate("() => !!window.__viserMutable.nodeRefFromName['/sim_truth']") is True

    # An arrow key turns the robot; viser's own camera keys stay out of it.
    azimuth = "() => window.__viserMutable.cameraControl.azimuthAngle"
    camera_before = page.evaluate(azimuth)
    page.keyboard.down("ArrowLeft")
    try:
        wait_until(
            lambda: abs(assembly.robot.latest().base.odom.theta - odom.theta) > math.radians(2.0),
            timeout=20,
            what="the robot to turn left",
        )
    finally:
        page.keyboard.up("ArrowLeft")
    turned = wait_still(assembly)
    assert wrap_angle(turned.base.odom.theta - odom.theta) > 0.0  # left: counter-clockwise
    assert page.evaluate(azimuth) == pytest.approx(camera_before)


def test_viewer_cannot_drive_but_can_estop(operator, viewer, running) -> None:
    app, assembly = running
    try:
        # The viewer's page has no robot controls at all ...
        viewer.get_by_role("button", name="E-STOP").wait_for(timeout=FIRST)
        for label in ("Forward", "Back", "Turn left", "Turn right", "Set home base", "Stop task"):
            assert viewer.get_by_role("button", name=label).count() == 0
        # ... and its arrow keys do not drive (they move its 3D camera instead).
        still = wait_still(assembly)
        viewer.keyboard.down("ArrowUp")
        viewer.wait_for_timeout(800)
        viewer.keyboard.up("ArrowUp")
        assert assembly.robot.latest().base.odom.distance_to(still.base.odom) < 1e-6
        assert viewer.evaluate("() => window.__robotDriveKeys === undefined")

        # The viewer's E-stop stops everything, and both pages show it.
        viewer.get_by_role("button", name="E-STOP").click(timeout=FIRST)
        wait_until(lambda: assembly.robot.latest().estop, what="the E-stop")
        for page in (operator, viewer):
            page.wait_for_function(
                "() => document.body.innerText.includes('E-STOP ENGAGED')", timeout=FIRST
            )
        # Holding Forward on the operator's page now does nothing.
        before = assembly.robot.latest().base.odom
        operator.get_by_role("button", name="Forward").hover(timeout=FIRST)
        operator.mouse.down()
        operator.wait_for_timeout(1000)
        operator.mouse.up()
        snap = assembly.robot.latest()
        assert snap.estop and snap.base.odom.distance_to(before) < 1e-6
        # Anyone may release it.
        viewer.get_by_role("button", name="Release E-stop").click(timeout=FIRST)
        wait_until(lambda: not assembly.robot.latest().estop, what="the E-stop release")
    finally:
        if assembly.robot.latest().estop:
            release_estop(assembly)


# A node "has content" when it and its parents are visible and something in it
# would draw: instances of a batched mesh, segments of a line node, points of
# a cloud, or a loaded texture larger than the 1x1 placeholder of an image.
NODE_CONTENT_JS = """(names) => names.map((name) => {
  const node = window.__viserMutable.nodeRefFromName[name];
  if (!node) return [name, 'missing'];
  for (let p = node; p; p = p.parent) if (!p.visible) return [name, 'hidden'];
  let count = 0;
  node.traverse((c) => {
    const g = c.geometry, m = c.material;
    if (c.isInstancedMesh) count += c.count;
    else if (g && g.attributes && g.attributes.instanceStart)
      count += g.attributes.instanceStart.count;
    else if (c.isPoints && g) count += g.attributes.position.count;
    else if (m && m.map && m.map.image && m.map.image.width > 1) count += 1;
  });
  return [name, count];
})"""

STAGE_NODES = {
    "edges": ["/matches/content/pose/points"],
    "walls": ["/wall_spines/content/lines", "/walls/content"],
    "free_space": ["/view_free_space/content/outline", "/free_space/content/image"],
    "grid": ["/occupancy/content/image", "/radial/content/pose/points"],
}


def test_operator_starts_exploration_and_sees_the_layers(operator, running) -> None:
    app, assembly = running
    page = operator
    if "explore" not in assembly.robot.task_names:
        pytest.skip("this robot has no exploration task (perception.edges.enabled is off)")
    stages = set(assembly.robot.pipeline.stage_names)
    expected = list(STAGE_NODES["edges"] + STAGE_NODES["walls"] + STAGE_NODES["free_space"])
    if "grid" in stages:
        expected += STAGE_NODES["grid"]
    page.get_by_role("button", name="Start exploration").click(timeout=FIRST)
    try:
        wait_until(lambda: assembly.robot.latest().mode == "explore", what="the exploration")
        # The progress and the planner's status line show in the status panel.
        page.wait_for_function(
            """() => { const t = document.body.innerText;
                 return t.includes('Task status:')
                        && /Exploration: [0-9.]+ m² explored, coverage/.test(t); }""",
            timeout=FIRST,
        )

        def contents() -> dict[str, Any]:
            return dict(page.evaluate(NODE_CONTENT_JS, expected + ["/plan/command/arc"]))

        def all_drawn() -> bool:
            found = contents()
            return all(isinstance(found[n], int) and found[n] > 0 for n in expected)

        try:
            wait_until(all_drawn, timeout=60, what="the stage layers on the page")
        except AssertionError:
            raise AssertionError(f"stage layers on the page: {contents()}") from None
        # While the robot turns or drives the commanded motion is drawn around it.
        wait_until(
            lambda: (n := contents()["/plan/command/arc"]) and isinstance(n, int) and n > 0,
            timeout=30,
            what="the commanded motion",
        )
        if "disparity" in stages:
            page.get_by_text("Disparity (near red").wait_for(timeout=FIRST)
        # (Switching layers off is covered without a browser in test_stage_layers.py.)
    finally:
        from robot.runtime.commands import StopTask

        assembly.robot.commands.put(StopTask(), "test")
        wait_until(lambda: assembly.robot.latest().mode != "explore", what="the task to stop")
