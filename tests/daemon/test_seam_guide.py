"""GUIDE into the seam frame (seam.orient_torch) in the fake cell: a part tilted by 20 deg; the
torch must end on the true SWP in the torch pose built from the scene's true seam frame."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
import yaml

from swpd.config import Settings, replace
from swpd.plc import parse_reply
from swpd.assembly import Assembly
from swpd.service import Service
from swpd.sim import scene as scenes
from swpd.geometry import rpy_to_matrix
from swpd.torch import SeamFrame, angle_between_deg, roll_nearest, rotation_angle_deg, torch_rotation

T = 90.0


def tilted_scene_file(tmp_path, rx_deg: float) -> str:
    data = yaml.safe_load(scenes.resolve_scene_path("line-steel").read_text())
    data["workpiece"]["pose"][3] = rx_deg
    data["name"] = f"line-steel-tilt{rx_deg:g}"
    path = tmp_path / "tilted.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


async def ask(conn, line: str):
    conn[1].write(line.encode() + b"\r\n")
    await conn[1].drain()
    return parse_reply((await asyncio.wait_for(conn[0].readline(), T)).decode())


@pytest.mark.slow
async def test_guide_ends_in_the_seam_frame_on_a_tilted_part(tmp_path):
    settings = replace(Settings(), plc__port=0, modbus__port=0, http__port=0,
                       controller__transport="fake", sim__serial=False,
                       sim__scene=tilted_scene_file(tmp_path, 20.0),
                       motion__fast_speed_mm_s=600.0, motion__slow_speed_mm_s=100.0, motion__max_speed_mm_s=1000.0,
                       seam__orient_torch=True, seam__max_reorient_deg=90.0,
                       seam__work_angle_deg=0.0, seam__travel_angle_deg=10.0)
    assembly = Assembly(settings)
    await assembly.build()
    service = Service(settings, assembly.controller, assembly.camera, assembly.calib)
    await service.start()
    try:
        sc = assembly.cell.scene
        R_bw = sc.base_from_workpiece[:3, :3]
        swp_true = sc.base_from_workpiece[:3, 3]  # W's origin is the SWP end (docs/scenes.md)
        frame = SeamFrame.build(swp_true, R_bw @ [-1.0, 0.0, 0.0], R_bw @ [0.0, 0.0, 1.0])
        want = torch_rotation(frame, 0.0, 10.0)
        start = assembly.cell.model.pose()
        conn = await asyncio.wait_for(asyncio.open_connection(*service.plc.address), T)
        rep = await ask(conn, "GUIDE")
        assert rep.ok, rep.line()
        end = assembly.cell.model.pose()
        assert np.linalg.norm(end.xyz - swp_true) < 1.1
        # the torch axis (work and travel angles); the roll about it is the capture's nearest
        assert angle_between_deg(end.rotation[:, 2], want[:, 2]) < 2.0
        assert rotation_angle_deg(end.rotation, roll_nearest(want, start.rotation)) < 2.0
        assert rotation_angle_deg(start.rotation, end.rotation) > 5.0  # it did turn
        rx, ry, rz = (float(v) for v in rep.get("rxyz").split(","))
        assert rotation_angle_deg(end.rotation, rpy_to_matrix(rx, ry, rz)) < 0.1
        conn[1].close()
    finally:
        await service.shutdown("test end")
        await assembly.close()


@pytest.mark.slow
async def test_seam_command_and_points():
    settings = replace(Settings(), plc__port=0, modbus__port=0, http__port=0,
                       controller__transport="fake", sim__serial=False,
                       seam__spacing_mm=10.0)
    assembly = Assembly(settings)
    await assembly.build()
    service = Service(settings, assembly.controller, assembly.camera, assembly.calib)
    await service.start()
    try:
        sc = assembly.cell.scene
        conn = await asyncio.wait_for(asyncio.open_connection(*service.plc.address), T)
        rep = await ask(conn, "SEAM 1")
        assert not rep.ok and rep.code == "NODATA"
        start = assembly.cell.model.pose()
        rep = await ask(conn, "SEAM")
        assert rep.ok, rep.line()
        assert np.allclose(assembly.cell.model.pose().xyz, start.xyz)  # SEAM never moves the robot
        n = int(rep.get("n"))
        assert n == len(service.seam_path.points) > 10
        torch = np.array([float(v) for v in rep.get("torch").split(",")])
        assert np.linalg.norm(torch[:3] - sc.base_from_workpiece[:3, 3]) < 1.5
        first = await ask(conn, "SEAM 1")
        assert first.ok and first.get("i") == "1"
        assert np.allclose([float(v) for v in first.get("pose").split(",")], torch, atol=0.002)
        second = np.array([float(v) for v in (await ask(conn, "SEAM 2")).get("pose").split(",")])
        assert abs(np.linalg.norm(second[:3] - torch[:3]) - 10.0) < 0.05
        bad = await ask(conn, f"SEAM {n + 1}")
        assert not bad.ok and bad.code == "SYNTAX"
        conn[1].close()
    finally:
        await service.shutdown("test end")
        await assembly.close()
