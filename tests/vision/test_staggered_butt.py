"""A butt joint whose plates end staggered along the seam: declared butt, it is not a lap."""

from dataclasses import replace

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import swp as vswp
from vision_synth import butt_joint

SCENE = dict(size=(768, 576), plate_width=110, noise=1.0)
LENGTH = 260.0
SWP_A = np.array([420.3, 290.6])


def staggered_butt(stagger_px: float):
    """The upper plate (image rows above the seam) ends at x = 420.3, the lower one
    ``stagger_px`` shorter at that end (the far ends flush); truth: where the overlap ends, the
    shorter (lower) plate's corner moved across onto the line midway between the two corners."""
    upper, ta = butt_joint(**SCENE, length=LENGTH, swp=tuple(SWP_A))
    lower, tb = butt_joint(**SCENE, length=LENGTH - stagger_px, swp=(SWP_A[0] - stagger_px, SWP_A[1]))
    img = upper.copy()
    split = int(round(SWP_A[1]))
    img[split + 1 :] = lower[split + 1 :]
    # the corners on the upper (y < seam) and the lower side
    c_up = min(ta["corners"], key=lambda c: c[1])
    c_lo = max(tb["corners"], key=lambda c: c[1])
    return img, np.array([c_lo[0], 0.5 * (c_up[1] + c_lo[1])])


@pytest.mark.parametrize("stagger", [2.5, 4.0])
def test_declared_butt_accepts_staggered_plate_ends(stagger):
    img, swp = staggered_butt(stagger)
    det = vswp.detect_swp(img, replace(VisionSettings(), joint="butt"))
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, swp)) < 0.4


def test_auto_does_not_take_the_step_for_a_butt():
    # with vision.joint auto a step between the top edges may be a lap's: refused as a butt,
    # or answered as a lap (its SWP on the lower plate's corner) and saying so
    img, _ = staggered_butt(4.0)
    det = vswp.detect_swp(img, VisionSettings())
    assert not det.ok or det.joint == "lap"


def test_declared_butt_refuses_a_step_beyond_its_limit():
    img, _ = staggered_butt(vswp.BUTT_MAX_JOG_PX + 3.0)
    det = vswp.detect_swp(img, replace(VisionSettings(), joint="butt"))
    assert not det.ok
