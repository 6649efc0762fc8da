"""A tack weld near the seam's end that leaves the band shallower, not gone (:mod:`swpd.vision.shallow_tack`)."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.sim import random_scene
from swpd.stereo import calibration
from swpd.vision import detect_pair, shallow_tack, tack_end
from swpd.vision.fit import fit_curve

ROOT = Path(__file__).resolve().parents[2]
PLATE, GAP, TABLE = 160.0, 40.0, 70.0
Y, HALF_GAP, PLATE_END = 100.0, 1.5, 300.0
TACK = (262.0, 284.0)  # the tack's extent along the seam (x, px); open seam beyond it to PLATE_END


def _plates(tack=TACK, band_share=0.4, bead=PLATE, table_line=False):
    """Two plates meeting in a dark gap along y = Y up to their end at x = PLATE_END (the table
    beyond); over ``tack`` the gap is filled to ``core_share`` of its depth (the band stays
    ``1 - core_share`` as deep) and the bead spreads 18 px over the plates at their level."""
    img = np.full((200, 400), TABLE, np.float32)
    img[40:161, :int(PLATE_END)] = PLATE
    img[int(Y - HALF_GAP):int(Y + HALF_GAP) + 1, :int(PLATE_END)] = GAP
    if table_line:  # a dark line on the table in line with the seam
        img[int(Y - HALF_GAP):int(Y + HALF_GAP) + 1, int(PLATE_END) + 4:] = GAP
    core = PLATE - band_share * (PLATE - GAP)
    x0, x1 = tack
    img[int(Y) - 18:int(Y) + 19, int(x0):int(x1)] = bead
    img[int(Y - HALF_GAP):int(Y + HALF_GAP) + 1, int(x0):int(x1)] = core
    img = cv2.GaussianBlur(img, (0, 0), 0.8)
    img += np.random.default_rng(3).normal(0, 1.0, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def _ridge_to(x_end: float):
    """The seam's local curve (outwards, +x) from x = 200 to the ridge's end ``x_end``."""
    xs = np.arange(200.0, x_end + 0.5)
    pts = np.stack([xs, np.full_like(xs, Y)], axis=1)
    curve = fit_curve(pts, degree=1, direction=np.array([1.0, 0.0]), origin=pts[0])
    return curve, float(curve.to_frame(pts[-1:])[0][0])


@pytest.mark.parametrize("bead", [PLATE, 95.0])
def test_a_shallow_tack_is_bridged_to_the_open_seam_beyond(bead):
    img = _plates(bead=bead)
    curve, s_end = _ridge_to(TACK[0] - 1.0)
    # the first rule sees no interruption (the band across a bead at the plates' level is 0.4 as
    # deep as the seam), or a dark bead beside the seam as the plates' end
    assert tack_end.bridge_tack(img, curve, s_end, HALF_GAP) is None
    bridge = shallow_tack.bridge_shallow_tack(img, curve, s_end, HALF_GAP)
    assert bridge is not None
    # the band's fit leaves out the tack: it resumes at the tack's outer end, and the points
    # found beyond lie on the open seam up to the plates' end
    assert abs(bridge.band_from[0] - TACK[1]) <= 2.0
    assert abs(bridge.tack_from[0] - TACK[0]) <= 2.5
    assert np.all(np.abs(bridge.points[:, 1] - Y) < 0.5)
    assert bridge.points[:, 0].max() <= PLATE_END + 1.0
    assert bridge.points[:, 0].min() >= TACK[1] - 2.0


def test_no_bridge_where_the_tack_reaches_the_plates_end():
    # no open seam beyond the tack: the band "resumes" only on the table, whose level is not the plates'
    img = _plates(tack=(TACK[0], PLATE_END), table_line=True)
    curve, s_end = _ridge_to(TACK[0] - 1.0)
    assert shallow_tack.bridge_shallow_tack(img, curve, s_end, HALF_GAP) is None


def test_no_bridge_where_the_band_goes_on():
    # no tack at all: the ridge stopped short, the band runs on at full depth - not a tack
    img = _plates(band_share=1.0)
    curve, s_end = _ridge_to(TACK[0] - 1.0)
    assert shallow_tack.bridge_shallow_tack(img, curve, s_end, HALF_GAP) is None


def test_not_for_a_tee():
    from dataclasses import replace

    settings = replace(VisionSettings(), joint="tee")
    assert shallow_tack.end_beyond_shallow_tack(np.zeros((10, 10), np.uint8), None, True, settings, None, {}) is None


@pytest.mark.slow
def test_random_cell_with_a_tack_near_both_views_swp():
    # a rendered cell (exact truth): a v-groove whose ridge stops at a round tack 15-20 px before
    # the SWP in both views; the old end step refused both ("no workpiece boundary")
    base = calibration.load(ROOT / "config" / "calibration.example.yaml")
    cell = random_scene.draw(1266, base)
    r = random_scene.render_cell(cell)
    assert r.truth["qualified"]
    dl, dr = detect_pair(r.left, r.right, VisionSettings(), cell.calib)
    for side, det in (("left", dl), ("right", dr)):
        assert det.ok, det.reason
        assert np.hypot(*np.subtract(det.swp_px, r.truth["swp_px"][side])) < 1.0
