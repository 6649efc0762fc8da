"""A declared lap whose step one view does not show and the other view does
(:mod:`swpd.vision.lap_step_view`): the view without the step is judged by its other factors."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.sim import random_scene
from swpd.stereo import calibration
from swpd.vision import detect_pair
from swpd.vision import lap_step_view as lsv
from swpd.vision.swp import STEP_JOG_PX, Analysis, ImageDetection

ROOT = Path(__file__).resolve().parents[2]
#: random cell (dev seed), a lap: its left view shows no step at either end (0.1 px), the right
#: one steps by 2.2 px; both SWPs located within 0.3 px of the truth
UNSEEN_STEP_LAP_SEED = 1233


def _view(ok=True, jog=0.0, ewp_jog=None, unseen=False, factors=None, swp=(100.0, 80.0)):
    f = dict(factors or {"fit": 0.9, "agree": 1.0})
    if unseen:
        f["band"] = 0.05
    conf = float(np.prod(list(f.values())))
    det = ImageDetection(swp_px=swp, ok=ok and conf >= 0.5, confidence=conf, factors=f, reason="no step")
    return Analysis(det, swp_jog_px=jog, ewp_jog_px=ewp_jog, lap_step_unseen=unseen)


def test_the_other_views_clear_step_lifts_the_refusal():
    this = _view(unseen=True)
    assert lsv.lift_unseen_step(this, _view(jog=2.2), STEP_JOG_PX, 0.5)
    assert this.detection.ok and this.detection.factors["band"] == 1.0
    assert this.detection.confidence == pytest.approx(0.9)
    # the step at the other view's other end counts too
    assert lsv.lift_unseen_step(_view(unseen=True), _view(jog=0.1, ewp_jog=2.4), STEP_JOG_PX, 0.5)


@pytest.mark.parametrize("other", [
    _view(jog=1.3),                        # a step within noise of the limit: no proof of a lap
    _view(jog=3.0, ok=False),              # the other view not confident
    _view(jog=0.2, ewp_jog=None),          # no step there either
])
def test_no_clear_step_in_a_confident_other_view_lifts_nothing(other):
    this = _view(unseen=True)
    assert not lsv.lift_unseen_step(this, other, STEP_JOG_PX, 0.5)
    assert not this.detection.ok and this.detection.factors["band"] == 0.05


def test_a_lifted_view_is_still_judged_by_its_other_factors():
    this = _view(unseen=True, factors={"fit": 0.4, "agree": 1.0})
    assert lsv.lift_unseen_step(this, _view(jog=2.5), STEP_JOG_PX, 0.5)
    assert not this.detection.ok and "low confidence (0.40): fit" in this.detection.reason


def test_only_the_no_step_refusal_is_lifted():
    # a band refused for another reason (too wide) is not marked unseen: it stays refused
    this = _view(unseen=False, factors={"fit": 0.9, "band": 0.05})
    assert not lsv.lift_unseen_step(this, _view(jog=2.5), STEP_JOG_PX, 0.5)


def test_views_match_needs_a_calibration_and_both_points():
    calib = calibration.load(ROOT / "config" / "calibration.example.yaml")
    assert not lsv.views_match((100.0, 100.0), (90.0, 100.0), None)
    assert not lsv.views_match(None, (90.0, 100.0), calib)


@pytest.mark.slow
def test_a_lap_seen_stepping_in_one_view_only_is_found_in_both():
    base = calibration.load(ROOT / "config" / "calibration.example.yaml")
    cell = random_scene.draw(UNSEEN_STEP_LAP_SEED, base)
    r = random_scene.render_cell(cell)
    assert r.truth["joint"] == "lap"
    settings = replace(VisionSettings(), joint="lap")
    dl, dr = detect_pair(r.left, r.right, settings, cell.calib)
    assert dl.ok and dr.ok, (dl.reason, dr.reason)
    for side, det in (("left", dl), ("right", dr)):
        assert np.hypot(*np.subtract(det.swp_px, r.truth["swp_px"][side])) < 0.5
    assert "not seen in this view" in dl.reason
    # without the calibration nothing says the two SWPs are one point: refused as before
    dl, dr = detect_pair(r.left, r.right, settings, None)
    assert not dl.ok and not dr.ok
    # a pair whose two SWPs do not match (the right one moved 30 px off the epipolar line)
    assert not lsv.views_match(detect_pair(r.left, r.right, settings, cell.calib)[0].swp_px,
                               (dr.swp_px[0], dr.swp_px[1] + 30.0), cell.calib)
