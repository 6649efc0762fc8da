"""vision.joint auto infers a lap only from a step at both seam ends (:mod:`swpd.vision.joint_evidence`):
a butt joint whose plates end staggered at one end is not a lap (its lap SWP is the longer plate's end)."""

from pathlib import Path

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.sim import random_scene
from swpd.stereo import calibration
from swpd.vision import detect_pair
from swpd.vision.joint_evidence import lap_step_evidence

ROOT = Path(__file__).resolve().parents[2]
#: a random cell: a butt joint, its plates staggered ~5 mm at the SWP end, the other end out of view
STAGGERED_BUTT_SEED = 1011


@pytest.mark.slow
def test_staggered_butt_is_not_answered_as_a_lap():
    cell = random_scene.draw(STAGGERED_BUTT_SEED, calibration.load(ROOT / "config" / "calibration.example.yaml"))
    assert cell.tags["joint"] == "butt" and cell.tags["end_x0"] == "stagger"
    r = random_scene.render_cell(cell)
    assert r.truth["qualified"]
    dets = detect_pair(r.left, r.right, VisionSettings(), cell.calib)
    for side, det in zip(("left", "right"), dets, strict=True):
        if det.ok:   # an answer must be right: within 5 px of the seam's real end
            assert np.hypot(*np.subtract(det.swp_px, r.truth["swp_px"][side])) <= 5.0, (side, det.reason)
    assert not all(d.ok and d.joint == "lap" for d in dets)


def test_a_step_at_the_swp_end_needs_a_similar_one_at_the_other():
    assert lap_step_evidence(3.0, 2.4, 1.2).shown
    assert lap_step_evidence(0.2, 2.4, 1.2).shown          # the other end's step only (lap-steel)
    one_end = lap_step_evidence(5.2, None, 1.2)
    assert not one_end.shown and "not located" in one_end.reason
    assert not lap_step_evidence(5.2, 0.3, 1.2).shown      # staggered at one end only
    assert not lap_step_evidence(6.0, 1.9, 1.2).shown      # two unrelated steps
