"""Confidence of a seam end located right: factors measured against the image's own noise and the
joint's own geometry (lap / tee ``fit`` and ``agree``), and a dark line leaving the frame refused
for what it is (:mod:`swpd.vision.band_run_on`), not by chance of a harsh factor."""

import math
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.sim import random_scene
from swpd.stereo import calibration
from swpd.vision import confidence as conf
from swpd.vision import detect_pair
from swpd.vision.band_run_on import band_run_on
from swpd.vision.joint_evidence import inferred_confident

ROOT = Path(__file__).resolve().parents[2]
#: random cells (dev seeds): a dark lap (plates ~44 DN, noise ~4.7 DN) located 0.1 px off
DARK_LAP_SEED = 1033
#: a lap whose step at the SWP end is 4.5 px in the right view, located 0.1 px off
STEPPED_LAP_SEED = 1029
#: a lap cell whose seam search takes a wire leaving the top of the frame (550 px off the SWP)
WIRE_AT_BORDER_SEED = 1079
#: a butt cell whose left view, refused for a step, auto mode looks at as a tee: clutter 166 px off
CLUTTER_AS_TEE_SEED = 1162


def test_stepped_fit_factor_is_one_when_the_residuals_are_the_noise():
    assert conf.stepped_fit_factor(3.9, 37.0, 4.7, 20.0, noise=4.7) == 1.0
    # the plain qualities (before) of the same fits: exp(-((4.7/20)/0.12)^2) ~ 0.02
    assert conf.fit_quality(4.7, 20.0, conf.EDGE_FIT_SCALE) < 0.05


def test_stepped_fit_factor_falls_with_the_unexplained_residual():
    q = [conf.stepped_fit_factor(4.0, 40.0, r, 20.0, noise=4.0) for r in (4.0, 6.0, 8.0, 12.0)]
    assert q[0] == 1.0
    assert all(a > b for a, b in zip(q[1:-1], q[2:], strict=True))
    assert q[-1] < 0.1


def test_fine_agreement_discounts_half_the_step_only():
    assert conf.fine_agreement(4.2, 4.5) == pytest.approx(math.exp(-((1.95 / conf.AGREE_SCALE_PX) ** 2)))
    assert conf.fine_agreement(4.2) == pytest.approx(math.exp(-((4.2 / conf.AGREE_SCALE_PX) ** 2)))
    # a lap SWP moved off the midpoint while the step is small counts in full
    assert conf.fine_agreement(4.2, 0.3) < 0.55
    assert conf.fine_agreement(1.0, 4.0) == 1.0


def test_an_inferred_joint_is_judged_by_the_strict_factors():
    factors = {"fit": 0.63, "agree": 1.0, "corners": 1.0}
    assert inferred_confident(0.63, factors, {}, 0.5)                        # a butt's: as it is
    assert inferred_confident(0.63, factors, {"fit": 0.52}, 0.5)
    assert not inferred_confident(0.63, factors, {"fit": 0.52, "agree": 0.9}, 0.5)
    assert inferred_confident(0.63, {"agree": 1.0}, {"fit": 0.1}, 0.5)       # no such factor: ignored


def _line_image(shape, table, line_level, p0, p1, width, plate=None, noise=2.0, seed=0):
    """A table at ``table``, optionally a plate polygon, a dark line p0 -> p1 (``width`` px)."""
    img = np.full(shape, table, np.float64)
    if plate is not None:
        pts, level = plate
        cv2.fillPoly(img, [np.round(np.asarray(pts) * 16).astype(np.int32)], level, cv2.LINE_AA, shift=4)
    cv2.line(img, tuple(int(round(v * 16)) for v in p0), tuple(int(round(v * 16)) for v in p1), line_level,
             int(width), cv2.LINE_AA, shift=4)
    img = cv2.GaussianBlur(img, (0, 0), 0.8)
    img += np.random.default_rng(seed).normal(0, noise, shape)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("table, line_level", [(200.0, 25.0), (120.0, 60.0)])
def test_a_line_running_on_to_the_border_runs_on(table, line_level):
    # a dark line that leaves the top of the frame; its "end" 14 px below the border
    img = _line_image((300, 400), table, line_level, (150.0, 200.0), (170.0, -5.0), 4)
    u = np.array([20.0, -205.0]) / np.hypot(20.0, 205.0)
    end = np.array([150.0, 200.0]) + (200.0 - 14.0) / 205.0 * np.array([20.0, -205.0])
    r = band_run_on(img, end, u, 2.0)
    assert r.runs_on and r.border_px < 20


@pytest.mark.parametrize("table, plate", [(200.0, 90.0), (30.0, 160.0)])
def test_a_seam_ending_at_a_plate_edge_near_the_border_does_not_run_on(table, plate):
    # a plate whose top edge is 14 px below the frame's top, its seam ending there; beyond it
    # the table (bright or dark: either polarity), the same beside the seam's line
    poly = [(60.0, 14.0), (340.0, 14.0), (340.0, 290.0), (60.0, 290.0)]
    img = _line_image((300, 400), table, 10.0, (200.0, 290.0), (200.0, 14.0), 4, plate=(poly, plate))
    r = band_run_on(img, np.array([200.0, 14.0]), np.array([0.0, -1.0]), 2.0)
    assert r.border_px < 20 and not r.runs_on, r


def test_an_end_far_from_the_border_is_not_tested():
    img = _line_image((300, 400), 200.0, 25.0, (200.0, 290.0), (200.0, -5.0), 4)
    r = band_run_on(img, np.array([200.0, 150.0]), np.array([0.0, -1.0]), 2.0)
    assert not r.runs_on and r.border_px > 100


def _cell(seed):
    cell = random_scene.draw(seed, calibration.load(ROOT / "config" / "calibration.example.yaml"))
    return cell, random_scene.render_cell(cell)


def _errors(dets, truth):
    out = {}
    for side, det in zip(("left", "right"), dets, strict=True):
        err = None if det.swp_px is None else float(np.hypot(*np.subtract(det.swp_px, truth["swp_px"][side])))
        out[side] = (det.ok, err, det.reason)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("seed", [DARK_LAP_SEED, STEPPED_LAP_SEED])
def test_lap_located_right_is_answered(seed):
    cell, r = _cell(seed)
    assert cell.tags["joint"] == "lap" and r.truth["qualified"]
    dets = detect_pair(r.left, r.right, replace(VisionSettings(), joint="lap"), cell.calib)
    errs = _errors(dets, r.truth)
    for side, (ok, err, reason) in errs.items():
        assert ok and err < 1.0, (side, err, reason)


@pytest.mark.slow
def test_a_wire_leaving_the_frame_is_not_a_seam_end():
    cell, r = _cell(WIRE_AT_BORDER_SEED)
    dets = detect_pair(r.left, r.right, replace(VisionSettings(), joint="lap"), cell.calib)
    for side, (ok, err, reason) in _errors(dets, r.truth).items():
        assert not ok or (err is not None and err <= 5.0), (side, err, reason)


@pytest.mark.slow
def test_clutter_beside_a_stepped_butt_is_not_inferred_a_tee():
    cell, r = _cell(CLUTTER_AS_TEE_SEED)
    assert cell.tags["joint"] == "butt"
    dets = detect_pair(r.left, r.right, VisionSettings(), cell.calib)
    for side, (ok, err, reason) in _errors(dets, r.truth).items():
        assert not ok or (err is not None and err <= 5.0), (side, err, reason)
