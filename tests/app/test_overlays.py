"""Pictures of stage outputs: image marks, colour maps, floor images (no viser)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.overlays import (
    BAND_RGB,
    EDGE_RGB,
    FLOOR_MAX_CELLS,
    FREE_SPACE_PALETTE,
    MARGINAL_RGB,
    OCCUPANCY_PALETTE,
    command_arc,
    disparity_rgb,
    draw_edge_marks,
    extend_segments,
    free_space_classes,
    grid_picture,
    match_colours,
    occupancy_classes,
    polyline_segments,
    segment_boxes,
    turn_arc,
    yaw_quaternions,
)


def test_match_colours_follow_the_column_and_are_distinct() -> None:
    c = match_colours(np.array([0.0, 100.0, 200.0, 319.0]), 320)
    assert c.shape == (4, 3) and c.dtype == np.uint8
    assert len({tuple(row) for row in c}) == 4
    assert tuple(c[0]) == pytest.approx((255, 25, 25), abs=30)  # left is red
    np.testing.assert_array_equal(match_colours(np.array([100.0]), 320)[0], c[1])
    assert match_colours(np.zeros(0), 320).shape == (0, 3)


def test_edge_marks_land_on_their_columns_in_the_band() -> None:
    img = np.zeros((240, 320, 3), np.uint8)
    colours = match_colours(np.array([100.0]), 320)
    draw_edge_marks(
        img,
        (55, 65),
        np.array([40.0, 100.0, 250.0]),
        np.array([100.0]),
        colours,
        marginal=np.array([250.0]),
    )
    mid = 60
    # Anti-aliased lines: the column's pixel carries most of the colour.
    np.testing.assert_allclose(img[mid, 40], EDGE_RGB, atol=40)  # an edge
    np.testing.assert_allclose(img[mid, 250], MARGINAL_RGB, atol=40)  # a marginal edge
    # The matched edge's tick reaches past the band, in its match colour.
    for row in (mid, 55 - 4, 64 + 4):
        np.testing.assert_allclose(img[row, 100], colours[0], atol=40)
    assert tuple(img[mid, 40 - 3]) == (0, 0, 0)  # nothing between the marks
    assert tuple(img[54, 10]) == BAND_RGB and tuple(img[65, 10]) == BAND_RGB
    assert not img[0:40].any() and not img[80:].any()  # only near the band
    with pytest.raises(ValueError, match="draw_edge_marks"):
        draw_edge_marks(
            np.zeros((10, 10), np.uint8),
            (2, 4),
            np.zeros(0),
            np.zeros(0),
            np.zeros((0, 3), np.uint8),
        )


def test_edge_marks_are_sub_pixel_and_clip_at_the_image_border() -> None:
    img = np.zeros((40, 64, 3), np.uint8)
    draw_edge_marks(
        img, (0, 6), np.array([10.5]), np.array([63.0]), np.array([[0, 255, 0]], np.uint8)
    )
    row = img[3, :, 0].astype(int)
    assert row[10] > 0 and row[11] > 0  # anti-aliased between two columns
    assert img[0:6, 63, 1].max() > 0


def test_disparity_colours_near_red_far_blue_invalid_black() -> None:
    d = np.array([[1.0, 60.0, np.nan, 30.0]], np.float32)
    valid = np.array([[True, True, True, False]])
    rgb = disparity_rgb(d, valid, 64.0)
    assert rgb.shape == (1, 4, 3) and rgb.dtype == np.uint8
    far, near = rgb[0, 0].astype(int), rgb[0, 1].astype(int)
    assert far[2] > far[0] and near[0] > near[2]
    assert not rgb[0, 2].any() and not rgb[0, 3].any()  # NaN and invalid are black


def test_grid_picture_crops_upsamples_and_keeps_rows_along_y() -> None:
    classes = np.zeros((100, 200), np.uint8)
    classes[40:50, 60:80] = 1
    classes[45, 70] = 2
    res, origin = 0.05, (-3.0, -2.0)
    pic = grid_picture(classes, OCCUPANCY_PALETTE, origin, res, classes > 0)
    assert pic is not None
    r0, c0, r1, c1 = pic.cells
    assert (r0, c0, r1, c1) == (38, 58, 52, 82)  # 2 cells of margin
    k = pic.image.shape[0] // (r1 - r0)
    assert k > 1 and pic.image.shape[:2] == ((r1 - r0) * k, (c1 - c0) * k)
    assert pic.width == pytest.approx((c1 - c0) * res) and pic.height == pytest.approx(
        (r1 - r0) * res
    )
    # Image row i is grid row r0 + i: the occupied cell (45, 70) sits where its
    # centre is, measured from the image's lower-left corner (row 0 at -y).
    px = pic.image[(45 - r0) * k + k // 2, (70 - c0) * k + k // 2]
    np.testing.assert_array_equal(px, OCCUPANCY_PALETTE[2])
    left = pic.center[0] - pic.width / 2.0
    bottom = pic.center[1] - pic.height / 2.0
    assert left + (70 - c0 + 0.5) * res == pytest.approx(origin[0] + 70.5 * res)
    assert bottom + (45 - r0 + 0.5) * res == pytest.approx(origin[1] + 45.5 * res)
    assert (
        grid_picture(classes, OCCUPANCY_PALETTE, origin, res, np.zeros_like(classes, bool)) is None
    )
    with pytest.raises(ValueError, match="grid_picture"):
        grid_picture(classes, OCCUPANCY_PALETTE, origin, res, np.zeros((3, 3), bool))


def test_grid_picture_pools_huge_grids_keeping_obstacles() -> None:
    n = FLOOR_MAX_CELLS * 2 + 10
    classes = np.ones((8, n), np.uint8)
    classes[3, 1001] = 2  # one occupied cell in a long row
    pic = grid_picture(classes, OCCUPANCY_PALETTE, (0.0, 0.0), 0.05, classes > 0)
    assert pic is not None
    assert pic.image.shape[1] <= FLOOR_MAX_CELLS
    hits = np.all(pic.image == OCCUPANCY_PALETTE[2], axis=-1)
    assert hits.sum() == 1  # the obstacle survives pooling, once
    assert pic.width == pytest.approx(n * 0.05)


def test_class_rasters() -> None:
    free = np.array([[True, False, False]])
    occ = np.array([[False, True, False]])
    np.testing.assert_array_equal(occupancy_classes(free, occ), [[1, 2, 0]])
    seen = np.array([[True, True, False, True]])
    np.testing.assert_array_equal(
        free_space_classes(
            seen, np.array([[True, False, False, False]]), np.array([[False, False, False, True]])
        ),
        [[2, 1, 0, 3]],
    )
    low = free_space_classes(
        seen, seen, np.zeros_like(seen), np.array([[False, True, False, False]])
    )
    np.testing.assert_array_equal(low, [[2, 4, 0, 2]])
    assert FREE_SPACE_PALETTE[0, 3] == 0  # nothing known is transparent
    assert len(FREE_SPACE_PALETTE) == 5


def test_segment_boxes_stand_on_their_segments() -> None:
    c, q, e = segment_boxes(
        np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([[2.0, 0.0], [1.0, 3.0]]), 0.1, 0.0, 1.2
    )
    np.testing.assert_allclose(c, [[1.0, 0.0, 0.6], [1.0, 2.0, 0.6]], atol=1e-6)
    np.testing.assert_allclose(e, [[2.0, 0.1, 1.2], [2.0, 0.1, 1.2]], atol=1e-6)
    np.testing.assert_allclose(q[1], yaw_quaternions(np.array([math.pi / 2]))[0], atol=1e-6)
    assert segment_boxes(np.zeros((0, 2)), np.zeros((0, 2)), 0.1, 0.0, 1.0)[0].shape == (0, 3)


def test_lines_arcs_and_extensions() -> None:
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    assert polyline_segments(tri, 0.1, closed=True).shape == (3, 2, 3)
    assert polyline_segments(tri, 0.1, closed=False).shape == (2, 2, 3)
    assert polyline_segments(tri[:1], 0.1, closed=True).shape == (0, 2, 3)
    ext = extend_segments(np.array([[[0.0, 0.0], [2.0, 0.0]]]), 1.0)
    np.testing.assert_allclose(ext, [[[-1.0, 0.0], [3.0, 0.0]]])
    straight = command_arc(0.5, 0.0, 2.0)
    np.testing.assert_allclose(straight[-1], [1.0, 0.0])
    left = command_arc(0.5, 0.5, 2.0 * math.pi)  # half a circle of radius 1
    np.testing.assert_allclose(left[-1], [0.0, 2.0], atol=1e-9)
    spin = turn_arc(-1.0, 1.0, 0.5)
    np.testing.assert_allclose(np.hypot(spin[:, 0], spin[:, 1]), 0.5)
    assert spin[-1, 1] < 0  # turning right sweeps clockwise
