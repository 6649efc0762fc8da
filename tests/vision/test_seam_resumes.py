"""A hose (or wire, or tack) lying across the seam is not the seam's end.

Random cell 1144: a hose across a butt seam on a dark table; the plates seemed to end at its
edge, which passed every end test (straight, across the seam, and on the table the hose is
about the table's grey, so it did not visibly run on past the plates): the old detector
answered the hose's edge, 94 px short of the SWP, at confidence 0.94. Here the same thing,
drawn: the old detector answered the hose's edge 62-97 px short at confidence 0.65-1.0. Past
the hose the seam shows again - the same dark line between the same plates - which a plate's
real end never shows (:mod:`swpd.vision.seam_resumes`).
"""

import cv2
import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import seam_resumes
from swpd.vision import swp as vswp
from vision_synth import butt_joint

SWP = (420.3, 240.6)


def _plates(**kw):
    return butt_joint(size=(640, 480), swp=SWP, length=300, plate_width=90, blur=1.2, noise=1.5, gap=3.0,
                      plate_a=170.0, plate_b=160.0, table=60.0, gap_level=30.0, **kw)


def _with_band(img, through, width, level, angle_deg=75.0):
    """``img`` with a straight band (a hose, a slot) of ``width`` px and grey ``level`` through
    the point ``through`` at ``angle_deg`` from +x, soft-edged, over everything."""
    f = img.astype(np.float32)
    mask = np.zeros_like(f)
    d = np.array([np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))])
    p1, p2 = np.asarray(through) - 800 * d, np.asarray(through) + 800 * d
    cv2.line(mask, tuple(int(v) for v in p1), tuple(int(v) for v in p2), 1.0, int(width))
    mask = cv2.GaussianBlur(mask, (0, 0), 1.2)
    return np.clip(np.round(f * (1 - mask) + level * mask), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("hose_x, width, level", [(360, 24, 70.0), (340, 30, 55.0), (370, 20, 120.0)])
def test_a_hose_across_the_seam_is_not_its_end(hose_x, width, level):
    img, _ = _plates()
    img = _with_band(img, (hose_x, SWP[1]), width, level)
    det = vswp.detect_swp(img, VisionSettings())
    assert not det.ok, (det.swp_px, det.confidence)
    assert "runs on" in det.reason
    assert det.factors.get("resumes") == 0.0


def test_the_seam_seen_again_past_the_hose_is_measured():
    img, truth = _plates()
    img = _with_band(img, (360, SWP[1]), 24, 70.0)
    # the hose's near edge, where the old detector put the SWP, and the seam in from there
    hose_edge = np.array([346.4, SWP[1]])
    seam = [tuple(hose_edge - truth["seam_dir"] * (-2 * i)) for i in range(60)]
    r = seam_resumes.seam_resumes_past(img, tuple(hose_edge), seam)
    assert r is not None
    # 24 px wide across at 75 deg to the seam: ~25 px along the seam to its far side
    assert 18 <= r.start_px <= 34, r


def test_plates_without_a_hose_are_still_found():
    img, truth = _plates()
    det = vswp.detect_swp(img, VisionSettings())
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 0.3
    assert "resumes" not in det.factors


def test_a_dark_line_on_the_table_in_line_with_the_seam_is_not_the_seam():
    """A table slot carrying on the seam's line past the plates' end: the table's grey beside
    it, not the plates', so the end stands."""
    img, truth = _plates()
    img = _with_band(img, (SWP[0] + 60, SWP[1]), 3, 25.0, angle_deg=0.0)
    img[:, : int(SWP[0]) + 4] = _plates()[0][:, : int(SWP[0]) + 4]   # the slot on the table only
    det = vswp.detect_swp(img, VisionSettings())
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 0.5
