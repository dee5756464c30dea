"""Access control and the robot controls, without a browser.

Pages are played by ``ProtocolClient``: it speaks viser's websocket
protocol like a browser tab, and can also send messages a real page never
would (forged ones).
"""

from __future__ import annotations

import time

import viser._messages as vm

from app.controls import (
    DRIVE_BUTTONS,
    ESTOP_LABEL,
    REFILL_LABEL,
    RELEASE_LABEL,
    SET_HOME_LABEL,
    STOP_LABEL,
    STOP_TASK_LABEL,
    TOKEN_LABEL,
    keyboard_html,
    task_label,
    token_matches,
)
from app.server import RobotApp
from robot.runtime.commands import (
    EStop,
    ManualDrive,
    RefillTray,
    SetHome,
    StartTask,
    Stop,
    StopTask,
)
from tests.app.support import (
    ROBOT_BUTTONS,
    TOKEN,
    connect,
    controls_of,
    fake_assembly,
    small_world,
    unlock,
    wait_until,
)


def test_token_comparison() -> None:
    assert token_matches("abc", "abc") and token_matches(" abc\n", "abc")
    assert not token_matches("abd", "abc") and not token_matches("", "abc")
    assert not token_matches("", "")


def test_a_viewer_sees_no_robot_controls(app) -> None:
    page = connect(app)
    try:
        time.sleep(0.3)
        labels = set(page.buttons())
        assert labels == {ESTOP_LABEL, RELEASE_LABEL}
        page.type_text(TOKEN_LABEL, "wrong-token")
        page.type_text(TOKEN_LABEL, TOKEN[:-1])
        time.sleep(0.3)
        assert set(page.buttons()) == {ESTOP_LABEL, RELEASE_LABEL}
        assert app.access.granted_clients() == []
    finally:
        page.close()


def test_the_token_unlocks_controls_for_that_page_only(app) -> None:
    viewer = connect(app)
    operator = connect(app)
    try:
        buttons = unlock(app, operator)
        assert {task_label("drive")} <= set(buttons)
        # The token field is gone from the operator's page, and never was on the viewer's.
        assert TOKEN_LABEL not in operator.elements("GuiTextMessage")
        time.sleep(0.3)
        assert set(viewer.buttons()) == {ESTOP_LABEL, RELEASE_LABEL}
        assert len(app.access.granted_clients()) == 1

        # The page also got the keyboard script, with its own buttons' ids (the
        # other HTML elements are the shared layer legends).
        def scripts(page) -> list[dict]:
            return [
                m
                for m in page.gui.values()
                if m["type"] == "GuiHtmlMessage" and "data-drive-keys" in m["props"]["content"]
            ]

        html = scripts(operator)
        assert len(html) == 1 and buttons["Forward"] in html[0]["props"]["content"]
        assert not scripts(viewer)
    finally:
        viewer.close()
        operator.close()


def test_holding_a_button_sends_manual_drive(app, commands) -> None:
    page = connect(app)
    try:
        buttons = unlock(app, page)
        assert commands.drain() == []  # unlocking alone commands nothing
        for spec in DRIVE_BUTTONS:
            page.hold(buttons[spec.label])
            cmd, source = commands.wait_for(ManualDrive)
            assert (cmd.linear, cmd.angular) == (spec.linear, spec.angular)
            assert source.startswith("client ")
            commands.items.clear()
        page.click(buttons[STOP_LABEL])
        commands.wait_for(Stop)
    finally:
        page.close()


def test_setting_button_values_runs_the_callbacks(app, commands) -> None:
    """The handles themselves (``button.value = True``), without any page traffic."""
    page = connect(app)
    try:
        unlock(app, page)
        (ctl,) = controls_of(app)
        assert ctl.granted
        commands.drain()
        commands.items.clear()
        ctl.drive["Turn left"].value = True
        ctl.drive[STOP_LABEL].value = True
        ctl.tasks[SET_HOME_LABEL].value = True
        ctl.tasks[REFILL_LABEL].value = True
        ctl.tasks[task_label("drive")].value = True
        ctl.tasks[STOP_TASK_LABEL].value = True
        got = commands.drain()
        assert [type(c) for c, _ in got] == [
            ManualDrive,
            Stop,
            SetHome,
            RefillTray,
            StartTask,
            StopTask,
        ]
        assert got[0][0] == ManualDrive(0.0, 1.0) and got[0][1] == "page"
        assert got[4][0] == StartTask("drive")
    finally:
        page.close()


def test_task_buttons_use_the_product_labels(config) -> None:
    from robot.runtime.robot import Robot
    from tests.fakes import FakeBase, FakeCameras

    a = fake_assembly(config, small_world())
    a.robot = Robot(
        config,
        FakeBase(config),
        FakeCameras(config),
        tasks={"explore": lambda: None, "serve": lambda: None, "patrol": lambda: None},
    )
    app = RobotApp(a, host="127.0.0.1", port=0, token=TOKEN)
    app.start()
    page = connect(app)
    try:
        buttons = unlock(app, page)
        assert {"Start exploration", "Start serving", "Start task 'patrol'"} <= set(buttons)
    finally:
        page.close()
        app.stop()


def test_forged_messages_from_a_viewer_change_nothing(app, commands) -> None:
    operator = connect(app)
    viewer = connect(app)
    try:
        buttons = unlock(app, operator)
        # The viewer knows the operator's button ids (say it guessed them) and
        # sends what a held or clicked button would send.
        for label in ROBOT_BUTTONS | {task_label("drive")}:
            viewer.hold(buttons[label])
            viewer.click(buttons[label])
        # ... and tries to unlock by forging a token-field update for the operator's field.
        viewer.send(vm.GuiUpdateMessage(buttons["Forward"], {"disabled": False}))
        time.sleep(0.5)
        # Nothing reached the robot.
        assert commands.drain() == []
        # The operator's own hold still works (the channel is alive).
        operator.hold(buttons["Forward"])
        commands.wait_for(ManualDrive)
    finally:
        operator.close()
        viewer.close()


def test_no_shared_control_can_move_the_robot(app, commands) -> None:
    """Every handle in the GUI shared by all pages, pressed or held: E-stop only."""
    gui = app.server.gui
    handles = list(gui._gui_input_handle_from_uuid.values())
    assert handles
    for handle in handles:
        if hasattr(handle, "on_hold"):
            assert handle._button_impl.hold_cbs_from_freq == {}
            handle.value = True
        elif isinstance(handle.value, bool):
            handle.value = not handle.value
            handle.value = not handle.value
    kinds = {type(c) for c, _ in commands.drain()}
    assert kinds <= {EStop}


def test_estop_works_for_a_viewer(app, assembly, commands) -> None:
    robot = assembly.robot
    viewer = connect(app)
    operator = connect(app)
    try:
        buttons = unlock(app, operator)
        robot.tick(0.0)
        for k in range(1, 6):
            robot.tick(k * 0.05)
        viewer.click(viewer.buttons()[ESTOP_LABEL])
        # Tick the robot until the E-stop has been applied.
        t = [0.25]

        def ticked() -> bool:
            t[0] += 0.05
            return robot.tick(t[0]).estop

        wait_until(ticked, what="the E-stop to engage")
        x0 = robot.latest().base.odom.x
        for _ in range(10):
            operator.hold(buttons["Forward"])
            time.sleep(0.02)
            t[0] += 0.05
            snap = robot.tick(t[0])
        assert snap.estop and snap.base.odom.x == x0 and snap.mode == "estop"
        # The release button is offered to everyone while engaged.
        wait_until(lambda: app.estop.release.visible, what="the release button")
        viewer.click(viewer.buttons()[RELEASE_LABEL])

        def released() -> bool:
            t[0] += 0.05
            return not robot.tick(t[0]).estop

        wait_until(released, what="the E-stop to release")
        assert any("E-stop engaged (client" in e.text for e in robot.latest().events)
    finally:
        viewer.close()
        operator.close()


def test_keyboard_html_carries_the_script_and_key_map() -> None:
    html = keyboard_html({"ArrowUp": "abc-123"}, "(function (e) { return e; })")
    assert "onerror" in html and "atob(" in html
    assert "&quot;ArrowUp&quot;: &quot;abc-123&quot;" in html
    assert "<script" not in html
