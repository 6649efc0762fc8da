"""The Modbus server on loopback with pymodbus's own client as the PLC, and a stand-in job
runner (the daemon's runner is driven in test_modbus_cell.py): the register map, the
handshake, refusals, the allow-list and the connection limit."""

from __future__ import annotations

import asyncio

import pytest
from modbus_plc import BUSY, DETECT, DONE_ERROR, DONE_OK, GUIDE, Plc, ascii_text

from swpd.config import ModbusSettings
from swpd.modbus import registers as r
from swpd.modbus.server import ModbusPlcServer
from swpd.plc import ERROR_CODES, PlcError, Reply


class Runner:
    """Answers like the daemon's handler; ``gate`` holds a job until the test releases it."""

    def __init__(self):
        self.requests = []
        self.gate = asyncio.Event()
        self.gate.set()
        self.running = None

    async def __call__(self, request, peer):
        self.requests.append(request)
        if request.command == "DETECT" and request.args and request.args[0] == 77:
            raise PlcError("RECIPE", "no recipe 77 (recipes: 0, 1)")
        self.running = f"job x-0042 ({request.command})"
        try:
            await self.gate.wait()
        finally:
            self.running = None
        if request.command == "GUIDE":
            return Reply.okay("GUIDE", job="x-0042", swp=[812.345, -20.118, -101.992], ewp=None,
                              conf=0.912, at=[812.345, -20.118, -101.990])
        return Reply.okay(request.command, job="x-0042", swp=[1.5, -2000.25, 0.001],
                          ewp=[-3.0, 4.0, 5.0], conf=0.5)


async def _server(runner, **kw) -> ModbusPlcServer:
    server = ModbusPlcServer(ModbusSettings(port=0, **kw), runner,
                             job_in_progress=lambda: runner.running,
                             recipe_name=lambda n: {0: "default", 3: "bracket left"}.get(n))
    await server.start()
    return server


async def test_detect_result_lands_in_the_registers_high_word_first():
    runner = Runner()
    server = await _server(runner)
    try:
        async with Plc(*server.address) as plc:
            n = await plc.issue(DETECT, recipe=3)
            res = await plc.result(n, timeout=5)
            assert (res.state, res.code) == (DONE_OK, 0)
            assert res.swp == (1.5, -2000.25, 0.001) and res.ewp == (-3.0, 4.0, 5.0)
            assert res.confidence == 0.5 and res.job == 42 and res.recipe == 3
            assert res.recipe_name == "bracket left" and res.last == (n, DONE_OK, 0)
            # -2000.25 mm = -2000250 um = 0xFFE17A86 (two's complement): high word first
            raw = await plc.read(112, 2)
            assert raw == [0xFFE1, 0x7A86]
            assert runner.requests[-1].command == "DETECT" and runner.requests[-1].args == (3.0,)
            # the same counter written again is not a new request
            await plc.client.write_register(1, n)
            await asyncio.sleep(0.1)
            assert len(runner.requests) == 1
    finally:
        await server.close()


async def test_guide_without_ewp_is_ok_with_code_1_and_zero_ewp():
    runner = Runner()
    server = await _server(runner)
    try:
        async with Plc(*server.address) as plc:
            n = await plc.issue_separately(GUIDE)
            res = await plc.result(n, timeout=5)
            assert (res.state, res.code) == (DONE_OK, 1)
            assert res.ewp == (0.0, 0.0, 0.0) and res.tcp == (812.345, -20.118, -101.99)
            assert runner.requests[-1].args == ()
    finally:
        await server.close()


async def test_busy_bad_command_and_bad_recipe_get_their_codes():
    runner = Runner()
    runner.gate.clear()
    server = await _server(runner)
    try:
        async with Plc(*server.address) as plc:
            first = await plc.issue(GUIDE)
            assert (await plc.taken(first))[1] == BUSY
            second = await plc.issue(DETECT)
            res = await plc.result(second, timeout=5)
            assert (res.state, res.code) == (DONE_ERROR, r.RESULT_CODES["BUSY"])
            assert res.error.startswith("BUSY job x-0042 (GUIDE) in progress")
            assert len(runner.requests) == 1          # the running job was not disturbed
            runner.gate.set()
            for _ in range(100):
                if (await plc.snapshot()).last[0] == first:
                    break
                await asyncio.sleep(0.02)
            res = await plc.snapshot()
            assert res.last == (first, DONE_OK, 1) and res.swp == (812.345, -20.118, -101.992)
            assert (res.taken, res.state, res.code) == (second, DONE_ERROR, r.RESULT_CODES["BUSY"])
            bad = await plc.issue(42)
            res = await plc.result(bad, timeout=5)
            assert (res.state, res.code) == (DONE_ERROR, r.RESULT_CODES["UNKNOWN"]) and "command 42" in res.error
            bad = await plc.issue(DETECT, recipe=77)
            res = await plc.result(bad, timeout=5)
            assert (res.state, res.code) == (DONE_ERROR, r.RESULT_CODES["RECIPE"]) and "no recipe 77" in res.error
    finally:
        await server.close()


async def test_writes_outside_hr_0_3_and_other_function_codes_are_refused():
    server = await _server(Runner())
    try:
        async with Plc(*server.address) as plc:
            assert len(await plc.read(0, 125)) == 125 and len(await plc.read(125, 90)) == 90
            rr = await plc.client.write_register(101, 2)
            assert rr.isError() and rr.exception_code == 2            # illegal data address
            rr = await plc.client.read_holding_registers(215, count=1)
            assert rr.isError() and rr.exception_code == 2
            rr = await plc.client.write_coil(0, True)
            assert rr.isError() and rr.exception_code == 1            # illegal function
            rr = await plc.client.read_input_registers(0, count=1)
            assert rr.isError() and rr.exception_code == 1
            assert (await plc.read(101, 1)) == [0]
    finally:
        await server.close()


async def test_heartbeat_counts_while_healthy():
    server = await _server(Runner())
    try:
        async with Plc(*server.address) as plc:
            first = (await plc.read(103, 1))[0]
            await asyncio.sleep(2.3)
            assert (await plc.read(103, 1))[0] - first >= 2
    finally:
        await server.close()


async def _closed_by_server(address) -> bool:
    """Connect and send a valid read (FC 3 of HR 100): True when the server just closes."""
    reader, writer = await asyncio.open_connection(*address)
    writer.write(bytes([0, 1, 0, 0, 0, 6, 1, 3, 0, 100, 0, 1]))
    try:
        data = await asyncio.wait_for(reader.read(100), 3.0)
    finally:
        writer.close()
    return data == b""


async def test_allow_list_and_connection_limit_close_the_connection():
    server = await _server(Runner(), allow=("10.0.0.0/8",))
    try:
        assert await _closed_by_server(server.address)
        assert server.refused == 1
    finally:
        await server.close()
    server = await _server(Runner(), max_clients=1)
    try:
        async with Plc(*server.address) as plc:
            assert await _closed_by_server(server.address)
            assert len(await plc.read(100, 1)) == 1      # the first PLC is still served
            assert server.refused == 1
        await asyncio.sleep(0.1)
        assert not await _closed_by_server(server.address)   # its place is free again
    finally:
        await server.close()


def test_every_err_code_has_its_own_result_code():
    numbers = [r.RESULT_CODES[c] for c in ERROR_CODES]   # KeyError: a code without a number
    assert len(set(numbers)) == len(numbers) and 0 not in numbers and 1 not in numbers
    assert r.result_code("SOMETHING_NEW") == r.RESULT_OTHER


def test_encodings_round_trip():
    for v in (0, 1, -1, 2**31 - 1, -(2**31), 123456789, -987654321):
        assert r.words_int32(*r.int32_words(v)) == v
    assert r.int32_words(2**40) == [0x7FFF, 0xFFFF]            # saturated, never wrapped
    assert r.words_mm(r.mm_words((812.3456, -0.0004, -1500.0))) == (812.346, -0.0, -1500.0)
    assert ascii_text(r.text_words("MISPLACED part", 4)) == "MISPLAC"[:8] + "E"


async def test_watch_and_leave_take_hr3_as_their_argument_abort_reset_none():
    runner = Runner()
    server = await _server(runner)
    try:
        async with Plc(*server.address) as plc:
            for command, argument, want in ((3, 120, ("WATCH", (120.0,))), (4, 0, ("LEAVE", ())),
                                            (5, 7, ("ABORT", ())), (6, 0, ("RESET", ())),
                                            (7, 0, ("CHECK", ())), (8, 0, ("CALIBRATE", ())),
                                            (9, 0, ("ACCEPT", ()))):
                n = await plc.issue(command, recipe=9, argument=argument)
                res = await plc.result(n, timeout=5)
                assert res.state == DONE_OK, res
                assert (runner.requests[-1].command, runner.requests[-1].args) == want
    finally:
        await server.close()


async def test_a_port_in_use_is_one_clear_error_and_pymodbus_logs_in_our_json():
    import io
    import json
    import socket

    from swpd import log

    stream = io.StringIO()
    log.configure("json", "info", stream=stream)
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    try:
        server = ModbusPlcServer(ModbusSettings(port=taken.getsockname()[1]), Runner(),
                                 job_in_progress=lambda: None)
        with pytest.raises(RuntimeError):
            await server.start()
    finally:
        taken.close()
        log.configure("json", "info")
    records = [json.loads(ln) for ln in stream.getvalue().splitlines() if ln.strip()]   # all JSON
    assert any(r.get("event") == "pymodbus" and "address already in use" in r.get("message", "")
               for r in records), records


def test_a_modbus_socket_on_the_network_must_name_its_plcs():
    from swpd.config import ConfigError, from_mapping

    with pytest.raises(ConfigError, match=r"modbus.allow: modbus.host '0.0.0.0' is not loopback"):
        from_mapping({"modbus": {"host": "0.0.0.0"}})
    with pytest.raises(ConfigError, match=r"modbus.allow\[0\]: 0.0.0.0/0 lets any address in"):
        from_mapping({"modbus": {"host": "0.0.0.0", "allow": ["0.0.0.0/0"]}})
    ok = from_mapping({"modbus": {"host": "0.0.0.0", "allow": ["192.168.10.20"]}})
    assert ok.modbus.allow == ("192.168.10.20",)
    assert from_mapping({"modbus": {"host": "0.0.0.0", "allow": ["0.0.0.0/0"], "allow_any": True}}).modbus.allow_any


def test_every_plc_error_code_has_its_own_modbus_result_code():
    """A PLC program branches on HR 102: each ERR code of the line protocol gets its own
    fixed number, none shared, none the catch-all 99 or an OK value."""
    from swpd.plc import ERROR_CODES
    numbers = {code: r.RESULT_CODES.get(code) for code in ERROR_CODES}
    assert all(n is not None for n in numbers.values()), [c for c, n in numbers.items() if n is None]
    assert len(set(numbers.values())) == len(numbers)
    assert not {0, 1, r.RESULT_OTHER} & set(numbers.values())


def test_every_line_protocol_command_but_the_queries_can_be_issued():
    """The Modbus command register reaches every line-protocol request a PLC sends to act
    (the queries PING and STATUS have registers of their own; SEAM measures the seam, its
    points ``SEAM i`` are the line protocol's)."""
    from swpd.plc import COMMANDS
    assert {c.name for c in r.Command} == set(COMMANDS) - {"PING", "STATUS"}
