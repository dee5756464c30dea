"""Procedural textures: determinism, sizes, enough texture for stereo, the marks."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from robot.core.geometry import SE2
from robot.sim import textures as tx
from robot.sim.world import TEXTURES, HomeBase, Surface

TEXEL = 0.01
WALL = (6.4, 2.6)
FLOOR = (6.4, 6.4)


def local_std(grey: np.ndarray, window: int = 9) -> np.ndarray:
    g = grey.astype(np.float32)
    m = cv2.blur(g, (window, window))
    m2 = cv2.blur(g * g, (window, window))
    return np.sqrt(np.maximum(m2 - m * m, 0.0))[window:-window, window:-window]


@pytest.mark.parametrize("kind", TEXTURES)
@pytest.mark.parametrize("role,size", [("wall", WALL), ("floor", FLOOR), ("object", (3.2, 1.0))])
def test_every_kind_has_the_size_asked_and_texture_for_stereo(
    kind: str, role: str, size: tuple[float, float]
) -> None:
    surf = Surface(kind, 150.0, (170, 150, 130), 3)
    tex = tx.surface_texture(surf, role, size, TEXEL)
    h_expected = round(size[1] / TEXEL) if role == "floor" else math.ceil(size[1] / TEXEL)
    assert tex.grey.shape == (h_expected, round(size[0] / TEXEL))
    assert tex.rgb.shape == tex.grey.shape + (3,)
    assert tex.grey.dtype == np.uint8 and tex.rgb.dtype == np.uint8
    assert tex.wrap_s and tex.wrap_t == (role == "floor")
    if kind != "glass":  # a display case front is dark and smooth, as real glass is
        assert 0.6 * 150 < tex.grey.mean() < 1.25 * 150
        # Dense SAD stereo needs contrast in (almost) every 9x9 window.
        assert (local_std(tex.grey) > 3.0).mean() > 0.97
    else:
        assert tex.grey.mean() < 0.8 * 150


def test_same_seed_same_texels_other_seed_other_texels() -> None:
    a = tx.surface_texture(Surface("posters", 170.0, (190, 180, 160), 5), "wall", WALL, TEXEL)
    b = tx.surface_texture(Surface("posters", 170.0, (190, 180, 160), 5), "wall", WALL, TEXEL)
    c = tx.surface_texture(Surface("posters", 170.0, (190, 180, 160), 6), "wall", WALL, TEXEL)
    assert np.array_equal(a.grey, b.grey) and np.array_equal(a.rgb, b.rgb)
    assert not np.array_equal(a.grey, c.grey)


@pytest.mark.parametrize("kind", ["plain", "posters", "fabric"])
def test_periodic_textures_wrap_without_a_seam(kind: str) -> None:
    tex = tx.surface_texture(Surface(kind, 150.0, (150, 150, 150), 2), "floor", FLOOR, TEXEL)
    g = tex.grey.astype(np.float64)
    adjacent = np.abs(np.diff(g, axis=1)).mean()
    assert np.abs(g[:, 0] - g[:, -1]).mean() < 2.0 * adjacent
    adjacent_rows = np.abs(np.diff(g, axis=0)).mean()
    assert np.abs(g[0] - g[-1]).mean() < 2.0 * adjacent_rows


def test_walls_have_a_dark_skirting_board_and_posters_with_edges() -> None:
    tex = tx.surface_texture(
        Surface("posters", 190.0, (210, 204, 188), 11), "wall", (25.6, 2.7), TEXEL
    )
    skirting = tex.grey[: int(0.08 / TEXEL)].astype(float).mean()
    above = tex.grey[int(0.3 / TEXEL) : int(0.8 / TEXEL)].astype(float).mean()
    assert skirting < 0.5 * above
    # Posters: saturated colour at poster height and strong vertical edges there.
    band = tex.rgb[int(1.3 / TEXEL) : int(1.7 / TEXEL)].astype(float)
    chroma = band.max(axis=2) - band.min(axis=2)
    assert (chroma > 80).mean() > 0.02
    grey_band = tex.grey[int(1.3 / TEXEL) : int(1.7 / TEXEL)].astype(float)
    edge_cols = (np.abs(np.diff(grey_band, axis=1)) > 40).mean(axis=0) > 0.5
    assert edge_cols.sum() >= 10  # both sides of several posters


def test_door_leaf_has_its_size_frame_and_handle_at_the_free_edge() -> None:
    surf = Surface("door", 90.0, (112, 76, 46), 21)
    tex = tx.door_texture(surf, 0.9, 2.05, TEXEL)
    assert tex.grey.shape == (205, 90)
    assert not tex.wrap_s and not tex.wrap_t
    handle = tex.grey[int(1.0 / TEXEL) : int(1.04 / TEXEL), int(0.7 / TEXEL) : int(0.85 / TEXEL)]
    hinge_side = tex.grey[
        int(1.0 / TEXEL) : int(1.04 / TEXEL), int(0.05 / TEXEL) : int(0.2 / TEXEL)
    ]
    assert handle.mean() > hinge_side.mean() + 60
    # The edge banding is darker than the leaf beside it.
    assert tex.grey[:, :2].mean() < tex.grey[:, 10:20].mean()


def test_head_has_a_skin_face_in_front_and_hair_behind() -> None:
    skin, hair = (224, 172, 140), (40, 30, 25)
    tex = tx.head_texture(skin, hair, 2 * math.pi * 0.1, 0.25, TEXEL)
    w = tex.grey.shape[1]
    cheek = tex.rgb[int(0.45 * 25), w // 2 + 4].astype(float)
    back = tex.rgb[int(0.45 * 25), 1].astype(float)
    assert np.allclose(cheek, skin, atol=25)
    assert np.allclose(back, hair, atol=25)


def test_home_marking_lies_at_the_home_pose_of_a_world_aligned_tile() -> None:
    home = HomeBase(SE2(1.0, 2.0, 0.0), (0.8, 0.8))
    tex = tx.home_texture(home, 6.4, TEXEL)
    assert tex.wrap_s and tex.wrap_t
    # Yellow frame 0.38 m from the centre along x (row = y / texel, column = x / texel).
    r, c = int(2.0 / TEXEL), int((1.0 + 0.38) / TEXEL)
    frame = tex.rgb[r - 20 : r + 20, c].astype(float)
    assert (frame[:, 0] > 180).any() and (frame[:, 2] < 80).any()
    assert tex.rgb[int(4.0 / TEXEL), int(4.0 / TEXEL)].max() < 10  # off the marking


def test_mip_levels_halve_and_keep_the_mean() -> None:
    tex = tx.surface_texture(Surface("tiles", 140.0, (150, 150, 150), 1), "floor", FLOOR, TEXEL)
    levels = tx.mip_levels(tex)
    assert len(levels) == tx.MIP_LEVELS
    for i, lev in enumerate(levels):
        assert lev.grey.shape == (640 >> i, 640 >> i)
        assert lev.texel == pytest.approx(TEXEL * 2**i)
        assert abs(float(lev.grey.mean()) - float(tex.grey.mean())) < 1.0


def test_bad_texture_requests_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown texture 'velvet'"):
        tx.surface_texture(Surface("velvet"), "wall", WALL, TEXEL)
    with pytest.raises(ValueError, match="unknown role 'roof'"):
        tx.surface_texture(Surface("plain"), "roof", WALL, TEXEL)
    with pytest.raises(ValueError, match="texel must be a positive size"):
        tx.surface_texture(Surface("plain"), "wall", WALL, 0.0)
