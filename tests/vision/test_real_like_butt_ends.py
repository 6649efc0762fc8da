"""Two butt-joint ends the real photographs show and swpd's scenes did not: never a wrong answer.

- An open gap on a dark table, the plates staggered along the seam (the real overviews): the
  gap shows the table, and at the SWP end one plate ends while the other runs on. The weld can
  start only where both plates are, so the SWP is where the overlap ends: the shorter plate's
  end, on the gap's centre line.
- A hairline on a bright table that fades before the plates' edges (the real dark plates on a
  white table): the last px of the gap are as bright as the plate.

Both are guards of the first rule (an answer is right, or the image is refused): today's
detector refuses most of them; a change that answers them must answer them right.
"""

from dataclasses import replace

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import swp as vswp
from vision_synth import butt_joint

#: how far off the truth an answer may be (px); the detector's own scenes reach ~0.1 px
TOLERANCE_PX = 1.0
SWP_A = np.array([420.3, 290.6])


def open_gap_staggered(stagger_px: float, gap_px: float):
    """Two bright plates on a dark table, the gap between them showing the table; the upper plate
    (rows above the seam) ends at SWP_A, the lower one ``stagger_px`` shorter there. Returns the
    image and the truth: the lower plate's end on the gap's centre line."""
    scene = dict(size=(768, 576), plate_width=110, noise=1.5, gap=gap_px, gap_level=45.0, table=45.0,
                 plate_a=185.0, plate_b=175.0)
    upper, _ = butt_joint(**scene, length=260.0, swp=tuple(SWP_A))
    lower, truth = butt_joint(**scene, length=260.0 - stagger_px, swp=(SWP_A[0] - stagger_px, SWP_A[1]))
    img = upper.copy()
    split = int(round(SWP_A[1]))
    img[split + 1:] = lower[split + 1:]
    return img, np.asarray(truth["swp"])


def fading_hairline(fade_px: float):
    """Dark plates on a white table, a 1.5 px hairline between them that is as bright as the
    plates over the last ``fade_px`` px before their (flush) top edges. Truth: the seam's end on
    the top edge."""
    scene = dict(size=(640, 480), plate_width=110, noise=2.0, gap=1.5, table=215.0, plate_a=95.0,
                 plate_b=90.0, length=230.0, swp=(420.3, 230.6))
    seen, truth = butt_joint(**scene, gap_level=60.0)
    closed, _ = butt_joint(**scene, gap_level=92.0)
    x = np.arange(seen.shape[1], dtype=np.float64)[None, :]
    weight = np.clip((x - (scene["swp"][0] - fade_px - 4.0)) / 4.0, 0.0, 1.0)  # 4 px ramp, then faded
    img = (1.0 - weight) * seen + weight * closed
    return np.clip(np.round(img), 0, 255).astype(np.uint8), np.asarray(truth["swp"])


def _answer_is_right_or_refused(img, truth, joint: str) -> None:
    det = vswp.detect_swp(img, replace(VisionSettings(), joint=joint))
    if det.ok:
        err = float(np.linalg.norm(np.subtract(det.swp_px, truth)))
        assert err <= TOLERANCE_PX, f"confident wrong answer: {det.swp_px} is {err:.2f} px off {truth} ({det.reason})"
        assert det.joint != "lap", "a butt joint's staggered plates answered as a lap"


@pytest.mark.parametrize("stagger, gap", [(3.0, 5.0), (6.0, 5.0), (8.0, 6.0), (10.0, 4.0), (15.0, 6.0)])
def test_open_gap_staggered_butt_is_answered_at_the_overlaps_end_or_refused(stagger, gap):
    img, truth = open_gap_staggered(stagger, gap)
    _answer_is_right_or_refused(img, truth, "auto")


@pytest.mark.parametrize("stagger, gap", [(10.0, 4.0), (15.0, 6.0)])
def test_declared_butt_staggered_beyond_its_limit_is_answered_at_the_overlaps_end_or_refused(stagger, gap):
    # (a declared butt staggered by up to BUTT_MAX_JOG_PX is answered at the midpoint of the two
    # plates' corners by design, see test_staggered_butt.py; beyond it that rule does not apply)
    assert stagger > vswp.BUTT_MAX_JOG_PX
    img, truth = open_gap_staggered(stagger, gap)
    _answer_is_right_or_refused(img, truth, "butt")


def test_open_gap_flush_butt_is_found():
    # the same scene without a stagger is an ordinary butt: found (the guards above are not
    # passed by a detector that refuses everything on a dark table)
    img, truth = open_gap_staggered(0.0, 5.0)
    det = vswp.detect_swp(img, VisionSettings())
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth)) <= TOLERANCE_PX


@pytest.mark.parametrize("fade", [4.0, 8.0, 12.0])
def test_fading_hairline_is_answered_at_the_edge_or_refused(fade):
    img, truth = fading_hairline(fade)
    _answer_is_right_or_refused(img, truth, "auto")


def test_unfaded_hairline_is_found():
    img, truth = fading_hairline(0.0)
    det = vswp.detect_swp(img, VisionSettings())
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth)) <= TOLERANCE_PX
