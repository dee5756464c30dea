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


def _stage_pipeline():
    """Fake stages publishing constructed messages under the pipeline's layer names."""
    from robot.runtime.pipeline import Pipeline
    from tests.app import messages as msg
    from tests.app.support import FakeStage

    return Pipeline(
        [
            FakeStage("matches", lambda frames, base: msg.edge_matches(6, t=frames.t)),
            FakeStage("walls", lambda frames, base: msg.wall_model(["wall", "door"], frames.t)),
            FakeStage(
                "free_space",
                lambda frames, base: msg.free_space(
                    (10, 10, 60, 90), t=frames.t, shape=(120, 160), origin=(-3.0, -3.0)
                ),
            ),
            FakeStage("disparity", lambda frames, base: msg.disparity_image(frames.t)),
            FakeStage("radial", lambda frames, base: msg.radial_map(20, frames.t)),
            FakeStage("grid", lambda frames, base: msg.occupancy_grid(t=frames.t)),
        ]
    )


def test_the_page_draws_every_stage_and_the_progress(config) -> None:
    from app.panels import as_rgb
    from tests.app.support import fake_assembly, small_world

    assembly = fake_assembly(config, small_world(), pipeline=_stage_pipeline())
    app = RobotApp(assembly, host="127.0.0.1", port=0, token=TOKEN)
    app.start()
    try:
        app._stop.set()  # the test draws by hand (render_once) from here on
        app._thread.join()
        robot = assembly.robot
        for k in range(12):
            robot.commands.put(ManualDrive(0.5, 0.2))
            robot.tick(k * 0.05)
            app.render_once(images=True)
        names = [layer.name for layer in app.layers]
        for name in ("occupancy", "free_space", "walls", "matches", "radial", "plan"):
            assert name in names
            assert app.server.scene.get_handle_by_name(f"/{name}") is not None
        for name in ("occupancy", "free_space", "view_free_space", "walls", "matches", "radial"):
            assert app.layers[name].content.visible, name
        # Progress: the free space's area and its share of the small world's floor.
        text = app.status.content
        assert "**Exploration:** 10.0 m² explored, coverage" in text
        assert app.progress is not None and app.progress.reachable_m2 > 10.0
        # The reference image carries the edge marks; the disparity image is shown.
        snap = robot.latest()
        plain = as_rgb(snap.frames.ref, (240, 320), config.server.image_scale, "x")
        shown = app.cameras.images["ref"].image
        assert shown.shape == plain.shape and np.any(shown != plain)
        disparity = app.layers["disparity"]
        assert disparity.updates >= 1 and app.stats.panel_updates >= 1
        assert disparity.image.order > app.cameras.images["right"].order
        assert disparity.image.order < app.cameras.images["top"].order
        # Switching the overlay off sends the plain images again.
        app.layers.checkboxes["edges_on_images"].value = False
        robot.tick(12 * 0.05)
        robot.tick(13 * 0.05)
        app.render_once(images=True)
        plain = as_rgb(robot.latest().frames.ref, (240, 320), config.server.image_scale, "x")
        np.testing.assert_array_equal(app.cameras.images["ref"].image, plain)
        assert app.stats.errors == 0
    finally:
        app.stop()
