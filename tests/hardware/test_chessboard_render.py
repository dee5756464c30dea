"""robot/sim/chessboard.py: rendered boards match their ground truth.

(Kept beside the calibration tests it serves; robot/sim/chessboard.py is
owned by the hardware part.)
"""

from __future__ import annotations

import numpy as np
import pytest

from robot.hardware.calibration import find_board
from robot.sim.chessboard import board_corners, make_rig, render_chessboard_pairs

K = np.array([[420.0, 0.0, 330.0], [0.0, 418.0, 236.0], [0.0, 0.0, 1.0]])


def test_detected_corners_match_the_truth() -> None:
    rig = make_rig(K, (640, 480), 0.09, right_rotation_deg=(0.0, 1.0, 0.0))
    pairs = render_chessboard_pairs(np.random.default_rng(3), rig, 3)
    for p in pairs:
        for img, truth in ((p.left, p.corners_left), (p.right, p.corners_right)):
            assert img.shape == (480, 640) and img.dtype == np.uint8
            c = find_board(img, (9, 6))
            assert c is not None
            err = np.linalg.norm(c.reshape(-1, 2) - truth, axis=1)
            assert np.mean(err) < 0.1 and np.max(err) < 0.3
            assert truth.min() > 0 and truth[:, 0].max() < 639 and truth[:, 1].max() < 479


def test_same_seed_same_images() -> None:
    rig = make_rig(K, (320, 240), 0.1)
    a = render_chessboard_pairs(np.random.default_rng(5), rig, 2)
    b = render_chessboard_pairs(np.random.default_rng(5), rig, 2)
    for pa, pb in zip(a, b, strict=True):
        assert np.array_equal(pa.left, pb.left) and np.array_equal(pa.right, pb.right)


def test_geometry_of_the_truth() -> None:
    rig = make_rig(K, (640, 480), 0.12)
    np.testing.assert_allclose(rig.T, [-0.12, 0.0, 0.0], atol=1e-12)
    pts = board_corners((9, 6), 0.025)
    assert pts.shape == (54, 3) and pts[1, 0] == pytest.approx(0.025) and pts[9, 1] == 0.025
    with pytest.raises(ValueError):
        render_chessboard_pairs(np.random.default_rng(0), rig, 0)
