"""A small plate's corners inside the boundary search's corridor: the boundary is still found."""

import numpy as np

from swpd.config import VisionSettings
from swpd.vision import plate_corner
from swpd.vision import swp as vswp
from vision_synth import butt_joint

# plates 18 px wide beside the gap: the corners where the boundary turns into the plates' side
# edges lie inside the 30 px corridor the coarse step searches beside the seam end
SMALL = dict(size=(400, 300), swp=(260.3, 150.6), length=160, gap=2.0, plate_width=18.0, noise=1.0)


def test_small_plates_end_is_located():
    img, truth = butt_joint(**SMALL)
    det = vswp.analyse(img, VisionSettings()).detection
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 0.3


def test_a_bent_chain_is_cut_at_its_corners():
    # an L: 20 px along x, then 15 px along y; the cut keeps each straight run whole
    chain = np.array([[x, 0] for x in range(21)] + [[20, y] for y in range(1, 16)], float)
    pieces = plate_corner.corner_pieces(chain)
    assert len(pieces) == 2
    assert np.all(pieces[0][:, 1] == 0) and len(pieces[0]) == 21
    assert np.all(pieces[1][:, 0] == 20) and len(pieces[1]) == 16


def test_sides_that_meet_the_seam_apart_are_no_boundary():
    pts = np.zeros((6, 2))
    assert plate_corner.agreeing_sides({-1: [(0.4, pts)], 1: [(0.9, pts)]}) != {}
    assert plate_corner.agreeing_sides({-1: [(0.4, pts)], 1: [(4.0, pts)]}) == {}  # a lap's step, clutter
    assert plate_corner.agreeing_sides({-1: [(0.4, pts)], 1: []}) == {}
