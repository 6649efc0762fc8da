"""The seam handed to the robot job as consecutive P variables (a recipe's
``handoff.variables.seam_first_p``), in the fake cell, read back from the fake controller's
variables as the robot job would use them. Truth: the scene's seam (line-steel tilted by 20 deg:
the straight seam runs 360 mm along the workpiece's -X from the SWP, its plates' normal +Z)."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
import yaml
from modbus_cell import Cell, cell_settings
from test_modbus_torch import tilted_settings, true_frame

from swpd.config import Settings, replace
from swpd.geometry import Pose
from swpd.handoff import plan_seam
from swpd.plc import PlcError
from swpd.recipes import parse_recipe
from swpd.torch import angle_between_deg, torch_rotation

SEAM_LENGTH_MM = 360.0
SPACING = 20.0
SENTINEL = Pose(1.0, 2.0, 3.0, 0.0, 0.0, 0.0)


def recipe(max_points: int, extra: str = "") -> str:
    return f"""number: 2
name: seam job
joint: butt
handoff:
  mode: write
  variables: {{swp_p: 10, approach_p: 11, ewp_p: 12, result_kind: B, result_index: 10,
              seam_first_p: 20, seam_max_points: {max_points}, seam_count_i: 11}}
{extra}"""


@pytest.mark.slow
async def test_write_recipe_hands_over_the_seam_in_the_recipes_torch_pose(tmp_path):
    # the recipe turns orient_torch on and sets the angles (the config's seam: keeps orient_torch off)
    settings = replace(tilted_settings(tmp_path, seam__spacing_mm=SPACING), seam__orient_torch=False)
    (tmp_path / "2.yaml").write_text(recipe(40, "orient_torch: true\nwork_angle_deg: 0.0\ntravel_angle_deg: 15.0\n"))
    async with Cell(settings) as cell:
        cell.model.variables.set("P", 20 + 40 - 1, SENTINEL)
        frame = true_frame(cell)
        want_axis = torch_rotation(frame, 0.0, 15.0)[:, 2]
        rep = await cell.line("GUIDE 2")
        assert rep.ok, rep.line()
        v = cell.model.variables
        n = v.get("I", 11)
        assert abs(n - (SEAM_LENGTH_MM / SPACING + 1)) <= 1, n        # SWP to EWP
        assert rep.get("vars") == f"P010,P011,P012,P020-P{20 + n - 1:03d},I011={n},B010=1", rep.line()
        assert v.get("B", 10) == 1 and cell.model.moves_accepted == 0
        seam = [v.get("P", 20 + i) for i in range(n)]
        xyz = np.array([p.xyz for p in seam])
        along = (xyz - frame.origin) @ frame.travel
        off = np.linalg.norm(xyz - frame.origin - along[:, None] * frame.travel, axis=1)
        assert np.median(off) < 0.5 and off.max() < 1.5, off          # on the true seam
        assert np.linalg.norm(xyz[0] - frame.origin) < 1.5            # the SWP first
        step = np.diff(along)                                          # every spacing_mm, in order,
        assert np.allclose(step[:-1], SPACING, atol=0.3) and 0 < step[-1] <= SPACING + 0.3  # the last short
        for p in seam + [v.get("P", 10)]:                              # the recipe's torch angles
            assert angle_between_deg(p.rotation[:, 2], want_axis) < 2.0
        rolls = [angle_between_deg(p.rotation[:, 0], seam[0].rotation[:, 0]) for p in seam]
        assert max(rolls) < 2.0                                        # no wrist spin along a line
        assert v.get("P", 20 + 40 - 1) == SENTINEL                     # nothing past the seam
        rec = v.get_record(20)
        assert (rec.tool, rec.form) == (cell.model.tool_number, cell.model.arm_form)


@pytest.mark.slow
async def test_a_seam_longer_than_the_p_block_is_refused_and_nothing_is_written(tmp_path):
    (tmp_path / "2.yaml").write_text(recipe(5))
    async with Cell(cell_settings(tmp_path, seam__spacing_mm=SPACING)) as cell:
        v = cell.model.variables
        for n in (10, 20):
            v.set("P", n, SENTINEL)
        v.set("B", 10, 1)                    # a stale "go" from the last part
        rep = await cell.line("GUIDE 2")
        assert not rep.ok and rep.code == "DOUBT", rep.line()
        assert "seam_max_points 5" in rep.message and "P020-P024" in rep.message
        assert v.get("B", 10) == 3                                    # refused: do not weld
        assert v.get("P", 10) == SENTINEL and v.get("P", 20) == SENTINEL
        assert cell.model.moves_accepted == 0


def test_a_seam_recipe_without_a_measured_seam_hands_over_nothing(tmp_path):
    r = parse_recipe(yaml.safe_load(recipe(5)), Settings().motion, "t.yaml")
    assert r.writes_seam
    with pytest.raises(PlcError) as e:
        plan_seam(r, None, SENTINEL, False)
    assert e.value.code == "DOUBT"


@pytest.mark.slow
async def test_over_hses_the_seam_p_variables_read_back_with_a_third_party_client(tmp_path):
    """The same handoff over the HSES link; the P variables read back by yrcom as a robot job
    (or a pendant) would see them: the seam's points SWP first, SPACING apart, base frame."""
    yrcom = pytest.importorskip("yrcom")
    (tmp_path / "2.yaml").write_text(recipe(40))
    settings = replace(cell_settings(tmp_path, seam__spacing_mm=SPACING), controller__transport="hses")
    async with Cell(settings) as cell:
        rep = await cell.line("GUIDE 2")
        assert rep.ok, rep.line()
        n = cell.model.variables.get("I", 11)
        host, port = cell.assembly.cell.addresses["hses"]

        def read_back():
            c = yrcom.HsesClient(host, port, timeout=2.0)
            c.open()
            try:
                return [c.read_position_var(20 + i) for i in range(n)]
            finally:
                c.close()

        pvars = await asyncio.to_thread(read_back)
        xyz = np.array([[pv.axes[k] / 1000 for k in range(3)] for pv in pvars])
        assert all(pv.data_type == 16 for pv in pvars)                 # base frame records
        assert np.allclose(np.linalg.norm(np.diff(xyz, axis=0), axis=1)[:-1], SPACING, atol=0.05)
        assert np.linalg.norm(xyz[0] - cell.swp_true()) < 1.5
