"""A declared tee with a tack weld in its corner near the seam end: the web's face is judged on
the open crevice before the tack (:mod:`swpd.vision.tee_tack`), not on the tack's bead."""

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.sim import random_scene
from swpd.stereo import calibration
from swpd.vision import swp as vswp
from swpd.vision import tee_tack
from vision_synth import butt_joint

ROOT = Path(__file__).resolve().parents[2]
TEE = replace(VisionSettings(), joint="tee")
G = dict(size=(640, 480), swp=(420.3, 240.6), length=260, plate_width=110, gap=2.0, noise=1.0, plate_a=170.0)
#: random cell (dev seed): a tee whose left view has a tack 10 px long ending ~10 px before the
#: flange's edge; refused "no workpiece boundary" while the face was judged on the tack
TACKED_TEE_SEED = 1165


def _tacked(web_face: float, tack_from_px: float, tack_len_px: float, level: float = 140.0):
    """A crevice between a flange (170) and a face of grey ``web_face`` (a tee seen from the
    crevice's side: two surfaces of their own level, the flange's top edge across both), with a
    tack (a blurred blob of ``level``) over it from ``tack_from_px`` to ``tack_from_px +
    tack_len_px`` inside the edge."""
    img, truth = butt_joint(**G, plate_b=web_face)
    x_swp, y = truth["swp"]
    mask = np.zeros(img.shape, np.float32)
    centre = (int(round(x_swp - tack_from_px - tack_len_px / 2)), int(round(y)))
    cv2.ellipse(mask, centre, (int(tack_len_px / 2), 6), 0, 0, 360, 1.0, -1)
    mask = cv2.GaussianBlur(mask, (0, 0), 1.0)
    out = img.astype(np.float32) * (1 - mask) + level * mask
    return np.clip(np.round(out), 0, 255).astype(np.uint8), truth


def test_without_a_tack_the_stations_are_the_usual_ones():
    for b_end in (0.0, 2.7, -1.3):
        expected = np.arange(b_end - 24.0, b_end - 4.0, 1.0)
        assert np.array_equal(tee_tack.web_face_stations(b_end, None), expected)
        # a tack wholly before the sampled stretch does not move it
        assert np.array_equal(tee_tack.web_face_stations(b_end, (b_end - 40.0, b_end - 30.0)), expected)


def test_over_a_tack_the_stations_end_before_it():
    ss = tee_tack.web_face_stations(2.0, (-14.0, -6.0))
    assert len(ss) == tee_tack.WEB_FACE_SPAN_PX
    assert ss.max() < -14.0 - tee_tack.WEB_FACE_END_GAP_PX + 1.0 and ss.min() >= -14.0 - 24.0
    # either order of the tack's two ends
    assert np.array_equal(ss, tee_tack.web_face_stations(2.0, (-6.0, -14.0)))


@pytest.mark.parametrize("web_face, tack_from, tack_len", [(90.0, 7, 16), (70.0, 10, 20), (70.0, 7, 16)])
def test_a_tacked_tee_is_located_beyond_the_tack(web_face, tack_from, tack_len):
    img, truth = _tacked(web_face, tack_from, tack_len)
    det = vswp.analyse(img, TEE).detection
    assert det.ok, det.reason
    assert np.hypot(*np.subtract(det.swp_px, truth["swp"])) < 0.5


def test_a_tacked_butt_declared_a_tee_stays_refused():
    # two plates of one level: no web face before the tack either
    img, _ = _tacked(160.0, 7, 16)
    assert not vswp.analyse(img, TEE).detection.ok


@pytest.mark.slow
def test_a_rendered_tacked_tee_view_is_found():
    base = calibration.load(ROOT / "config" / "calibration.example.yaml")
    r = random_scene.render_cell(random_scene.draw(TACKED_TEE_SEED, base))
    assert r.truth["joint"] == "tee"
    det = vswp.analyse(r.left, TEE).detection
    assert det.ok, det.reason
    assert np.hypot(*np.subtract(det.swp_px, r.truth["swp_px"]["left"])) < 1.0
