"""A PLC for the Modbus tests: pymodbus's own client doing the handshake of protocols/modbus.md.

Written from the document, not from swpd's code: addresses and encodings are restated here
so that a change of the map breaks the tests.
"""

from __future__ import annotations

import asyncio
import time

from pymodbus.client import AsyncModbusTcpClient

DETECT, GUIDE, WATCH, LEAVE, ABORT, RESET = 1, 2, 3, 4, 5, 6
SEAM = 10
IDLE, BUSY, DONE_OK, DONE_ERROR = 0, 1, 2, 3


def int32(high: int, low: int) -> int:
    v = high << 16 | low
    return v - (1 << 32) if v & 0x80000000 else v


def xyz_mm(regs: list[int]) -> tuple[float, float, float]:
    return tuple(int32(regs[i], regs[i + 1]) / 1000.0 for i in (0, 2, 4))


def rxyz_deg(regs: list[int]) -> tuple[float, float, float]:
    return tuple(int32(regs[i], regs[i + 1]) / 10000.0 for i in (0, 2, 4))


def unit16(regs: list[int]) -> tuple[float, float, float]:
    return tuple((v - (1 << 16) if v & 0x8000 else v) / 10000.0 for v in regs[:3])


def ascii_text(regs: list[int]) -> str:
    raw = b"".join(bytes([r >> 8, r & 0xFF]) for r in regs)
    return raw.split(b"\0", 1)[0].decode("ascii")


class Plc:
    def __init__(self, host: str, port: int):
        self.client = AsyncModbusTcpClient(host, port=port, timeout=3, retries=0)
        self.counter = 0

    async def __aenter__(self) -> "Plc":
        assert await self.client.connect(), "PLC could not connect"
        regs = await self.read(100, 1)
        self.counter = regs[0]   # carry on from the counter swpd took last
        return self

    async def __aexit__(self, *exc) -> None:
        self.client.close()

    async def read(self, address: int, count: int) -> list[int]:
        rr = await self.client.read_holding_registers(address, count=count)
        assert not rr.isError(), rr
        return list(rr.registers)

    async def issue(self, command: int, recipe: int = 0, argument: int = 0) -> int:
        """Command, recipe, argument, then the next counter: one FC 16 write of HR 0-3."""
        self.counter = (self.counter + 1) % 65536
        rr = await self.client.write_registers(0, [command, self.counter, recipe, argument])
        assert not rr.isError(), rr
        return self.counter

    async def issue_separately(self, command: int, recipe: int = 0) -> int:
        """The same with FC 6 writes, the counter last (what a simple PLC block does)."""
        self.counter = (self.counter + 1) % 65536
        for address, value in ((0, command), (2, recipe), (3, 0), (1, self.counter)):
            rr = await self.client.write_register(address, value)
            assert not rr.isError(), rr
        return self.counter

    async def taken(self, counter: int, timeout: float = 5.0) -> list[int]:
        """Wait until swpd took ``counter`` (HR 100); returns HR 100-104."""
        end = time.monotonic() + timeout
        while True:
            regs = await self.read(100, 5)
            if regs[0] == counter:
                return regs
            assert time.monotonic() < end, f"request {counter} not taken: {regs}"
            await asyncio.sleep(0.02)

    async def result(self, counter: int, timeout: float = 60.0) -> "Result":
        """Wait until the request ``counter`` is done (HR 101 = 2 or 3); everything it left."""
        end = time.monotonic() + timeout
        while True:
            regs = await self.read(100, 28)
            if regs[0] == counter and regs[1] in (DONE_OK, DONE_ERROR):
                return await self.snapshot()
            assert time.monotonic() < end, f"request {counter} not done: {regs[:5]}"
            await asyncio.sleep(0.05)

    async def torch(self) -> "Result":
        """HR 200-214: the torch pose's Rx Ry Rz, the seam frame, the seam's point counts."""
        a = await self.read(200, 15)
        return Result(rxyz=rxyz_deg(a[0:6]), travel=unit16(a[6:9]), normal=unit16(a[9:12]),
                      orientation=a[12], points=a[13], poor=a[14])

    async def snapshot(self) -> "Result":
        a = await self.read(100, 100)
        return Result(taken=a[0], state=a[1], code=a[2], heartbeat=a[3], confidence=a[4] / 1000.0,
                      swp=xyz_mm(a[10:16]), ewp=xyz_mm(a[16:22]), tcp=xyz_mm(a[22:28]),
                      job=int32(a[30], a[31]), recipe=a[32], link=a[33], robot=a[34], daemon=a[35],
                      last=(a[40], a[41], a[42]), error=ascii_text(a[50:90]), recipe_name=ascii_text(a[90:100]))


class Result:
    def __init__(self, **kw):
        self.__dict__.update(kw)

    def __repr__(self) -> str:
        return f"Result({self.__dict__})"
