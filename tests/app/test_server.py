"""The page server without a browser: start-up, share URL, the render tick."""

from __future__ import annotations

import time

import numpy as np
import pytest
import viser._messages as vm

from app.server import RobotApp
from robot.runtime.commands import ManualDrive
from tests.app.support import TOKEN, connect, wait_until


def test_start_reports_port_url_and_token(app) -> None:
    assert app.port > 0
    assert app.url == f"http://127.0.0.1:{app.port}"
    assert app.token == TOKEN


def test_empty_token_is_refused(assembly) -> None:
    with pytest.raises(ValueError, match="token"):
        RobotApp(assembly, host="127.0.0.1", port=0, token="")


def test_share_url_cannot_be_requested(app, monkeypatch) -> None:
    import viser._viser

    opened = []

    class NoTunnel:
        def __init__(self, *args, **kwargs) -> None:
            opened.append(args)
            raise AssertionError("a share tunnel was opened")

    monkeypatch.setattr(viser._viser, "ViserTunnel", NoTunnel)
    assert app.server.request_share_url() is None
    page = connect(app)
    try:
        page.send(vm.ShareUrlRequest())
        time.sleep(0.5)
    finally:
        page.close()
    assert opened == []
    assert app.server._share_tunnel is None


def test_render_thread_draws_the_newest_snapshot(app, assembly) -> None:
    robot = assembly.robot
    robot.tick(0.0)
    for k in range(1, 6):
        robot.commands.put(ManualDrive(1.0, 0.0))
        snap = robot.tick(k * 0.05)
    wait_until(lambda: app.stats.last_seq == snap.seq, what="a render tick")
    assert f"x {snap.base.odom.x:.2f} m" in app.status.content
    pose = snap.truth_pose
    np.testing.assert_allclose(app.layers["robot"].root.position[:2], (pose.x, pose.y))
    wait_until(lambda: app.cameras.updates >= 1, what="camera images")
    assert set(app.cameras.images) == {"ref", "right", "top", "colour", "tray"}
    assert app.stats.errors == 0
