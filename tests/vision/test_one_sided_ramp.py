"""A seam end where one plate ends and the other runs on, its edge a soft ramp in a dark frame
(swpd.vision.one_sided): rendered here with known geometry, so the truth is exact.

A tall plate on the left runs the whole frame; a shorter plate on the right starts at row
TOP (its top edge); the seam is the dark gap between them; above the right plate is the dark
table. The frame is defocused (Gaussian blur) and noisy. The SWP is where the seam's centre
line meets the right plate's top edge.
"""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import one_sided, swp as vswp
from swpd.vision.end import _end_curve

H, W = 576, 768
GAP_X0, GAP_X1 = 300, 308  # the gap's columns (an 8 px gap)
TOP = 200  # the right plate's first row: its top edge lies at y = TOP - 0.5
TRUTH = ((GAP_X0 + GAP_X1 - 1) / 2, TOP - 0.5)
# the SWP end is the one in view: the seam runs out of the frame at the bottom
S = replace(VisionSettings(), swp_end="in-view")


def _scene(blur: float, seed: int, left_ends: bool = False, ramp: float | None = None) -> np.ndarray:
    """The frame defocused by ``blur``; the right plate's top edge softened by ``ramp`` (a
    rounded edge, default: the defocus alone)."""
    top = np.zeros((H, W))
    top[TOP:, :] = 1.0
    if ramp is not None:
        top = cv2.GaussianBlur(top, (0, 0), ramp)
    img = np.full((H, W), 6.0)
    img[:, 40:GAP_X0] = 42.0  # the left plate, the whole height
    if left_ends:
        img[:TOP, 40:GAP_X0] = 6.0
    img[:, GAP_X0:GAP_X1] = 12.0  # the gap (the table seen through it, lit a little)
    img[:TOP, GAP_X0:GAP_X1] = 6.0
    img[:, GAP_X1:700] = 6.0 + 28.0 * top[:, GAP_X1:700]  # the right plate, from its top edge down
    img = cv2.GaussianBlur(img, (0, 0), blur)
    img += np.random.default_rng(seed).normal(0.0, 1.5, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("blur,seed", [(2.5, 1), (3.5, 2), (4.5, 3)])
def test_one_sided_end_on_a_soft_ramp_is_found_at_the_corner(blur, seed):
    det = vswp.detect_swp(_scene(blur, seed), S)
    assert det.ok, det.reason
    assert det.source == "one-sided"
    assert math.dist(det.swp_px, TRUTH) < 1.5, (det.swp_px, TRUTH)
    assert "one_sided" in det.factors


def test_both_plates_ending_is_not_a_one_sided_end():
    img = _scene(5.0, 4, left_ends=True)
    seam = vswp.analyse(img, S).seam
    assert seam is not None
    p_lo, p_hi = seam.curve.point_at(np.array([seam.s_lo, seam.s_hi]))
    curve, s_end, _ = _end_curve(seam, at_hi=bool(p_hi[1] < p_lo[1]))  # the upper end
    found = one_sided.locate_one_sided_end(img, curve, s_end, seam.half_width)
    assert isinstance(found, str), found


def test_one_sided_end_is_not_located_with_the_larger_x_rule_when_that_end_leaves_the_frame():
    # the seam leans so that its lower end has the larger x; that end runs out of the frame:
    # the paper's rule (vision.swp_end larger-x) gives no SWP in view, never the other end
    img = _scene(5.0, 5)
    m = cv2.getRotationMatrix2D((W / 2, H / 2), 2.0, 1.0)
    img = cv2.warpAffine(img, m, (W, H), borderMode=cv2.BORDER_REPLICATE)
    det = vswp.detect_swp(img, VisionSettings())
    assert not det.ok


def _upper_end(img):
    seam = vswp.analyse(img, S).seam
    assert seam is not None
    p_lo, p_hi = seam.curve.point_at(np.array([seam.s_lo, seam.s_hi]))
    curve, s_end, _ = _end_curve(seam, at_hi=bool(p_hi[1] < p_lo[1]))
    return one_sided.locate_one_sided_end(img, curve, s_end, seam.half_width)


def test_a_crisp_edge_is_left_to_the_end_step():
    # a crisp edge the end step's Canny boundary search did not take is not this model's
    found = _upper_end(_scene(0.7, 6))
    assert isinstance(found, str) and "crisp" in found, found


def test_a_very_soft_ramp_is_located_but_not_confidently():
    # at blur ~10 px where the corner is seen on the ramp scatters beyond the tolerance: refused
    img = _scene(2.5, 7, ramp=9.0)
    found = _upper_end(img)
    assert not isinstance(found, str), found
    assert math.dist(found.swp, TRUTH) < 3.0
    assert found.confidence < S.min_confidence
    det = vswp.detect_swp(img, S)
    assert not det.ok and "as a one-sided end" in det.reason, det.reason
