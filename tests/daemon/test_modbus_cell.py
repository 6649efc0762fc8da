"""End to end in the fake cell driven over Modbus TCP by pymodbus's client (the PLC), with the
real assembly (virtual rig, detector, triangulation, hand-eye). Ground truth comes from the
renderer (``truth["swp_base_mm"]``).
"""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from modbus_cell import Cell, last_job_done, wait_moving, cell_settings
from modbus_plc import ABORT, DETECT, DONE_ERROR, DONE_OK, GUIDE

from swpd.config import replace
from swpd.modbus import registers as r

pytestmark = pytest.mark.slow


async def test_detect_then_guide_over_modbus_reach_the_true_swp(tmp_path):
    async with Cell(cell_settings(tmp_path)) as cell:
        truth = cell.swp_true()
        async with cell.plc() as plc:
            n = await plc.issue(DETECT)
            res = await plc.result(n)
            assert (res.state, res.code) == (DONE_OK, 0), res
            assert np.linalg.norm(np.array(res.swp) - truth) < 1.0, (res.swp, truth)
            assert res.confidence > 0.5 and cell.model.moves_accepted == 0
            assert np.allclose(res.tcp, cell.capture_pose.xyz, atol=0.002)   # DETECT: where it stands
            n = await plc.issue(GUIDE)
            res = await plc.result(n)
            assert (res.state, res.code) == (DONE_OK, 0), res
            tcp = cell.model.pose().xyz
            assert np.linalg.norm(tcp - truth) < 1.0 and np.linalg.norm(np.array(res.swp) - truth) < 1.0
            assert np.allclose(res.tcp, tcp, atol=0.002)
            assert res.last == (n, DONE_OK, 0) and res.link == r.LINKS["fake"]


async def test_busy_across_protocols_and_abort_mid_move(tmp_path):
    s = replace(cell_settings(tmp_path), motion__fast_speed_mm_s=60.0, motion__slow_speed_mm_s=20.0)
    async with Cell(s) as cell:
        start = cell.model.pose().xyz
        async with cell.plc() as plc:
            guide = await plc.issue(GUIDE)
            await wait_moving(cell, start)
            # Modbus while busy: BUSY, and the GUIDE goes on
            busy = await plc.issue(DETECT)
            res = await plc.result(busy)
            assert (res.state, res.code) == (DONE_ERROR, r.RESULT_CODES["BUSY"]), res
            # the line protocol while the Modbus job runs: ERR BUSY too
            rep = await cell.line("DETECT")
            assert not rep.ok and rep.code == "BUSY", rep.line()
            assert cell.service.job is not None and cell.service.job.command == "GUIDE"
            moved = cell.model.pose().xyz
            assert np.linalg.norm(moved - start) > 5.0
            abort = await plc.issue(ABORT)
            res = await plc.result(abort)
            assert (res.state, res.code) == (DONE_OK, 0), res
            res = await last_job_done(plc, guide)
            assert res.last == (guide, DONE_ERROR, r.RESULT_CODES["ABORTED"]), res
            assert cell.model.status().hold_command and cell.model.wait_until_still(5.0)
        # only the one GUIDE ran: every other request was turned away
        assert [x["command"] for x in cell.service.results] == ["GUIDE"]


async def test_line_protocol_job_makes_modbus_busy(tmp_path):
    s = replace(cell_settings(tmp_path), motion__fast_speed_mm_s=60.0, motion__slow_speed_mm_s=20.0)
    async with Cell(s) as cell:
        start = cell.model.pose().xyz
        line_guide = asyncio.create_task(cell.line("GUIDE"))
        await wait_moving(cell, start)
        async with cell.plc() as plc:
            n = await plc.issue(GUIDE)
            res = await plc.result(n)
            assert (res.state, res.code) == (DONE_ERROR, r.RESULT_CODES["BUSY"]), res
            await plc.issue(ABORT)
        rep = await line_guide
        assert rep.code == "ABORTED"
        assert [x["command"] for x in cell.service.results] == ["GUIDE"]


async def test_dropped_modbus_connection_mid_job_keeps_the_result_for_the_reconnect(tmp_path):
    async with Cell(cell_settings(tmp_path)) as cell:
        truth = cell.swp_true()
        start = cell.model.pose().xyz
        async with cell.plc() as plc:
            n = await plc.issue(GUIDE)
            await plc.taken(n)
        # the PLC is gone while the job runs; the daemon keeps serving
        await wait_moving(cell, start, mm=1.0)
        assert cell.service.modbus.connections == set()
        async with cell.plc() as plc:
            res = await plc.result(n)
            assert (res.state, res.code) == (DONE_OK, 0), res
            assert np.linalg.norm(np.array(res.swp) - truth) < 1.0
            assert np.linalg.norm(cell.model.pose().xyz - truth) < 1.0


async def test_bad_command_and_unknown_recipe_move_nothing(tmp_path):
    async with Cell(cell_settings(tmp_path)) as cell:
        async with cell.plc() as plc:
            n = await plc.issue(42)
            res = await plc.result(n)
            assert (res.state, res.code) == (DONE_ERROR, r.RESULT_CODES["UNKNOWN"]), res
            n = await plc.issue(GUIDE, recipe=77)
            res = await plc.result(n)
            assert (res.state, res.code) == (DONE_ERROR, r.RESULT_CODES["RECIPE"]), res
            assert "no recipe 77" in res.error
        assert cell.model.moves_accepted == 0


async def test_a_modbus_port_in_use_stops_start_up_with_one_line(tmp_path):
    import socket

    from swpd.assembly import StartupError

    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    cell = Cell(replace(cell_settings(tmp_path), modbus__port=taken.getsockname()[1]))
    try:
        with pytest.raises(StartupError) as e:
            await cell.__aenter__()
        assert str(e.value).startswith(f"Modbus socket 127.0.0.1:{taken.getsockname()[1]}: cannot listen")
        assert not cell.service.plc.is_serving()       # the PLC socket was closed again
    finally:
        taken.close()
        await cell.assembly.close()
