"""Dense trinocular stereo: known answers, ambiguity, invalidation, backends, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robot.bench.stereo import textured_image, warp_views
from robot.core.camera import TrinocularHead
from robot.core.config import Config, DenseStereoConfig
from robot.core.messages import SensorFrames
from robot.perception import dense_stereo as ds
from robot.perception.dense_stereo import (
    AMBIGUOUS,
    INCONSISTENT,
    LOW_TEXTURE,
    VALID,
    DenseStereo,
    DisparityImage,
    StereoParams,
    compute_disparity,
)

MOTORCYCLE_BAD2_BOUND = 15.5
"""Recorded bound of binocular bad-2 on scikit-image's motorcycle pair, percent
(measured 14.2 with config.yaml's settings and 64 disparities, plus a margin)."""


@pytest.fixture(scope="module")
def stereo_cfg(config: Config) -> DenseStereoConfig:
    return config.perception.dense_stereo


def _params(
    cfg: DenseStereoConfig, top_ratio: float, nd: int | None = None, **kw: object
) -> StereoParams:
    p = StereoParams.from_config(cfg, top_ratio, nd)
    return dataclasses.replace(p, **kw) if kw else p


def _plane(shape: tuple[int, int], disparity: float, top_ratio: float, seed: int):  # noqa: ANN202
    tex = textured_image(shape, np.random.default_rng(seed))
    return warp_views(tex, np.full(shape, disparity), top_ratio)


# --------------------------------------------------------------------------- known answers


@pytest.mark.parametrize("depth", [1.3, 2.0, 3.7])
@pytest.mark.parametrize("trinocular", [False, True])
def test_fronto_parallel_plane_gives_its_disparity(
    head: TrinocularHead, stereo_cfg: DenseStereoConfig, depth: float, trinocular: bool
) -> None:
    d_true = float(head.disparity_from_depth(depth))
    ref, right, top = _plane(head.intrinsics.shape, d_true, head.top_ratio, seed=3)
    p = _params(stereo_cfg, head.top_ratio)
    res = compute_disparity(ref, right, top if trinocular else None, p)
    inner = res.disparity[8:-8, 70:-8]  # away from borders and the unmatched left strip
    err = np.abs(inner - d_true)
    assert np.isfinite(inner).mean() > 0.98
    assert np.nanmedian(err) < 0.1
    assert np.nanpercentile(err, 90) < 0.25
    assert np.all(res.code[8:-8, 70:-8][np.isfinite(inner)] == VALID)


def test_rendered_hallway_matches_true_depth(config: Config, head: TrinocularHead) -> None:
    render = pytest.importorskip("robot.sim.render")
    from robot.core.camera import Rig
    from robot.core.geometry import SE2
    from robot.sim.worldfile import load_world

    world = load_world("hallway")
    renderer = render.Renderer(world, Rig.from_config(config.rig), config.sim)
    p = _params(config.perception.dense_stereo, head.top_ratio)
    rng = np.random.default_rng(5)
    for pose in (world.start, SE2(world.start.x + 1.0, world.start.y, world.start.theta + 0.4)):
        views = renderer.render(pose, 0.0, rng)
        truth = head.disparity_from_depth(renderer.depth("ref", views.cast).astype(np.float64))
        res = compute_disparity(views.ref, views.right, views.top, p)
        known = np.isfinite(truth) & (truth < p.num_disparities - 1)
        est = res.disparity[known]
        err = np.abs(est - truth[known])[np.isfinite(est)]
        assert np.isfinite(est).mean() > 0.9
        assert np.median(err) < 0.25
        assert np.mean(err > 1.0) < 0.03


def test_trinocular_resolves_a_texture_repeated_along_rows(
    head: TrinocularHead, stereo_cfg: DenseStereoConfig
) -> None:
    # Vertical stripes with an 8 px period: along rows every 8th disparity
    # matches equally well; along columns the texture is random.
    h, w = head.intrinsics.shape
    rng = np.random.default_rng(11)
    stripes = 60.0 * np.sin(2 * np.pi * np.arange(w + 64) / 8.0)
    rows = textured_image((h, 64), rng)[:, :1] * 0.6
    tex = (120.0 + stripes[None, :w] + rows - rows.mean()).astype(np.float32)
    d_true = 21.3
    ref, right, top = warp_views(tex, np.full((h, w), d_true), head.top_ratio)
    p = _params(stereo_cfg, head.top_ratio)
    inner = (slice(8, -30), slice(70, -8))
    tri = compute_disparity(ref, right, top, p).disparity[inner]
    bino = compute_disparity(ref, right, None, p).disparity[inner]
    tri_ok = np.abs(tri - d_true) < 0.5
    bino_ok = np.abs(bino - d_true) < 0.5
    assert tri_ok.mean() > 0.9
    assert bino_ok.mean() < 0.5


@pytest.mark.parametrize("sigma", [0.0, 1.0, 2.0])
def test_textureless_wall_is_invalid(
    head: TrinocularHead, stereo_cfg: DenseStereoConfig, sigma: float
) -> None:
    shape = head.intrinsics.shape
    rng = np.random.default_rng(2)

    def wall() -> np.ndarray:
        return np.clip(np.round(128.0 + rng.normal(0.0, sigma, shape)), 0, 255).astype(np.uint8)

    p = _params(stereo_cfg, head.top_ratio)
    res = compute_disparity(wall(), wall(), wall(), p)
    assert np.isfinite(res.disparity).mean() < 0.01
    if sigma == 0.0:
        assert set(np.unique(res.code)) <= {LOW_TEXTURE, AMBIGUOUS}


def test_occluded_strip_fails_left_right_check(
    head: TrinocularHead, stereo_cfg: DenseStereoConfig
) -> None:
    # A near box in front of a far wall: the wall just left of the box is
    # hidden from the right camera.
    h, w = 120, 200
    rng = np.random.default_rng(4)
    disp = np.full((h, w), 6.0)
    disp[:, 100:150] = 26.0  # box columns in the right view's sampling
    far = textured_image((h, w), rng)
    near = textured_image((h, w), rng)
    cols = np.arange(w)[None, :] * np.ones((h, 1))
    ref = np.where((cols >= 100 + 26) & (cols < 150 + 26), near, far).astype(np.float32)
    xs = cols.astype(np.float32)
    ys = np.arange(h, dtype=np.float32)[:, None] * np.ones((1, w), np.float32)
    import cv2

    warp_far = cv2.remap(far, xs + 6.0, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    warp_near = cv2.remap(near, xs + 26.0, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    right = np.where((cols >= 100) & (cols < 150), warp_near, warp_far)
    p = _params(stereo_cfg, 0.0, 32)
    res = compute_disparity(
        np.clip(ref, 0, 255).astype(np.uint8), np.clip(right, 0, 255).astype(np.uint8), None, p
    )
    # Columns 106..125 of the reference see far wall the right camera cannot see.
    hidden = res.code[10:-10, 110:122]
    assert np.mean(hidden != VALID) > 0.8
    assert np.mean(hidden == INCONSISTENT) > 0.3
    box = res.disparity[10:-10, 135:170]
    assert np.nanmedian(np.abs(box - 26.0)) < 0.3


# --------------------------------------------------------------------------- backends, determinism


@pytest.mark.parametrize("top_ratio", [0.0, 1.0, 0.75])
def test_numba_and_numpy_backends_agree_bit_for_bit(
    stereo_cfg: DenseStereoConfig, top_ratio: float
) -> None:
    if not ds.numba_available():
        pytest.skip("numba not installed")
    shape = (48, 72)
    ref, right, top = _plane(shape, 6.4, top_ratio if top_ratio else 1.0, seed=7)
    p = _params(stereo_cfg, top_ratio, 16, strips=2, strip_overlap=6)
    t = top if top_ratio else None
    a = compute_disparity(ref, right, t, p, backend="numba")
    b = compute_disparity(ref, right, t, p, backend="numpy")
    np.testing.assert_array_equal(a.code, b.code)
    np.testing.assert_array_equal(a.disparity, b.disparity)
    np.testing.assert_array_equal(a.confidence, b.confidence)


def test_same_input_same_output(head: TrinocularHead, stereo_cfg: DenseStereoConfig) -> None:
    ref, right, top = _plane(head.intrinsics.shape, 12.2, head.top_ratio, seed=9)
    p = _params(stereo_cfg, head.top_ratio)
    a = compute_disparity(ref, right, top, p)
    b = compute_disparity(ref.copy(), right.copy(), top.copy(), p)
    np.testing.assert_array_equal(a.disparity, b.disparity)
    np.testing.assert_array_equal(a.code, b.code)


def test_strip_count_changes_little(head: TrinocularHead, stereo_cfg: DenseStereoConfig) -> None:
    ref, right, top = _plane(head.intrinsics.shape, 12.2, head.top_ratio, seed=9)
    one = compute_disparity(ref, right, top, _params(stereo_cfg, head.top_ratio, strips=1))
    two = compute_disparity(ref, right, top, _params(stereo_cfg, head.top_ratio, strips=2))
    both = np.isfinite(one.disparity) & np.isfinite(two.disparity)
    assert both.mean() > 0.95
    assert np.max(np.abs(one.disparity[both] - two.disparity[both])) < 0.5


# --------------------------------------------------------------------------- stage and messages


def test_stage_update_trinocular_and_binocular(config: Config, head: TrinocularHead) -> None:
    stage = DenseStereo(config.perception.dense_stereo, head)
    ref, right, top = _plane(head.intrinsics.shape, 9.6, head.top_ratio, seed=1)
    frames = SensorFrames(t=1.5, ref=ref, right=right, top=top, colour=None, tray=None)
    out = stage.update(frames, 1.5)
    assert isinstance(out, DisparityImage)
    assert out.t == 1.5 and out.trinocular
    assert out.disparity.shape == head.intrinsics.shape and out.disparity.dtype == np.float32
    assert out.valid.dtype == np.bool_
    np.testing.assert_array_equal(out.valid, np.isfinite(out.disparity))
    assert np.all(out.confidence[~out.valid] == 0)
    assert np.all((out.confidence >= 0) & (out.confidence <= 1))
    two = stage.update(dataclasses.replace(frames, top=None), 2.0)
    assert not two.trinocular
    stage.reset()


def test_stage_rejects_bad_frames(config: Config, head: TrinocularHead) -> None:
    stage = DenseStereo(config.perception.dense_stereo, head)
    ok = np.zeros(head.intrinsics.shape, np.uint8)
    with pytest.raises(ValueError, match="frames.right"):
        stage.update(SensorFrames(0.0, ok, ok[:, :-1], None, None, None), 0.0)
    with pytest.raises(ValueError, match="frames.ref"):
        stage.update(SensorFrames(0.0, ok.astype(np.float32), ok, None, None, None), 0.0)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- bad input


def test_bad_input_is_rejected(stereo_cfg: DenseStereoConfig) -> None:
    p = _params(stereo_cfg, 1.0, 16)
    img = np.zeros((20, 30), np.uint8)
    with pytest.raises(ValueError, match=r"right is \(20, 29\)"):
        compute_disparity(img, img[:, :-1], None, p)
    with pytest.raises(ValueError, match="uint8"):
        compute_disparity(img.astype(np.float32), img, None, p)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="uint8"):
        compute_disparity(np.zeros((20, 30, 3), np.uint8), img, None, p)
    with pytest.raises(ValueError, match="numpy array"):
        compute_disparity([[0]], img, None, p)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="top is"):
        compute_disparity(img, img, img[:-1], p)
    with pytest.raises(ValueError, match="top_ratio"):
        compute_disparity(img, img, img, _params(stereo_cfg, 0.0, 16))
    with pytest.raises(ValueError, match="unknown backend"):
        compute_disparity(img, img, None, p, backend="cuda")  # type: ignore[arg-type]


def test_stage_reports_unusable_settings_as_config_error(
    stereo_cfg: DenseStereoConfig, head: TrinocularHead
) -> None:
    from robot.core.errors import ConfigError

    with pytest.raises(ConfigError, match="perception.dense_stereo.*16-bit"):
        DenseStereo(dataclasses.replace(stereo_cfg, window=9, p2=2000), head)


def test_params_are_checked(stereo_cfg: DenseStereoConfig) -> None:
    with pytest.raises(ValueError, match="odd"):
        _params(stereo_cfg, 0.0, window=4)
    with pytest.raises(ValueError, match="p2 >= p1"):
        _params(stereo_cfg, 0.0, p1=700, p2=600)
    with pytest.raises(ValueError, match="16-bit"):
        _params(stereo_cfg, 0.0, window=9, p2=2000)
    with pytest.raises(ValueError, match="num_disparities"):
        _params(stereo_cfg, 0.0, num_disparities=1)


# --------------------------------------------------------------------------- real data


def test_motorcycle_bad2_stays_below_recorded_bound(config: Config) -> None:
    pytest.importorskip("skimage")
    from robot.bench.middlebury import load_motorcycle, score

    pair = load_motorcycle()
    p = StereoParams.from_config(config.perception.dense_stereo, 0.0, pair.disparity_range())
    res = compute_disparity(pair.left, pair.right, None, p)
    s = score(res.disparity, pair.truth)
    assert s.bad2 <= MOTORCYCLE_BAD2_BOUND, f"bad-2 {s.bad2:.2f} > {MOTORCYCLE_BAD2_BOUND}"
    assert s.density > 85.0
