"""End to end in fake mode, in-process: the real assembly (fake cell, virtual rig rendering
768x576 pairs from the robot's true pose, the real detector, triangulation and hand-eye),
driven over the PLC socket. Ground truth comes from the renderer (``truth["swp_base_mm"]``).

Few jobs on purpose: each capture renders a stereo pair and runs the detector.
"""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from inprocess_daemon import InProcessDaemon

from swpd.config import Settings, replace
from swpd.plc import parse_reply


T = 60.0


def e2e_settings(**kw) -> Settings:
    # Faster than the cell's defaults so that a GUIDE takes about a second of real time;
    # the fake controller (in-process) keeps the wire out of these tests (test_daemon_process
    # runs the default HSES link).
    return replace(Settings(), plc__port=0, modbus__port=0, http__port=0,
                   controller__transport="fake", sim__serial=False,
                   motion__fast_speed_mm_s=600.0, motion__slow_speed_mm_s=100.0,
                   motion__max_speed_mm_s=1000.0, **kw)


class Daemon(InProcessDaemon):
    def truth(self) -> dict:
        from swpd.sim.render import render_pair

        return render_pair(self.assembly.cell.scene, self.assembly.calib, self.capture_pose).truth

    async def conn(self):
        return await asyncio.wait_for(asyncio.open_connection(*self.service.plc.address), T)


async def ask(conn, line: str, timeout=T):
    conn[1].write(line.encode() + b"\r\n")
    await conn[1].drain()
    return await read(conn, timeout)


async def read(conn, timeout=T):
    return parse_reply((await asyncio.wait_for(conn[0].readline(), timeout)).decode())


def xyz(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split(",")])


@pytest.mark.slow
async def test_guide_puts_the_torch_on_the_true_swp_then_leave_retracts():
    async with Daemon(e2e_settings()) as d:
        truth = d.truth()
        swp_true = np.asarray(truth["swp_base_mm"], float)
        c = await d.conn()
        rep = await ask(c, "GUIDE")
        assert rep.ok and rep.command == "GUIDE", rep.line()
        tcp = d.model.pose().xyz
        assert np.linalg.norm(tcp - swp_true) < 1.0, (tcp, swp_true)          # the paper's 1 mm
        assert np.linalg.norm(xyz(rep.get("swp")) - swp_true) < 1.0
        assert np.allclose(xyz(rep.get("at")), tcp, atol=0.01)
        direction = d.service.approach_dir
        rep = await ask(c, "LEAVE")
        assert rep.ok, rep.line()
        moved = d.model.pose().xyz - tcp
        assert np.isclose(np.linalg.norm(moved), d.settings.motion.leave_distance_mm, atol=0.2)
        assert np.dot(moved, direction) < -0.99 * np.linalg.norm(moved)      # back along the approach


async def test_detect_reports_both_ends_and_watch_sees_the_robot_reach_the_ewp():
    async with Daemon(e2e_settings()) as d:
        truth = d.truth()
        c = await d.conn()
        rep = await ask(c, "DETECT")
        assert rep.ok and rep.command == "DETECT", rep.line()
        assert d.model.moves_accepted == 0
        assert np.linalg.norm(xyz(rep.get("swp")) - np.asarray(truth["swp_base_mm"])) < 1.5
        assert rep.get("ewp") != "-"
        ewp_reported = xyz(rep.get("ewp"))
        assert np.linalg.norm(ewp_reported - np.asarray(truth["ewp_base_mm"])) < 3.0
        assert 0.0 < float(rep.get("conf")) <= 1.0
        # The robot "welds" from where it is to the true EWP under its own program.
        from swpd.geometry import Pose

        cp = d.capture_pose
        c[1].write(b"WATCH 10\r\n")
        await c[1].drain()
        await asyncio.sleep(0.05)
        d.model.move_linear(Pose(*np.asarray(truth["ewp_base_mm"], float), cp.rx, cp.ry, cp.rz), 500.0)
        rep = await read(c)
        assert rep.ok and rep.command == "WATCH", rep.line()
        assert float(rep.get("dist")) <= d.settings.motion.ewp_tolerance_mm
        assert np.linalg.norm(xyz(rep.get("at")) - ewp_reported) <= d.settings.motion.ewp_tolerance_mm


async def test_abort_in_the_fast_move_holds_the_robot():
    s = replace(e2e_settings(), motion__fast_speed_mm_s=80.0, motion__slow_speed_mm_s=20.0)
    async with Daemon(s) as d:
        start = d.model.pose().xyz
        job, other = await d.conn(), await d.conn()
        job[1].write(b"GUIDE\r\n")
        await job[1].drain()
        reply = asyncio.create_task(read(job))
        loop = asyncio.get_running_loop()
        end = loop.time() + T
        while np.linalg.norm(d.model.pose().xyz - start) < 5.0:   # the fast move is under way
            assert not reply.done(), f"GUIDE ended before moving: {reply.result().line()}"
            assert loop.time() < end, "GUIDE never started moving"
            await asyncio.sleep(0.01)
        st = await ask(other, "STATUS")
        assert st.get("phase") == "fast_approach" and st.get("robot") == "moving"
        ab = await ask(other, "ABORT")
        assert ab.ok and ab.get("held") == "1"
        rep = await reply
        assert rep.code == "ABORTED"
        assert d.model.status().hold_command
        assert d.model.wait_until_still(5.0)
        stopped = d.model.pose().xyz
        await asyncio.sleep(0.1)
        assert np.allclose(d.model.pose().xyz, stopped)                  # and it stays there
        assert (await ask(other, "STATUS")).get("robot") == "held"


@pytest.mark.slow
async def test_guide_from_a_metre_back_is_refused_not_moved_off():
    """The issue's case: after ``LEAVE 1000`` the cameras are ~1.7 m from the seam, where
    0.2 px is ~5 mm of depth; GUIDE from there must refuse before moving."""
    async with Daemon(e2e_settings()) as d:
        swp_true = np.asarray(d.truth()["swp_base_mm"], float)
        c = await d.conn()
        rep = await ask(c, "GUIDE")
        assert rep.ok, rep.line()
        # at the working distance the reported uncertainty covers the true error
        unc = float(rep.get("unc"))
        assert 0.05 < unc <= d.settings.stereo.max_uncertainty_mm
        assert np.linalg.norm(xyz(rep.get("swp")) - swp_true) < 3 * unc
        rep = await ask(c, "LEAVE 1000")
        assert rep.ok and float(rep.get("dist")) > 999.0, rep.line()
        far, moves = d.model.pose(), d.model.moves_accepted
        rep = await ask(c, "GUIDE")
        assert not rep.ok and rep.code == "RANGE", rep.line()
        assert "working range" in rep.message and "stereo.working_range_mm" in rep.message
        assert d.model.moves_accepted == moves and np.allclose(d.model.pose().xyz, far.xyz, atol=1e-6)


@pytest.mark.slow
async def test_far_capture_is_refused_by_its_uncertainty_alone():
    """With the working range opened wide, the 3D uncertainty at ~1.7 m still refuses the GUIDE."""
    s = e2e_settings(stereo__working_range_mm=(100.0, 3000.0), motion__recapture_attempts=0)
    async with Daemon(s) as d:
        c = await d.conn()
        assert (await ask(c, "GUIDE")).ok
        assert (await ask(c, "LEAVE 1000")).ok
        moves = d.model.moves_accepted
        rep = await ask(c, "GUIDE")
        assert not rep.ok and rep.code == "DOUBT", rep.line()
        assert "3D uncertainty" in rep.message and d.model.moves_accepted == moves
