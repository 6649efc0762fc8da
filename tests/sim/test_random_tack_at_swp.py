"""The random family's qualification: a tack weld ending within a couple of px of the SWP hides
the seam's end (the sight lines to the SWP clear it by a fraction of a mm, the seam contrast
is a mean over 8 mm): that pair is unqualified."""

from pathlib import Path

import numpy as np
import pytest

from swpd.sim import random_scene as rs, render, scene as scenes
from swpd.sim.cell import CellDressing, TackWeld
from swpd.stereo import calibration
from test_render_random import CLEAN, butt_scene

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def calib():
    return calibration.load(ROOT / "config" / "calibration.example.yaml")


@pytest.mark.parametrize("open_mm,qualified", [(0.2, False), (6.0, True)])
def test_a_tack_just_inside_the_swp_hides_it(calib, open_mm, qualified):
    # the SWP is the seam's x = 0 end; the tack (8 mm long) stops open_mm inside it
    tack = TackWeld((-(open_mm + 4.0), 0.0, -0.5), (4.0, 3.0, 1.6), 0.45)
    sc = butt_scene(dressing=CellDressing(table_albedo=0.27, plate_albedo=0.56, tacks=(tack,)))
    pose = scenes.default_capture_pose(sc, calib)
    knobs = {**CLEAN, "noise_sigma": 1.0}
    r = render.render_pair(sc, calib, pose, seed=1, knobs=knobs)
    assert np.allclose(r.truth["swp_workpiece_mm"][:2], [0.0, 0.0], atol=1e-6)
    assert not any(render.sight_blocked(sc, calib, pose, [r.truth["swp_workpiece_mm"]], rs.HIDDEN_TOL_MM)[k][0]
                   for k in ("left", "right"))          # the sight lines alone let it pass
    q = rs.qualify(rs.RandomCell(1, sc, calib, pose, knobs, {}), r.truth, {"left": r.left, "right": r.right})
    assert q.qualified is qualified, q.reasons
    if not qualified:
        assert any("tack weld covers the seam" in why for why in q.reasons)
