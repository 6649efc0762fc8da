"""ABORT always reaches the robot (issue 15, faults 2 and 3): with the Ethernet Server stuck
(a TCP server that never answers) and with every PLC slot taken, one of them by a client
that never reads; an unconfirmed hold is an error; RESET waits out a lost move's window;
a lost position holds; STATUS failures fail over. The robot's own state (the fake cell's
model) is the ground truth."""

from __future__ import annotations

import asyncio
import socket
from pathlib import Path

import numpy as np
import pytest

from swpd import plc
from swpd.camera import StereoCamera, StereoFrame
from swpd.config import Settings, replace
from swpd.daemon_state import DaemonState
from swpd.geometry import Pose
from swpd.pipeline import Detection
from swpd.plc import parse_reply
from swpd.robot import transaction
from swpd.robot.base import ControllerTimeout, MoveOutcomeUnknown
from swpd.robot.factory import make_controller
from swpd.service import Service
from swpd.sim.fake import FakeCell, FakeController
from swpd.sim.robot import RobotModel
from swpd.sim.silent_server import SilentTcpServer
from swpd.stereo.calibration import load as load_calibration
from swpd.systemd import Notifier

T = 15.0
CALIB = load_calibration(Path(__file__).resolve().parents[2] / "config" / "calibration.example.yaml")
HOME = Pose(700.0, 50.0, 500.0, 180.0, 0.0, 0.0)
SWP = np.array([760.0, -30.0, 320.0])


class StillCamera(StereoCamera):
    async def grab(self):
        img = np.zeros((576, 768), np.uint8)
        return StereoFrame(img, img, 0.0, 0.0)


class TruthPipeline:
    """The true SWP, sure: the jobs here are about the robot, not the images."""

    def run(self, left, right, capture_pose):
        return Detection(capture_pose, SWP.copy(), None, np.zeros(3), 0.95, 0.2, 0.3, None,
                         timings_ms={"detection": 1.0}, uncertainty_mm=0.4)


def service(settings, controller) -> Service:
    settings = replace(settings, modbus__port=0, http__port=0)   # ephemeral: parallel runs do not collide
    return Service(settings, controller, StillCamera(), calib=CALIB, pipeline=TruthPipeline(),
                   notifier=Notifier({}))


async def ask(conn, line: str, timeout: float = T):
    r, w = conn
    w.write(line.encode() + b"\r\n")
    await w.drain()
    return parse_reply((await asyncio.wait_for(r.readline(), timeout)).decode())


def dead_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.slow
async def test_abort_holds_the_robot_with_the_ethernet_server_stuck():
    """HSES gone, the Ethernet Server accepts and never answers, serial works. STATUS's 2 s
    limit cancels a request in the banner wait; before, every later request (ABORT's hold
    included) raised EserverProtocolError: ERR INTERNAL and no hold. Now the hold goes to
    every link and serial confirms it."""
    cell = FakeCell(home=HOME, serial=True)
    await cell.start()
    silent = SilentTcpServer()
    await silent.start()
    s = replace(Settings(), plc__port=0, controller__timeout_s=1.0, controller__retries=0,
                controller__fallback=("eserver", "serial"), controller__failover_after=3)
    ctl = make_controller(s.controller, overrides={"addresses": {
        "hses": ["127.0.0.1", dead_udp_port()], "es": list(silent.address),
        "serial": cell.addresses["serial"]}})
    svc = service(s, ctl)
    try:
        await svc.plc.start()                 # the PLC side only: start-up would fail over first
        svc.lifecycle.to(DaemonState.IDLE)    # as start() would
        conn = await asyncio.open_connection(*svc.plc.address)
        status = await ask(conn, "STATUS")
        assert status.ok and status.get("robot") == "unknown"     # the 2 s limit ran out
        rep = await ask(conn, "ABORT")
        assert rep.ok and rep.command == "ABORT" and rep.get("held") == "1", rep.line()
        assert cell.model.status().hold_command
        conn[1].close()
    finally:
        await svc.plc.close()
        await ctl.close()
        await silent.close()
        await cell.close()


async def test_abort_holds_with_every_slot_taken_by_a_job_and_a_client_that_does_not_read(monkeypatch):
    """Two slots: one PLC waits for its GUIDE, the other writes requests and never reads.
    Before: the emergency ABORT got ERR FULL (and the non-reader kept its slot for ever).
    Now: the reserved slot takes the ABORT, the robot is held, the non-reader is dropped."""
    monkeypatch.setattr(plc, "WRITE_TIMEOUT_S", 0.5, raising=False)
    model = RobotModel.ready(HOME, max_accel_mm_s2=20000.0)
    s = replace(Settings(), plc__port=0, plc__max_clients=2, motion__fast_speed_mm_s=20.0,
                motion__slow_speed_mm_s=10.0)
    svc = service(s, FakeController(model))
    await svc.start()
    hog = socket.socket()
    try:
        job = await asyncio.open_connection(*svc.plc.address)
        job[1].write(b"GUIDE\r\n")
        for _ in range(500):
            if model.is_moving:
                break
            await asyncio.sleep(0.01)
        assert model.is_moving
        hog.connect(svc.plc.address)
        hog.setblocking(False)
        for _ in range(50):              # STATUS after STATUS, replies never read
            try:
                hog.send(b"STATUS\r\n" * 200)
            except BlockingIOError:
                pass
            await asyncio.sleep(0.01)
        assert svc.plc.connections == 2
        abort = await asyncio.open_connection(*svc.plc.address)
        rep = await ask(abort, "ABORT")
        assert rep.ok and rep.command == "ABORT" and rep.get("cmd") == "GUIDE", rep.line()
        assert model.status().hold_command
        stopped_at = model.pose()
        await asyncio.sleep(0.2)
        assert np.allclose(model.pose().xyz, stopped_at.xyz)
        guide_reply = parse_reply((await asyncio.wait_for(job[0].readline(), T)).decode())
        assert guide_reply.code == "ABORTED"
        job[1].close()
        abort[1].close()
    finally:
        hog.close()
        await svc.shutdown("test end")


class HoldFails(FakeController):
    """A controller that moves but whose hold never gets through."""

    async def hold(self, on):
        raise ControllerTimeout("fake: no answer to HOLD")


async def test_abort_whose_hold_is_not_confirmed_is_an_error_not_ok():
    """Before: `OK ABORT held=0` although nothing held the robot."""
    model = RobotModel.ready(HOME)
    svc = service(replace(Settings(), plc__port=0), HoldFails(model))
    await svc.start()
    try:
        conn = await asyncio.open_connection(*svc.plc.address)
        rep = await ask(conn, "ABORT")
        assert not rep.ok and rep.code == "ROBOT", rep.line()
        assert "not confirmed" in rep.message and "no answer to HOLD" in rep.message
        conn[1].close()
    finally:
        await svc.shutdown("test end")


class LosesFirstMove(FakeController):
    """The first move request is lost on the way (never executed, no reply)."""

    def __init__(self, model):
        super().__init__(model)
        self.moves = 0

    async def move_increment(self, delta, speed_mm_s):
        self.moves += 1
        if self.moves == 1:
            raise MoveOutcomeUnknown("fake: move sent, no reply")
        await super().move_increment(delta, speed_mm_s)


@pytest.mark.slow
async def test_reset_is_refused_while_a_lost_move_may_still_arrive():
    model = RobotModel.ready(HOME, max_accel_mm_s2=20000.0)
    ctl = LosesFirstMove(model)
    transaction.configure(ctl, window_s=1.5, resolve_s=0.1)
    s = replace(Settings(), plc__port=0, motion__fast_speed_mm_s=200.0, motion__slow_speed_mm_s=100.0)
    svc = service(s, ctl)
    await svc.start()
    try:
        conn = await asyncio.open_connection(*svc.plc.address)
        rep = await ask(conn, "GUIDE")
        assert rep.code == "ROBOT" and "not re-sent" in rep.message and "robot held (fake)" in rep.message
        assert model.status().hold_command and model.moves_accepted == 0
        rep = await ask(conn, "RESET")
        assert rep.code == "HELD" and "may still reach the controller" in rep.message
        assert model.status().hold_command
        await asyncio.sleep(1.6)
        rep = await ask(conn, "RESET")                 # the window is over, nothing moved
        assert rep.ok and not model.status().hold_command
        rep = await ask(conn, "GUIDE")
        assert rep.ok, rep.line()
        assert model.moves_accepted == 2
        conn[1].close()
    finally:
        await svc.shutdown("test end")


class ReadsDieAfterTheMove(FakeController):
    """The position becomes unreadable once the move runs; the hold still gets through."""

    def __init__(self, model):
        super().__init__(model)
        self.moving = False

    async def move_increment(self, delta, speed_mm_s):
        await super().move_increment(delta, speed_mm_s)
        self.moving = True

    async def read_position(self):
        if self.moving:
            raise ControllerTimeout("fake: position read timed out")
        return await super().read_position()


async def test_lost_position_during_a_move_holds_and_says_so():
    from swpd.motion import MotionError, guide

    model = RobotModel.ready(HOME)
    ctl = ReadsDieAfterTheMove(model)
    s = Settings()
    try:
        await asyncio.wait_for(guide(ctl, Pose(*SWP, 180.0, 0.0, 0.0), s.motion, poll_s=0.01), T)
        raise AssertionError("guide went on without the position")
    except MotionError as exc:
        assert "lost the robot position" in exc.message and "robot held (fake)" in exc.message
    assert model.status().hold_command
    assert await asyncio.to_thread(model.wait_until_still, 5.0)     # decelerates, stops
    assert np.linalg.norm(model.pose().xyz - SWP) > 10.0             # well short of the target


@pytest.mark.slow
async def test_status_failures_count_towards_failover():
    """Before: STATUS's 2 s limit cancelled each read of a silent HSES link before the link
    had failed, so STATUS-only traffic never failed over (`link=hses robot=unknown`)."""
    cell = FakeCell(home=HOME)
    await cell.start()
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))          # receives, never answers
    s = replace(Settings(), plc__port=0, controller__timeout_s=0.6, controller__retries=3,
                controller__fallback=("eserver",), controller__failover_after=1)
    ctl = make_controller(s.controller, overrides={"addresses": {
        "hses": list(sink.getsockname()), "es": cell.addresses["es"]}, "serial_device": None})
    svc = service(s, ctl)
    try:
        await svc.plc.start()
        svc.lifecycle.to(DaemonState.IDLE)    # as start() would
        conn = await asyncio.open_connection(*svc.plc.address)
        first = await ask(conn, "STATUS")
        assert first.get("robot") == "unknown" and first.get("link") == "hses"
        await asyncio.sleep(1.0)           # the read goes on and fails over meanwhile
        second = await ask(conn, "STATUS")
        assert second.get("link") == "eserver" and second.get("robot") == "ready", second.line()
        conn[1].close()
    finally:
        await svc.plc.close()
        await ctl.close()
        sink.close()
        await cell.close()


class BugAfterTheMove(FakeController):
    """A bug (not a controller error) surfaces once the robot moves."""

    async def read_status(self):
        st = await super().read_status()
        if st.running:
            raise KeyError("decoder bug")
        return st


async def test_a_bug_during_motion_still_holds_the_robot():
    from swpd.motion import MotionError, guide

    model = RobotModel.ready(HOME)
    try:
        await asyncio.wait_for(guide(BugAfterTheMove(model), Pose(*SWP, 180.0, 0.0, 0.0),
                                     Settings().motion, poll_s=0.01), T)
        raise AssertionError("guide went on after the bug")
    except MotionError as exc:
        assert exc.code == "INTERNAL" and "KeyError" in exc.message and "robot held (fake)" in exc.message
    assert model.status().hold_command


class StatusBug(FakeController):
    async def read_status(self):
        if getattr(self, "broken", False):
            raise KeyError("decoder bug")
        return await super().read_status()


async def test_status_answers_robot_unknown_when_the_backend_has_a_bug():
    """Before: a non-controller exception made STATUS answer ERR INTERNAL, again and again."""
    ctl = StatusBug(RobotModel.ready(HOME))
    svc = service(replace(Settings(), plc__port=0), ctl)
    await svc.start()
    try:
        ctl.broken = True
        conn = await asyncio.open_connection(*svc.plc.address)
        for _ in range(3):
            rep = await ask(conn, "STATUS")
            assert rep.ok and rep.get("robot") == "unknown", rep.line()
        conn[1].close()
    finally:
        await svc.shutdown("test end")
