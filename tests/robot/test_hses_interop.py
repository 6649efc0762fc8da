"""Interoperability over real UDP on loopback: the third-party client yrcom against our fake
controller, our client against it, and our client under datagram loss, duplication and delay."""

from __future__ import annotations

import asyncio
import time

import pytest

from swpd.geometry import Pose
from swpd.robot import hses as h
from swpd.robot.base import ControllerRefused, ControllerTimeout, LinkDown, MoveOutcomeUnknown
from swpd.robot.hses_client import HsesController
from swpd.robot.transaction import MoveLost, MoveTransactions
from swpd.sim.faults import Faults
from swpd.sim.hses_server import serve_hses
from swpd.sim.robot import SOFT_LIMIT_ALARM, RobotModel

yrcom = pytest.importorskip("yrcom")

HOME = Pose(800.0, 0.0, 600.0, 180.0, 0.0, 0.0)
FAST = dict(max_accel_mm_s2=200000.0, max_speed_mm_s=2000.0)


def _settle(poll, limit_s=5.0):
    deadline = time.monotonic() + limit_s
    while poll():
        assert time.monotonic() < deadline, "robot did not stop in time"
        time.sleep(0.002)


async def test_yrcom_talks_to_the_fake():
    model = RobotModel(HOME, **FAST)  # powers up servo off, play, remote
    server = await serve_hses(model)
    host, port = server.address

    def session():
        c = yrcom.HsesClient(host, port, timeout=2.0)
        c.open()
        try:
            s = c.read_status()
            assert s["play"] and s["cmd_remote"] and not s["servo_on"] and not s["running"]
            pos = c.read_position(101)
            assert (pos["pos_X"], pos["pos_Y"], pos["pos_Z"], pos["pos_Rx"]) == (800.0, 0.0, 600.0, 180.0)
            with pytest.raises(yrcom.HsesError):  # servo off: the move is refused
                c.move_cartesian(yrcom.CartesianMove(x=1000, speed=5000, coord=16), mode=3)
            c.servo(True)
            assert c.read_status()["servo_on"]
            c.move_cartesian(yrcom.CartesianMove(x=2000, y=-1500, z=500, speed=5000, coord=16), mode=3)
            _settle(lambda: c.read_status()["running"])
            pos = c.read_position(101)
            assert (pos["pos_X"], pos["pos_Y"], pos["pos_Z"]) == (802.0, -1.5, 600.5)
            # a target outside the soft limits: refused and an alarm raised
            with pytest.raises(yrcom.HsesError):
                c.move_cartesian(yrcom.CartesianMove(x=9_000_000, z=600_000, rx=1_800_000,
                                                     speed=5000, coord=16), mode=2)
            assert c.read_status()["alarm"]
            assert c.read_alarm(1)["alarm_code"] == SOFT_LIMIT_ALARM
            assert c.read_alarm_history(1)["alarm_code"] == SOFT_LIMIT_ALARM
            c.reset_alarm()
            assert not c.read_status()["alarm"] and c.read_alarm(1)["alarm_code"] == 0
            c.write_d_var(7, -99887766)
            c.write_b_var(8, 200)
            c.write_i_var(9, -1234)
            c.write_r_var(10, 0.125)
            assert (c.read_d_var(7), c.read_b_var(8), c.read_i_var(9), c.read_r_var(10)) == (
                -99887766, 200, -1234, 0.125)
            c.write_position_var(11, yrcom.PositionVar(16, axes=[1000, 2000, 3000, 1800000, 0, 0]))
            pv = c.read_position_var(11)
            assert pv.data_type == 16 and pv.axes[:6] == [1000, 2000, 3000, 1800000, 0, 0]
            assert c.read_system_info(11)["model"] == "SWPD-SIM-ARC"
        finally:
            c.close()

    try:
        await asyncio.wait_for(asyncio.to_thread(session), 30)
    finally:
        await server.close()
    assert model.variables.get("D", 7) == -99887766  # written into the shared model
    assert model.moves_accepted == 1


async def _wait_still(c: HsesController, limit_s: float = 5.0) -> None:
    deadline = time.monotonic() + limit_s
    while (await c.read_status()).running:
        assert time.monotonic() < deadline, "robot did not stop in time"
        await asyncio.sleep(0.002)


async def test_our_client_reads_hses_only_data_from_the_fake():
    # What every backend does (status, moves, hold, alarms) is in
    # tests/robot/test_controller_conformance.py; here what only HSES carries.
    model = RobotModel(HOME, **FAST)
    server = await serve_hses(model)
    c = HsesController(*server.address, timeout_s=1.0, retries=2)
    try:
        with pytest.raises(ControllerRefused) as e:
            await c.move_increment(Pose(1, 0, 0), 100)
        assert e.value.added_status == 0x2070 and "servo is off" in str(e.value)  # the manual's text
        await c.write_variable("D", 3, 424242)
        await c.write_variable("R", 4, -2.5)
        await c.write_variable("P", 5, Pose(1.5, 2.5, 3.5, 180, 0, 0))
        assert await c.read_variable("D", 3) == 424242
        assert await c.read_variable("R", 4) == -2.5
        assert await c.read_variable("P", 5) == Pose(1.5, 2.5, 3.5, 180, 0, 0)
        assert (await c.read_system_info()).model == "SWPD-SIM-ARC"
        assert len(await c.read_pulse_position()) == 8
    finally:
        await c.close()
        await server.close()


@pytest.mark.slow
async def test_twenty_percent_loss_reads_and_moves_exact():
    """Under 20 % loss every move goes through the move transactions: a lost reply of a move
    that ran is resolved by watching, a lost request ends held (never re-sent by swpd). In
    this fault model nothing is delayed, so the test itself releases the hold and sends again."""
    model = RobotModel.ready(HOME, **FAST)
    faults = Faults(drop=0.2, seed=2024)
    server = await serve_hses(model, faults=faults)
    c = HsesController(*server.address, timeout_s=0.03, retries=12)
    tx = MoveTransactions(c, window_s=0.0, resolve_s=0.15, poll_s=0.005)
    delta = Pose(0.7, -0.3, 0.2)
    lost = resolved = 0
    try:
        for _ in range(100):
            s = await c.read_status()
            assert s.servo_on and s.play
        for _ in range(10):
            while True:
                start, st = await c.read_position(), await c.read_status()
                try:
                    outcome = await tx.send("step", lambda: c.move_increment(delta, 800.0), start, st, 0.01)
                    resolved += outcome.resolved
                    break
                except MoveLost:
                    lost += 1
                    assert model.status().hold_command and model.pose() == start
                    await c.hold(False)
            await _wait_still(c)
        final = await c.read_position()
    finally:
        await c.close()
        await server.close()
    assert faults.counts["dropped"] > 20  # the loss really happened
    assert model.moves_accepted == 10     # none lost, none doubled
    expected = Pose(HOME.x + 7.0, HOME.y - 3.0, HOME.z + 2.0, 180.0, 0.0, 0.0)
    assert final == expected
    assert model.pose() == expected


class DropNth:
    """Faults stand-in: drop exactly the n-th datagram of one direction."""

    def __init__(self, direction: str, n: int):
        self.direction, self.n, self.seen = direction, n, 0

    def plan(self, direction: str):
        if direction != self.direction:
            return [0.0]
        self.seen += 1
        return [] if self.seen == self.n else [0.0]


async def _send_move(c, tx, delta):
    start, st = await c.read_position(), await c.read_status()
    return await tx.send("move", lambda: c.move_increment(delta, 500), start, st, 0.01)


async def test_lost_move_reply_is_resolved_by_reading():
    model = RobotModel.ready(HOME, **FAST)
    # replies: 1 position, 2 status, 3 = the move's reply -> lost
    server = await serve_hses(model, faults=DropNth("out", 3))
    c = HsesController(*server.address, timeout_s=0.05, retries=3)
    tx = MoveTransactions(c, resolve_s=0.3, poll_s=0.005)
    try:
        assert (await _send_move(c, tx, Pose(0, 0, -1.0))).resolved
        await _wait_still(c)
        assert await c.read_position() == Pose(800.0, 0.0, 599.0, 180.0, 0.0, 0.0)
    finally:
        await c.close()
        await server.close()
    assert c.stats["moves_lost"] == 1 and model.moves_accepted == 1


async def test_lost_move_request_is_not_resent_and_ends_held():
    model = RobotModel.ready(HOME, **FAST)
    # requests: 1 position, 2 status, 3 = the move -> lost
    server = await serve_hses(model, faults=DropNth("in", 3))
    c = HsesController(*server.address, timeout_s=0.05, retries=3)
    tx = MoveTransactions(c, window_s=5.0, resolve_s=0.1, poll_s=0.005)
    try:
        with pytest.raises(MoveLost, match=r"did not move.*not re-sent.*robot held \(hses\)"):
            await _send_move(c, tx, Pose(0, 0, -1.0))
        assert await c.read_position() == HOME
    finally:
        await c.close()
        await server.close()
    assert model.moves_accepted == 0 and model.status().hold_command
    assert c.stats["moves_lost"] == 1 and tx.open_move() is not None


class DuplicateMoveLoseFirstReply:
    """The network delivers the move request twice and loses the first copy's reply."""

    def __init__(self):
        self.seen = {"in": 0, "out": 0}

    def plan(self, direction: str):
        self.seen[direction] += 1
        if direction == "in" and self.seen["in"] == 3:  # 1 position, 2 status, 3 the move
            return [0.0, 0.0]
        if direction == "out" and self.seen["out"] == 3:
            return []
        return [0.0]


async def test_duplicated_move_request_runs_once_and_is_reported_executing():
    model = RobotModel.ready(HOME, max_accel_mm_s2=2000.0)  # slow enough to be still moving
    server = await serve_hses(model, faults=DuplicateMoveLoseFirstReply())
    c = HsesController(*server.address, timeout_s=0.5, retries=3)
    tx = MoveTransactions(c, resolve_s=0.5, poll_s=0.005)
    try:
        # the second copy is refused "moving": only our own first copy can be running
        assert (await _send_move(c, tx, Pose(5.0, 0, 0))).resolved
        await _wait_still(c)
        assert await c.read_position() == Pose(805.0, 0.0, 600.0, 180.0, 0.0, 0.0)
    finally:
        await c.close()
        await server.close()
    assert model.moves_accepted == 1


async def test_event_loop_path_without_fast_wait():
    model = RobotModel.ready(HOME, **FAST)
    server = await serve_hses(model, faults=Faults(drop=0.1, seed=9))
    c = HsesController(*server.address, timeout_s=0.03, retries=10, fast_wait_s=0)
    try:
        for _ in range(30):
            assert (await c.read_status()).servo_on
        await c.move_absolute(Pose(801.0, 0.0, 600.0, 180.0, 0.0, 0.0), 500)
        await _wait_still(c)
        assert await c.read_position() == Pose(801.0, 0.0, 600.0, 180.0, 0.0, 0.0)
    except MoveOutcomeUnknown:
        assert model.moves_accepted == 0  # the rule: raised only when nothing moved
    finally:
        await c.close()
        await server.close()
    assert c.stats["fast"] == 0


async def test_duplicate_and_late_replies_never_answer_the_wrong_request():
    model = RobotModel.ready(HOME, **FAST)
    for i in range(20):
        model.variables.set("D", i, 1000 + i)
    faults = Faults(duplicate=0.4, delay=0.3, delay_s=0.03, directions=("out",), seed=5)
    server = await serve_hses(model, faults=faults)
    c = HsesController(*server.address, timeout_s=0.02, retries=10)
    try:
        for k in range(120):
            i = k % 20
            assert await c.read_variable("D", i) == 1000 + i
    finally:
        await c.close()
        await server.close()
    assert faults.counts["duplicated"] > 10 and faults.counts["delayed"] > 10
    assert c.stats["dropped"] > 10  # late copies and duplicates arrived and were dropped


async def test_silent_controller_times_out_within_bound():
    import socket

    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))  # receives, never answers
    c = HsesController(*sink.getsockname(), timeout_s=0.02, retries=2)
    t0 = time.monotonic()
    try:
        with pytest.raises(ControllerTimeout):
            await c.read_status()
        # a move first reads the arm configuration it must carry: no answer, nothing moved
        with pytest.raises(ControllerTimeout):
            await c.move_increment(Pose(1, 0, 0), 10)
        assert c.stats["moves_lost"] == 0
        c.arm, c.arm_read_at = h.PositionData(h.FRAME_BASE, 0, 0, 0, 0, (0,) * 8), time.monotonic()
        with pytest.raises(MoveOutcomeUnknown):  # a move with no reply: outcome unknown, at once
            await c.move_increment(Pose(1, 0, 0), 10)
        assert c.stats["moves_lost"] == 1
    finally:
        await c.close()
        sink.close()
    assert time.monotonic() - t0 < 5.0


async def test_nothing_listening_is_link_down_without_waiting_out_the_timeouts():
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    for fast in (0.005, 0.0):
        c = HsesController("127.0.0.1", port, timeout_s=5.0, retries=2, fast_wait_s=fast)
        t0 = time.monotonic()
        try:
            with pytest.raises(LinkDown, match="nothing answers"):
                await c.read_status()
        finally:
            await c.close()
        assert time.monotonic() - t0 < 4.0  # ICMP port unreachable ends each attempt early


def test_refusal_names_the_added_status():
    e = h.HsesRefused(0x8A, 0x1F, 0x2100)
    assert "command remote is not set" in str(e) and "0x2100" in str(e)


async def test_moves_carry_the_arm_configuration_just_read(monkeypatch):
    """A robot in form 5 with tool 1: a 0x8A move naming form 0 asks for another joint solution
    (yrcom's default; the fake refuses it, 0xB00C); swpd's client sends what 0x75 reported."""
    from swpd.robot import hses_client

    model = RobotModel(HOME, servo_on=True, **FAST)
    model.arm_form, model.tool_number = 5, 1
    server = await serve_hses(model)
    host, port = server.address

    def third_party_move_with_form_0():
        c = yrcom.HsesClient(host, port, timeout=2.0)
        c.open()
        try:
            with pytest.raises(yrcom.HsesError):
                c.move_cartesian(yrcom.CartesianMove(x=1000, speed=5000, coord=16, tool_no=1), mode=3)
            c.move_cartesian(yrcom.CartesianMove(x=1000, speed=5000, coord=16, type=5, tool_no=1), mode=3)
            _settle(lambda: c.read_status()["running"])
        finally:
            c.close()

    c = HsesController(host, port, timeout_s=0.5)
    try:
        await asyncio.to_thread(third_party_move_with_form_0)
        assert model.moves_accepted == 1
        # no position read yet on this link: the move reads the configuration first
        await c.move_absolute(Pose(800.0, 0.0, 590.0, 180.0, 0.0, 0.0), 200.0)
        assert model.wait_until_still(5.0)
        assert (c.arm.form, c.arm.tool) == (5, 1)
        model.arm_form = 3  # the robot's own program changed the configuration, unseen by swpd
        monkeypatch.setattr(hses_client, "ARM_FRESH_S", 0.0)  # the last read is now too old to trust
        await c.move_increment(Pose(0.0, 0.0, -5.0), 200.0)
        assert c.arm.form == 3
        assert model.wait_until_still(5.0)
        assert model.moves_accepted == 3
        assert model.pose().z == pytest.approx(585.0, abs=1e-6)
    finally:
        await c.close()
        await server.close()
