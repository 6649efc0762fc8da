"""A tack weld reaching (almost) to the plates' end: the SWP where the seam's line meets their edge."""

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import swp as vswp
from swpd.vision import tack_at_plate_end
from swpd.vision.fit import fit_curve
from test_tack_at_seam_end import G, _tacked
from vision_synth import butt_joint


@pytest.mark.parametrize("tack_from_px, tack_len_px, level", [
    (0.5, 16.0, 140.0),   # 0.5 px of open seam left between the bead and the plates' edge
    (1.0, 10.0, 140.0),
    (1.0, 24.0, 200.0),   # a long bead brighter than the plates
    (2.0, 16.0, 200.0),
])
def test_seam_end_past_a_tack_at_the_plates_end_is_located(tack_from_px, tack_len_px, level):
    img, truth = _tacked(tack_from_px, tack_len_px, level=level)
    det = vswp.analyse(img, VisionSettings()).detection
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 1.0


def test_band_curvature_not_extrapolated_across_the_tack():
    # the band is seen before the tack only: a curvature fitted there, carried 24 px across the
    # tack, put the SWP 0.5 px off a straight seam
    img, truth = _tacked(1.0, 24.0, level=140.0)
    det = vswp.analyse(img, VisionSettings()).detection
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 0.3


def _straight_curve(x_from: float, x_to: float, y: float):
    xs = np.arange(x_from, x_to + 1e-9, 1.0)
    pts = np.stack([xs, np.full_like(xs, y)], axis=1)
    curve = fit_curve(pts, degree=1, direction=np.array([1.0, 0.0]), origin=pts[0])
    return curve, float(curve.to_frame(pts[-1:])[0][0])


def test_plates_end_found_past_the_tack():
    img, truth = _tacked(1.0, 16.0)
    x_swp, y = truth["swp"]
    curve, s_end = _straight_curve(200.0, x_swp - 17.0 - 1.0, y)   # the ridge stops at the tack
    found = tack_at_plate_end.find_plate_end(img, curve, s_end, 1.25)
    assert found is not None
    assert abs((s_end + found.plates_end) - float(curve.to_frame(np.array([truth["swp"]]))[0][0])) <= 2.0


def test_no_plate_end_where_the_band_is_open_to_it():
    # no tack: the ridge stopped short of an open band (the continuation's case, not this one's)
    img, truth = butt_joint(**G)
    x_swp, y = truth["swp"]
    curve, s_end = _straight_curve(200.0, x_swp - 10.0, y)
    assert tack_at_plate_end.find_plate_end(img, curve, s_end, 1.25) is None


def test_no_plate_end_for_a_line_along_one_plates_edge():
    # a dark line along a dark plate's edge, the table beside it: past the plate's corner the
    # plate side turns to table, the table side (a shadow strip along the edge) barely changes
    h, w = 480, 640
    img = np.full((h, w), 150, np.uint8)
    img[100:238, 100:420] = 50           # the plate, above the line
    img[243:262, 100:420] = 122          # its shadow strip on the table, below the line
    img[238:243, 100:410] = 20           # the dark line, fading 10 px before the corner
    curve, s_end = _straight_curve(150.0, 409.0, 240.0)
    assert tack_at_plate_end.find_plate_end(img, curve, s_end, 2.0) is None


def test_not_for_a_lap_or_tee_analysis():
    # their tack fills the corner beside the step face or web their models measure
    img, truth = _tacked(1.0, 16.0)
    settings = VisionSettings()
    seam, why = vswp._find_seam(img, settings)
    assert seam is not None, why
    edges = vswp._seam_edges(img, seam, settings)
    at_hi, _ = vswp._swp_end_side(seam, img.shape, settings)
    found = tack_at_plate_end.end_at_plate_end(img, seam, at_hi, settings, edges, {})
    assert found is not None
    assert np.linalg.norm(found[0].swp - truth["swp"]) < 1.0
    for joint in ("lap", "tee"):
        declared = VisionSettings(joint=joint)
        assert tack_at_plate_end.end_at_plate_end(img, seam, at_hi, declared, edges, {}) is None
