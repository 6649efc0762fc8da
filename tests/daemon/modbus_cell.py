"""The daemon in-process with the fake cell, for the Modbus and recipe tests (the real
assembly: virtual rig, detector, triangulation, hand-eye)."""

from __future__ import annotations

import asyncio

import numpy as np
from inprocess_daemon import InProcessDaemon
from modbus_plc import DONE_ERROR, DONE_OK, Plc

from swpd.config import Settings, replace
from swpd.plc import parse_reply

T = 60.0


def cell_settings(tmp_path, **kw) -> Settings:
    return replace(Settings(), plc__port=0, modbus__port=0, http__port=0,
                   controller__transport="fake", sim__serial=False,
                   motion__fast_speed_mm_s=600.0, motion__slow_speed_mm_s=100.0,
                   motion__max_speed_mm_s=1000.0, recipes__path=str(tmp_path), **kw)


class Cell(InProcessDaemon):
    """The daemon in-process with the fake cell; recipes written by the test into tmp_path."""

    def swp_true(self) -> np.ndarray:
        from swpd.sim.render import render_pair

        truth = render_pair(self.assembly.cell.scene, self.assembly.calib, self.capture_pose).truth
        return np.asarray(truth["swp_base_mm"], float)

    def plc(self) -> Plc:
        return Plc(*self.service.modbus.address)

    async def line(self, text: str):
        reader, writer = await asyncio.open_connection(*self.service.plc.address)
        writer.write(text.encode() + b"\r\n")
        await writer.drain()
        try:
            return parse_reply((await asyncio.wait_for(reader.readline(), T)).decode())
        finally:
            writer.close()


async def wait_moving(cell: Cell, start: np.ndarray, mm: float = 5.0) -> None:
    loop = asyncio.get_running_loop()
    end = loop.time() + T
    while np.linalg.norm(cell.model.pose().xyz - start) < mm:
        assert loop.time() < end, "the robot never started moving"
        await asyncio.sleep(0.01)


async def last_job_done(plc: Plc, counter: int, timeout: float = T):
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while True:
        res = await plc.snapshot()
        if res.last[0] == counter and res.last[1] in (DONE_OK, DONE_ERROR):
            return res
        assert loop.time() < end, f"job of request {counter} never finished: {res}"
        await asyncio.sleep(0.05)
