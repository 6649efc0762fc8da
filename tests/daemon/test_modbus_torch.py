"""The torch pose and the seam frame in the Modbus registers (HR 200-214), read by pymodbus's
client after a SEAM (from the capture pose), a GUIDE and a DETECT in the fake cell. The truth is the scene's: the
line-steel part tilted by 20 deg, its seam along the workpiece's -X from the SWP, its plates'
normal the workpiece's +Z (docs/scenes.md)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from modbus_cell import Cell, cell_settings
from modbus_plc import DETECT, DONE_OK, GUIDE, SEAM

from swpd.config import replace
from swpd.geometry import rpy_to_matrix
from swpd.sim import scene as scenes
from swpd.torch import SeamFrame, angle_between_deg, rotation_angle_deg, torch_rotation

pytestmark = pytest.mark.slow

ORIENTATION_NONE, ORIENTATION_CAPTURE, ORIENTATION_SEAM = 0, 1, 2


def tilted_settings(tmp_path, **kw):
    data = yaml.safe_load(scenes.resolve_scene_path("line-steel").read_text())
    data["workpiece"]["pose"][3] = 20.0
    data["name"] = "line-steel-tilt20"
    (tmp_path / "scenes").mkdir()
    scene = tmp_path / "scenes" / "tilted.yaml"
    scene.write_text(yaml.safe_dump(data))
    return replace(cell_settings(tmp_path), sim__scene=str(scene), seam__orient_torch=True,
                   seam__max_reorient_deg=90.0, seam__work_angle_deg=0.0, seam__travel_angle_deg=10.0, **kw)


def true_frame(cell) -> SeamFrame:
    T = cell.assembly.cell.scene.base_from_workpiece
    return SeamFrame.build(T[:3, 3], T[:3, :3] @ [-1.0, 0.0, 0.0], T[:3, :3] @ [0.0, 0.0, 1.0])


async def test_seam_and_guide_leave_the_seam_frame_torch_pose_in_the_registers(tmp_path):
    async with Cell(tilted_settings(tmp_path)) as cell:
        frame = true_frame(cell)
        want = torch_rotation(frame, 0.0, 10.0)
        async with cell.plc() as plc:
            n = await plc.issue(SEAM)
            res = await plc.result(n)
            assert (res.state, res.code) == (DONE_OK, 0), res
            t = await plc.torch()
            assert t.orientation == ORIENTATION_SEAM
            assert t.points == len(cell.service.seam_path.points) > 10 and 0 <= t.poor <= t.points
            assert np.linalg.norm(np.array(res.swp) - frame.origin) < 1.5     # the seam's first point
            assert angle_between_deg(rpy_to_matrix(*t.rxyz)[:, 2], want[:, 2]) < 2.0
            assert angle_between_deg(t.travel, frame.travel) < 3.0

            n = await plc.issue(GUIDE)
            res = await plc.result(n)
            assert (res.state, res.code) == (DONE_OK, 0), res
            t = await plc.torch()
            assert t.orientation == ORIENTATION_SEAM and (t.points, t.poor) == (0, 0)
            R = rpy_to_matrix(*t.rxyz)
            assert rotation_angle_deg(R, cell.model.pose().rotation) < 0.1    # where the torch ended
            assert angle_between_deg(R[:, 2], want[:, 2]) < 2.0               # the recipe's torch axis
            assert angle_between_deg(t.travel, frame.travel) < 3.0
            assert angle_between_deg(t.normal, frame.normal) < 2.0
            assert abs(np.linalg.norm(t.travel) - 1) < 1e-3 and abs(np.linalg.norm(t.normal) - 1) < 1e-3


async def test_detect_without_orient_torch_gives_the_capture_orientation(tmp_path):
    async with Cell(cell_settings(tmp_path)) as cell:
        async with cell.plc() as plc:
            n = await plc.issue(DETECT)
            res = await plc.result(n)
            assert (res.state, res.code) == (DONE_OK, 0), res
            t = await plc.torch()
            assert t.orientation == ORIENTATION_CAPTURE
            assert rotation_angle_deg(rpy_to_matrix(*t.rxyz), cell.capture_pose.rotation) < 1e-3
            assert t.travel == (0.0, 0.0, 0.0) and t.normal == (0.0, 0.0, 0.0)
            # a refused request clears the block
            n = await plc.issue(DETECT, recipe=77)
            await plc.result(n)
            t = await plc.torch()
            assert t.orientation == ORIENTATION_NONE and t.rxyz == (0.0, 0.0, 0.0)
