"""Edge stereo matcher: the paper's cases on synthetic scenes with known depth."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robot.bench.edges import (
    Facet,
    LineScene,
    correct_matches,
    hallway_scene,
    render_pair,
)
from robot.core.camera import TrinocularHead
from robot.core.config import Config
from robot.core.messages import SensorFrames
from robot.perception import edge_stereo as es
from robot.perception.edge_stereo import EdgeMatches, EdgeStereo, match_frame
from robot.perception.edges import detect_edges


def run(config: Config, head: TrinocularHead, scene: LineScene, seed: int = 0, **kw):
    """Render ``scene`` with the lens blur the detector assumes, and match it."""
    kw.setdefault("psf_sigma", config.perception.edges.psf_sigma)
    pair = render_pair(scene, head, np.random.default_rng(seed), **kw)
    pc = config.perception
    out = match_frame(pair.ref, pair.right, pc.edges, pc.edge_stereo, head)
    return pair, out


def u_of(head: TrinocularHead, x: float, z: float, camera_x: float = 0.0) -> float:
    """Column where the point (x, z) of the reference optical frame projects."""
    k = head.intrinsics
    return k.cx + k.fx * (x - camera_x) / z


def find(out: EdgeMatches, u: float, tol: float = 0.75) -> int:
    """Index of the match at reference column ``u`` (fails when absent)."""
    near = np.flatnonzero(np.abs(out.u_ref - u) < tol)
    assert near.shape[0] == 1, f"no single match near u={u:.2f}: {np.round(out.u_ref, 2)}"
    return int(near[0])


def test_fronto_parallel_wall_known_depth(config: Config, head: TrinocularHead) -> None:
    z = 3.0
    wall = Facet(-3.0, z, 3.0, z, (60, 180, 90, 200, 120, 40, 160), (0.2, 0.3, 0.45, 0.5, 0.6, 0.8))
    pair, out = run(config, head, LineScene((wall,), background=128.0))
    d_true = head.intrinsics.fx * head.baseline_right / z
    breaks = [-3.0 + 6.0 * f for f in wall.breaks]
    for x in breaks:
        u = u_of(head, x, z)
        k = find(out, u)
        assert out.disparity[k] == pytest.approx(d_true, abs=0.25)
        assert out.depth[k] == pytest.approx(z, rel=0.04)
    assert np.all(correct_matches(out, pair.depth, head))
    # Robot frame: x forward = depth plus the camera's forward offset, z = camera height.
    cam = head.reference.mount
    assert np.allclose(out.points[:, 0], cam.x + out.depth)
    assert np.allclose(out.points[:, 2], cam.z)
    # A wall seen alike in both images: neighbouring ribbons are similar and linked.
    assert np.all(out.ribbon_similarity > 0.8)
    assert np.all(out.ribbon_linked)
    assert np.all(out.confidence > 0.5)


def test_occluding_edge_with_different_backgrounds(config: Config, head: TrinocularHead) -> None:
    # A bright box at 1.5 m in front of a wall at 6 m. The wall's grey step at
    # x = -0.18 lies behind the box for the right camera, so the box's left
    # edge has a grey 120 background in the reference image and 60 in the right.
    box = Facet(0.0, 1.5, 0.5, 1.5, (200.0,))
    wall = Facet(-4.0, 6.0, 4.0, 6.0, (150, 60, 120), ((4 - 1.5) / 8, (4 - 0.18) / 8))
    pair, out = run(config, head, LineScene((box, wall), background=90.0))
    k = find(out, u_of(head, 0.0, 1.5))
    assert out.disparity[k] == pytest.approx(head.disparity_from_depth(1.5), abs=0.3)
    assert out.grey_ref[k, 0] == pytest.approx(120, abs=10)
    assert out.grey_right[k, 0] == pytest.approx(60, abs=10)
    k2 = find(out, u_of(head, 0.5, 1.5))
    assert out.disparity[k2] == pytest.approx(head.disparity_from_depth(1.5), abs=0.3)
    # The wall step seen by the reference camera only stays unmatched.
    hidden = u_of(head, -0.18, 6.0)
    assert not np.any(np.abs(out.u_ref - hidden) < 1.0)
    assert np.all(correct_matches(out, pair.depth, head))


def test_marginal_edge_in_one_image_is_eliminated(config: Config, head: TrinocularHead) -> None:
    # A faint mark inside a panel: the reference camera sees a 7-grey step,
    # the right camera (another viewing angle on a glossy surface) only 3
    # grey levels, below the detector's minimum contrast.
    z = 2.5
    greys = (70.0, 170.0, 177.0, 90.0, 200.0)
    seen_right = (70.0, 170.0, 173.0, 90.0, 200.0)
    breaks = (0.3, 0.45, 0.6, 0.75)
    wall = Facet(-2.0, z, 2.0, z, greys, breaks, right_greys=seen_right)
    pair, out = run(config, head, LineScene((wall,), background=128.0))
    x = [-2.0 + 4.0 * f for f in breaks]
    u_marginal = u_of(head, x[1], z)
    marginal = np.flatnonzero(np.abs(out.left_edges.positions - u_marginal) < 0.75)
    assert marginal.shape[0] == 1, "the weak step must be detected in the reference image"
    assert not np.any(np.abs(out.right_edges.positions - u_of(head, x[1], z, 0.12)) < 2.0)
    assert int(marginal[0]) in out.eliminated_left.tolist()
    assert int(marginal[0]) not in out.left_index.tolist()
    # Its neighbours are matched and linked across it.
    a, b = find(out, u_of(head, x[0], z)), find(out, u_of(head, x[2], z))
    assert b == a + 1 and out.ribbon_linked[a]
    d_true = head.disparity_from_depth(z)
    assert np.allclose(out.disparity, d_true, atol=0.3)


def test_repeated_bars_matched_as_a_group(config: Config, head: TrinocularHead) -> None:
    # Six equal dark bars 10 cm wide every 20 cm: shifted by one period the
    # pattern matches too, but that group is shorter than the true one.
    z = 2.5
    x0, x1 = -2.0, 2.0
    bar_edges = [-0.6 + 0.1 * i for i in range(12)]
    breaks = tuple((x - x0) / (x1 - x0) for x in bar_edges)
    greys = tuple([150.0] + [40.0 if i % 2 == 0 else 150.0 for i in range(12)])
    wall = Facet(x0, z, x1, z, greys, breaks)
    pair, out = run(config, head, LineScene((wall,), background=220.0))
    d_true = head.disparity_from_depth(z)
    period_px = head.intrinsics.fx * 0.2 / z
    assert period_px < config.perception.edge_stereo.max_disparity - d_true  # truly ambiguous
    for x in bar_edges:
        k = find(out, u_of(head, x, z))
        assert out.disparity[k] == pytest.approx(d_true, abs=0.3)
    assert np.all(correct_matches(out, pair.depth, head))
    # The bars form one group.
    ks = [find(out, u_of(head, x, z)) for x in bar_edges]
    assert len(set(out.group[ks].tolist())) == 1


def test_pillar_ordering_violation_still_matched(config: Config, head: TrinocularHead) -> None:
    # A thin pole (4 cm, narrower than the 12 cm baseline) at 0.8 m in front of
    # a wall at 5 m. The wall's step at x = 1.56 is left of the pole in the
    # reference image and right of it in the right image.
    pole = Facet(0.28, 0.8, 0.32, 0.8, (235.0,))
    wall = Facet(-5.0, 5.0, 5.0, 5.0, (120, 70, 170, 100), (0.4, 0.656, 0.8))
    pair, out = run(config, head, LineScene((pole, wall), background=128.0))
    u_step_ref, u_step_right = u_of(head, 1.56, 5.0), u_of(head, 1.56, 5.0, 0.12)
    u_pole_ref = (u_of(head, 0.28, 0.8), u_of(head, 0.32, 0.8))
    u_pole_right = (u_of(head, 0.28, 0.8, 0.12), u_of(head, 0.32, 0.8, 0.12))
    assert u_step_ref < u_pole_ref[0] and u_step_right > u_pole_right[1]  # order violated
    k = find(out, u_step_ref)
    assert out.u_right[k] == pytest.approx(u_step_right, abs=0.3)
    for u_ref, u_right in zip(u_pole_ref, u_pole_right, strict=True):
        kp = find(out, u_ref)
        assert out.u_right[kp] == pytest.approx(u_right, abs=0.3)
    assert np.all(correct_matches(out, pair.depth, head))
    # The right image reverses the order of the step and the pole.
    assert np.any(np.diff(out.u_right) < 0)
    assert not out.ribbon_linked[find(out, u_step_ref)]


def test_order_factor_irrelevant_without_violations(config: Config, head: TrinocularHead) -> None:
    wall = Facet(-3.0, 4.0, 3.0, 4.0, (60, 180, 90, 200), (0.3, 0.5, 0.7))
    pair = render_pair(LineScene((wall,)), head, np.random.default_rng(3))
    pc = config.perception
    a = match_frame(pair.ref, pair.right, pc.edges, pc.edge_stereo, head)
    cfg1 = dataclasses.replace(pc.edge_stereo, order_factor=1.0)
    b = match_frame(pair.ref, pair.right, pc.edges, cfg1, head)
    assert np.array_equal(a.u_ref, b.u_ref) and np.array_equal(a.u_right, b.u_right)


def test_random_hallways_precision(config: Config, head: TrinocularHead) -> None:
    rng = np.random.default_rng(11)
    n = ok = 0
    for _ in range(8):
        pair = render_pair(hallway_scene(rng), head, rng, noise=2.0)
        pc = config.perception
        out = match_frame(pair.ref, pair.right, pc.edges, pc.edge_stereo, head)
        n += len(out)
        ok += int(correct_matches(out, pair.depth, head).sum())
    assert n > 40
    assert ok / n >= 0.95


def test_compare_intervals_properties(config: Config) -> None:
    cfg = config.perception.edge_stereo
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 255, (5, cfg.bins))
    ln = np.full(5, 20.0)
    same = es.compare_intervals(x, x, ln, ln, cfg)
    assert np.allclose(same, 1.0)
    brighter = es.compare_intervals(x, x + 3 * cfg.grey_tolerance, ln, ln, cfg)
    assert np.all(brighter < 0.05)
    flatter = es.compare_intervals(x, 0.2 * (x - x.mean()) + x.mean(), ln, ln, cfg)
    assert np.all(flatter < same) and np.all(flatter < 0.6)
    shorter = es.compare_intervals(x, x, ln, ln / 2, cfg)
    assert np.allclose(shorter, 0.5)
    flat = np.full((1, cfg.bins), 100.0)
    assert es.compare_intervals(flat, flat + 1.0, ln[:1], ln[:1], cfg)[0] > 0.95
    assert np.all((same >= 0) & (same <= 1))


def test_interval_bins_sub_pixel_means() -> None:
    line = np.arange(10, dtype=np.float64)
    v = es.interval_bins(line, np.array([2.0]), np.array([6.0]), 4)
    # Pixel k covers [k - 0.5, k + 0.5]: [2, 3] is half pixel 2 and half pixel 3.
    assert np.allclose(v, [[2.5, 3.5, 4.5, 5.5]])


def test_empty_and_edge_free_frames(config: Config, head: TrinocularHead) -> None:
    flat = np.full(head.intrinsics.shape, 128, dtype=np.uint8)
    pc = config.perception
    out = match_frame(flat, flat, pc.edges, pc.edge_stereo, head)
    assert len(out) == 0 and out.points.shape == (0, 3)
    assert out.ribbon_similarity.shape == (0,) and out.alt_match.shape == (0,)
    empty = detect_edges(np.full(320, 50.0), pc.edges)
    m = es.match_edges(empty, empty, pc.edge_stereo, head)
    assert len(m) == 0


def test_shapes_and_dtypes(config: Config, head: TrinocularHead) -> None:
    _, out = run(config, head, hallway_scene(np.random.default_rng(4)))
    n = len(out)
    assert n > 3
    per_match = (
        "left_index",
        "right_index",
        "u_ref",
        "u_right",
        "disparity",
        "depth",
        "depth_sigma",
        "disparity_sigma",
        "sign",
        "similarity",
        "occluding",
        "confidence",
        "group",
        "group_score",
    )
    for name in per_match:
        assert getattr(out, name).shape == (n,), name
    assert out.points.shape == (n, 3)
    assert out.grey_ref.shape == (n, 2) and out.grey_right.shape == (n, 2)
    for name in (
        "ribbon_similarity",
        "ribbon_grey_ref",
        "ribbon_grey_right",
        "ribbon_std_ref",
        "ribbon_linked",
    ):
        assert getattr(out, name).shape == (n - 1,), name
    k = out.alt_match.shape[0]
    for name in ("alt_left_index", "alt_right_index", "alt_disparity", "alt_support"):
        assert getattr(out, name).shape == (k,), name
    assert np.all(np.diff(out.u_ref) > 0)
    assert np.allclose(out.disparity, out.u_ref - out.u_right)
    assert np.array_equal(out.u_ref, out.left_edges.positions[out.left_index])
    assert np.array_equal(out.u_right, out.right_edges.positions[out.right_index])
    assert len(set(out.left_index.tolist())) == n and len(set(out.right_index.tolist())) == n
    assert np.all((out.confidence > 0) & (out.confidence <= 1))
    assert np.all(out.disparity_sigma > 0)
    assert np.all(out.left_edges.sign[out.left_index] == out.right_edges.sign[out.right_index])
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.t = 1.0  # type: ignore[misc]


def frames_of(pair, t: float = 2.5) -> SensorFrames:
    return SensorFrames(t=t, ref=pair.ref, right=pair.right, top=None, colour=None, tray=None)


def test_stage_update_and_determinism(config: Config, head: TrinocularHead) -> None:
    pair = render_pair(hallway_scene(np.random.default_rng(9)), head, np.random.default_rng(1))
    stage = EdgeStereo(config.perception, head)
    a = stage.update(frames_of(pair), 3.0)
    stage.reset()
    b = EdgeStereo(config.perception, head).update(frames_of(pair), 3.0)
    assert a.t == 2.5
    for f in dataclasses.fields(EdgeMatches):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            assert np.array_equal(va, vb), f.name
    assert len(a) > 0


def test_stage_bad_input(config: Config, head: TrinocularHead) -> None:
    stage = EdgeStereo(config.perception, head)
    good = np.zeros(head.intrinsics.shape, dtype=np.uint8)
    colour = np.zeros((*head.intrinsics.shape, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match=r"frames\.ref.*\(H, W\) uint8"):
        stage.update(SensorFrames(0.0, colour, good, None, None, None), 0.0)
    with pytest.raises(ValueError, match=r"frames\.right.*uint8"):
        stage.update(SensorFrames(0.0, good, good.astype(np.float32), None, None, None), 0.0)
    with pytest.raises(ValueError, match="like the stereo head"):
        small = np.zeros((120, 160), dtype=np.uint8)
        stage.update(SensorFrames(0.0, small, small, None, None, None), 0.0)
    with pytest.raises(ValueError, match="SensorFrames"):
        stage.update(good, 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="finite"):
        stage.update(SensorFrames(0.0, good, good, None, None, None), float("nan"))
    bad = dataclasses.replace(config.perception.edge_stereo, min_disparity=60.0)
    with pytest.raises(ValueError, match="min_disparity"):
        EdgeStereo(dataclasses.replace(config.perception, edge_stereo=bad), head)


def test_periodic_pattern_keeps_alternatives(config: Config, head: TrinocularHead) -> None:
    # Equal bars over the whole field of view: shifting by one period (12.8 px)
    # matches almost as well. The true disparity wins (the image borders cut
    # fewer matches from it) and the shifted choices are kept as alternatives.
    z = 2.5
    xs = np.arange(-3.0, 3.0, 0.1)
    breaks = tuple(((xs[1:] + 3.0) / 6.0).tolist())
    greys = tuple(40.0 if i % 2 == 0 else 150.0 for i in range(xs.shape[0]))
    pair, out = run(config, head, LineScene((Facet(-3.0, z, 3.0, z, greys, breaks),)))
    d_true = head.disparity_from_depth(z)
    period = head.intrinsics.fx * 0.2 / z
    assert len(out) > 30
    assert np.allclose(out.disparity, d_true, atol=0.3)
    assert out.alt_match.shape[0] > 0 and np.all(out.ambiguous[out.alt_match])
    shifts = (out.alt_disparity - out.disparity[out.alt_match]) / period
    assert np.allclose(shifts, np.rint(shifts), atol=0.1) and np.all(np.rint(shifts) != 0)
    assert np.all(out.alt_support <= out.group_score[out.alt_match] + 1e-9)


@pytest.mark.slow
def test_rendered_hallway_precision(config: Config) -> None:
    pytest.importorskip("robot.sim.render")
    from robot.bench.edges import rendered_frames

    head = TrinocularHead.from_config(config.rig)
    pc = config.perception
    n = ok = 0
    for frame in rendered_frames(config, "hallway", 6, seed=3):
        out = match_frame(frame.ref, frame.right, pc.edges, pc.edge_stereo, head)
        n += len(out)
        ok += int(correct_matches(out, frame.depth, head).sum())
    assert n >= 30
    assert ok / n >= 0.95


@pytest.mark.data
def test_real_middlebury_pairs(config: Config, shared_data) -> None:  # type: ignore[no-untyped-def]
    from robot.bench.edges import middlebury_precision

    folder = shared_data / "middlebury"
    if not folder.is_dir():
        pytest.skip(f"no Middlebury pairs in {folder}")
    pc = config.perception
    results = middlebury_precision(folder, pc.edges, pc.edge_stereo, row_step=24)
    assert {name for name, _, _ in results} >= {"tsukuba", "venus"}
    for name, n, good in results:
        assert n > 100, name
        assert good / n >= 0.95, (name, good, n)


def _group_support_reference(props: es.Proposals, links: es.Links) -> es.Groups:
    """The dynamic programming of group_support as plain Python loops."""
    m = len(props)
    q = props.quality.tolist()
    fwd, bwd = list(q), list(q)
    parent, child = [-1] * m, [-1] * m
    pred, gain = links.pred.tolist(), links.gain.tolist()
    for i in range(m):
        best, arg = 0.0, -1
        for p, g in zip(pred[i], gain[i], strict=True):
            if p >= 0 and g + fwd[p] > best:
                best, arg = g + fwd[p], p
        fwd[i], parent[i] = q[i] + best, arg
    for i in range(m - 1, -1, -1):
        for p, g in zip(pred[i], gain[i], strict=True):
            if p >= 0 and q[p] + g + bwd[i] > bwd[p]:
                bwd[p], child[p] = q[p] + g + bwd[i], i
    f, b = np.array(fwd), np.array(bwd)
    return es.Groups(f, b, f + b - props.quality, np.array(parent), np.array(child))


def test_compiled_group_support_equals_the_python_loops(
    config: Config, head: TrinocularHead
) -> None:
    rng = np.random.default_rng(5)
    pc = config.perception
    sizes = 0
    for _ in range(6):
        pair = render_pair(hallway_scene(rng), head, rng, noise=2.0)
        out = match_frame(pair.ref, pair.right, pc.edges, pc.edge_stereo, head)
        left, right = out.left_edges, out.right_edges
        props = es.propose_matches(left, right, pc.edge_stereo)
        links = es.link_matches(left, right, props, pc.edge_stereo)
        got = es.group_support(props, links)
        want = _group_support_reference(props, links)
        sizes += len(props)
        for f in dataclasses.fields(want):
            a, b = getattr(want, f.name), getattr(got, f.name)
            assert np.array_equal(a, b), f.name
            assert b.dtype == (
                np.float64 if f.name in ("forward", "backward", "support") else np.intp
            )
    assert sizes > 50
    none = es.Proposals(*(a[:0] for a in dataclasses.astuple(props)[:6]), props.index)
    groups = es.group_support(none, es.link_matches(left, right, none, pc.edge_stereo))
    assert groups.support.shape == (0,) and groups.parent.shape == (0,)


def test_compiled_interval_comparison_equals_numpy(
    config: Config, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The compiled interval resampling and comparison equal the numpy reference,
    zero-length intervals and ends outside the line included."""
    import robot.perception.edge_stereo as es

    cfg = config.perception.edge_stereo
    rng = np.random.default_rng(3)
    line = rng.uniform(0.0, 255.0, 320)
    x0 = rng.uniform(-5.0, 330.0, 60)
    x1 = x0 + rng.uniform(-40.0, 40.0, 60)
    x1[:10] = x0[:10]

    def both(fn, *args):
        monkeypatch.setattr(es, "JIT_AVAILABLE", True)
        got = fn(*args)
        monkeypatch.setattr(es, "JIT_AVAILABLE", False)
        want = fn(*args)
        monkeypatch.setattr(es, "JIT_AVAILABLE", True)
        return got, want

    a, a_ref = both(es.interval_bins, line, x0, x1, cfg.bins)
    np.testing.assert_allclose(a, a_ref, rtol=1e-12, atol=1e-9)
    b, _ = both(es.interval_bins, line, x1, x0 + 3.0, cfg.bins)
    for cols in (slice(None), slice(0, 2)):
        got, want = both(es.compare_intervals, a[:, cols], b[:, cols], x1 - x0, x0 + 3.0 - x1, cfg)
        assert got.shape == (60,)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
