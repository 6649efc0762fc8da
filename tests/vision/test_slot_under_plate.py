"""A fixture slot that passes under a dark plate on a bright table (outside rendered pairs).

The slot's piece between the image border and the plate is a long dark line that outscores the
seam (the candidates are weighed by the brightness beside them) and ends at the plate's edge as a
seam ends at its plate's: the old detector located the slot's end at confidence 0.91, 118 px off.
Past the plate's corner it is the samples *beyond* the edge that change (the plate ends, the
table beside the slot goes on): the occlusion test refuses such an end
(:data:`swpd.vision.occlusion.COVERED_LINE_TEST`), and the next-ranked lines wholly in view are
tried (:mod:`swpd.vision.seam_retry`).
"""

import cv2
import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import seam_on_table, seam_retry
from swpd.vision import swp as vswp
from vision_synth import butt_joint

BIG = dict(size=(768, 576), swp=(420.3, 290.6), length=260, plate_width=110, blur=0.8, noise=1.5, gap=3.0)


def _slotted(seam: bool, slot_x: float, width: float = 8.0):
    """Dark plates (85 / 95) on a bright table (190), a slot (~110 darker) from the top to the bottom
    border under the plates; ``seam`` False: the plates butt without a visible gap."""
    img, truth = butt_joint(**BIG, plate_a=95.0, plate_b=85.0, table=190.0, gap_level=10.0 if seam else 90.0)
    f = img.astype(np.float32)
    bar = np.zeros_like(f)
    cv2.rectangle(bar, (int(slot_x - width / 2), 0), (int(slot_x + width / 2), f.shape[0]), 1.0, -1)
    bar = cv2.GaussianBlur(bar, (0, 0), 1.0)
    f = np.where(f < 140, f, f - 110 * bar)  # the plates cover the slot
    return np.clip(np.round(f), 0, 255).astype(np.uint8), truth


def test_a_slots_end_under_a_plate_is_not_a_seam_end():
    img, _ = _slotted(seam=False, slot_x=380.0)
    det = vswp.detect_swp(img, VisionSettings())
    assert not det.ok, (det.swp_px, det.confidence)


@pytest.mark.parametrize("slot_x", [300.0, 380.0])
def test_the_seam_passed_over_for_a_slot_is_found(slot_x):
    img, truth = _slotted(seam=True, slot_x=slot_x)
    det = vswp.detect_swp(img, VisionSettings())
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 0.4


def test_a_retried_line_must_be_wholly_in_view(monkeypatch):
    # (the slot's pieces as candidates: seam_on_table vetoes them, the test below)
    monkeypatch.setattr(seam_on_table, "ON_TABLE_SHARE", 2.0)
    img, _ = _slotted(seam=True, slot_x=380.0)
    settings = VisionSettings()
    seams = [vswp._find_seam_at(img, settings, 2, vswp.FIRST_PASS_DEPTH_MAD, rank)[0] for rank in range(3)]
    # the slot's two pieces run out of the image at the top and the bottom; the seam does not
    assert [seam_retry.whole_line_in_view(s, img.shape) for s in seams] == [False, False, True]


def test_the_slots_pieces_have_the_table_on_both_sides():
    # the slot's pieces lie on the table (seam_on_table): the seam is the only candidate left
    img, truth = _slotted(seam=True, slot_x=380.0)
    settings = VisionSettings()
    seams = [vswp._find_seam_at(img, settings, 2, vswp.FIRST_PASS_DEPTH_MAD, rank)[0] for rank in range(2)]
    assert seams[1] is None and seam_retry.whole_line_in_view(seams[0], img.shape)
    ends = seams[0].curve.point_at(np.array([seams[0].s_lo, seams[0].s_hi]))
    assert np.min(np.hypot(*(ends - np.asarray(truth["swp"])).T)) < 10
