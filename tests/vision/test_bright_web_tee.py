"""A declared tee whose web shows no face beside the crevice (a web as bright as the flange,
:mod:`swpd.vision.bright_web`): kept only when both views are confident and their SWPs match."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.sim import random_scene
from swpd.stereo import calibration
from swpd.vision import bright_web, detect_pair
from swpd.vision.swp import Analysis, ImageDetection

ROOT = Path(__file__).resolve().parents[2]
#: random cell (dev seed), a tee whose two views show no web face; both SWPs located 0.06 /
#: 0.38 px off the truth when the web-face test is waived
BRIGHT_WEB_TEE_SEED = 1001
#: a tee cell whose left view, without the web-face test, takes a dark line 375 px off the SWP at
#: confidence 0.89; the right view is found (0.9 px) with its web face
CLUTTER_TEE_SEED = 1224
NO_FACE = "tee joint: no wide web face beside the crevice (is the workpiece a tee joint?)"


def _an(ok, swp=(100.0, 80.0), reason=""):
    return Analysis(ImageDetection(swp_px=swp, ok=ok, confidence=0.9 if ok else 0.0, reason=reason))


def test_the_web_face_test_is_waived_only_inside_the_context():
    assert not bright_web.web_face_optional()
    with bright_web.without_web_face():
        assert bright_web.web_face_optional()
    assert not bright_web.web_face_optional()


@pytest.mark.parametrize("match, again_ok, kept", [(True, True, True), (False, True, False), (True, False, False)])
def test_a_rescued_view_is_kept_only_when_both_agree(monkeypatch, match, again_ok, kept):
    monkeypatch.setattr(bright_web, "views_match", lambda a, b, calib: match)
    left, right = _an(False, None, NO_FACE), _an(True)
    again = _an(again_ok, (101.0, 80.0))
    seen = []

    def analyse_again(side):
        seen.append((side, bright_web.web_face_optional()))
        return again

    out_l, out_r = bright_web.rescue_pair(left, right, analyse_again, calib=object())
    assert seen == [("left", True)]                       # only the refused view, the test waived
    assert (out_l is again) == kept and out_r is right
    assert ("the two views' SWPs agree" in out_l.detection.reason) == kept


def test_nothing_is_analysed_again_without_a_calibration_or_such_a_refusal():
    calls = []
    left, right = _an(False, None, NO_FACE), _an(True)
    assert bright_web.rescue_pair(left, right, calls.append, calib=None) == (left, right)
    other = _an(False, None, "no seam: no long thin dark line in the image")
    assert bright_web.rescue_pair(other, right, calls.append, calib=object()) == (other, right)
    assert calls == []


def _detect(seed):
    base = calibration.load(ROOT / "config" / "calibration.example.yaml")
    cell = random_scene.draw(seed, base)
    r = random_scene.render_cell(cell)
    assert r.truth["joint"] == "tee"
    return r, detect_pair(r.left, r.right, replace(VisionSettings(), joint="tee"), cell.calib)


@pytest.mark.slow
def test_a_bright_web_tee_is_found_in_both_views():
    r, (dl, dr) = _detect(BRIGHT_WEB_TEE_SEED)
    assert dl.ok and dr.ok, (dl.reason, dr.reason)
    for side, det in (("left", dl), ("right", dr)):
        assert np.hypot(*np.subtract(det.swp_px, r.truth["swp_px"][side])) < 0.6
        assert "no web face seen" in det.reason


@pytest.mark.slow
def test_clutter_taken_for_the_crevice_in_one_view_stays_refused():
    r, (dl, dr) = _detect(CLUTTER_TEE_SEED)
    assert not dl.ok and bright_web.NO_WEB_FACE in dl.reason
    assert dr.ok and np.hypot(*np.subtract(dr.swp_px, r.truth["swp_px"]["right"])) < 1.0
