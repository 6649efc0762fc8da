"""The service's job handling over the real PLC socket, with the in-process fake controller,
a stand-in camera and a stand-in detection pipeline (the vision piece has its own tests;
tests/daemon/test_daemon_e2e.py runs the real pipeline on rendered images)."""

from __future__ import annotations

import asyncio
import os
import socket
from pathlib import Path

import numpy as np
import pytest

from swpd.camera import CameraError, StereoCamera, StereoFrame
from swpd.config import Settings, replace
from swpd.geometry import Pose
from swpd.pipeline import Detection
from swpd.plc import PlcError, parse_reply
from swpd.service import Service
from swpd.sim.fake import FakeController
from swpd.sim.robot import RobotModel
from swpd.stereo.calibration import load as load_calibration
from swpd.systemd import Notifier
from swpd import motion

T = 10.0
CALIB = load_calibration(Path(__file__).resolve().parents[2] / "config" / "calibration.example.yaml")
HOME = Pose(700.0, 50.0, 500.0, 180.0, 0.0, 0.0)
SWP = np.array([760.0, -30.0, 320.0])
EWP = np.array([860.0, -30.0, 320.0])


def fast_settings(**kw) -> Settings:
    s = Settings()
    return replace(
        s, plc__port=0, modbus__port=0, http__port=0, motion__fast_speed_mm_s=800.0, motion__slow_speed_mm_s=200.0,
        motion__max_speed_mm_s=1000.0, **kw,
    )


class StillCamera(StereoCamera):
    def __init__(self):
        self.grabs = 0
        self.fail = False

    async def grab(self):
        self.grabs += 1
        if self.fail:
            raise CameraError("left camera /dev/video0 stopped delivering frames")
        img = np.zeros((576, 768), np.uint8)
        return StereoFrame(img, img, 0.0, 0.0)


class TruthPipeline:
    """Reports the true SWP/EWP and records the capture pose it was given."""

    def __init__(self, model, confidence=0.95, ray_gap=0.2, not_found=False, uncertainty=0.4):
        self.model = model
        self.uncertainty = uncertainty
        self.confidence = confidence
        self.ray_gap = ray_gap
        self.not_found = not_found
        self.capture_poses = []

    def run(self, left, right, capture_pose):
        self.capture_poses.append((capture_pose, self.model.pose()))
        if self.not_found:
            raise PlcError("NOTFOUND", "no SWP in the left image: no edges")
        doubt = None if self.ray_gap <= 1.5 else f"the two rays miss each other by {self.ray_gap} mm"
        return Detection(capture_pose, SWP.copy(), EWP.copy(), np.zeros(3), self.confidence,
                         self.ray_gap, 0.3, doubt, timings_ms={"detection": 1.0, "triangulation": 0.1},
                         uncertainty_mm=self.uncertainty)


class Rig:
    def __init__(self, settings=None, **pipe_kw):
        self.settings = settings or fast_settings()
        self.model = RobotModel.ready(HOME, max_accel_mm_s2=20000.0)
        self.controller = FakeController(self.model)
        self.camera = StillCamera()
        self.pipeline = TruthPipeline(self.model, **pipe_kw)
        self.service = Service(self.settings, self.controller, self.camera, calib=CALIB,
                               pipeline=self.pipeline, notifier=Notifier(self.env()))

    def env(self):
        return {}

    async def __aenter__(self):
        await self.service.start()
        return self

    async def __aexit__(self, *exc):
        await self.service.shutdown("test end")

    async def conn(self):
        return await asyncio.wait_for(asyncio.open_connection(*self.service.plc.address), T)


async def ask(conn, line: str):
    r, w = conn
    w.write(line.encode() + b"\r\n")
    await w.drain()
    return await read(conn)


async def read(conn, timeout=T):
    raw = await asyncio.wait_for(conn[0].readline(), timeout)
    return parse_reply(raw.decode())


def xyz(field: str) -> np.ndarray:
    return np.array([float(v) for v in field.split(",")])


async def wait_until(pred, timeout=T):
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while not pred():
        assert loop.time() < end, "condition not reached"
        await asyncio.sleep(0.005)


async def test_guide_moves_to_the_swp_and_replies_with_the_coordinates():
    async with Rig() as rig:
        c = await rig.conn()
        rep = await ask(c, "GUIDE")
        assert rep.ok and rep.command == "GUIDE", rep.line()
        assert np.allclose(xyz(rep.get("swp")), SWP, atol=1e-3)
        assert np.linalg.norm(rig.model.pose().xyz - SWP) <= rig.settings.motion.arrival_tolerance_mm
        assert float(rep.get("err")) <= rig.settings.motion.arrival_tolerance_mm
        # the capture pose handed to the pipeline is the robot's pose at capture time
        given, true_then = rig.pipeline.capture_poses[0]
        assert np.allclose(given.xyz, HOME.xyz) and np.allclose(true_then.xyz, HOME.xyz)
        status = await ask(c, "STATUS")
        assert status.get("state") == "idle" and status.get("last").endswith(":GUIDE:OK")
        assert status.get("link") == "fake" and status.get("robot") == "ready"


async def test_detect_returns_both_ends_without_moving_and_watch_sees_the_ewp():
    async with Rig() as rig:
        c = await rig.conn()
        assert (await ask(c, "WATCH")).code == "NODATA"
        rep = await ask(c, "DETECT")
        assert rep.ok and np.allclose(xyz(rep.get("swp")), SWP) and np.allclose(xyz(rep.get("ewp")), EWP)
        assert float(rep.get("conf")) == pytest.approx(0.95)
        assert rig.model.moves_accepted == 0
        rig.model.move_linear(Pose(*EWP, 180.0, 0.0, 0.0), 400.0)    # the robot "welds" to the end
        rep = await ask(c, "WATCH 5")
        assert rep.ok and rep.command == "WATCH", rep.line()
        assert float(rep.get("dist")) <= rig.settings.motion.ewp_tolerance_mm


async def test_leave_retracts_along_the_approach_direction():
    async with Rig() as rig:
        c = await rig.conn()
        assert (await ask(c, "GUIDE")).ok
        rep = await ask(c, "LEAVE 60")
        assert rep.ok, rep.line()
        # torch pointing down: the approach came from above, leaving goes straight up
        assert np.allclose(rig.model.pose().xyz, SWP + [0, 0, 60.0], atol=0.1)


async def test_abort_during_the_fast_move_holds_and_reset_recovers():
    slow = fast_settings()
    slow = replace(slow, motion__fast_speed_mm_s=30.0, motion__slow_speed_mm_s=10.0)
    async with Rig(slow) as rig:
        c1, c2 = await rig.conn(), await rig.conn()
        c1[1].write(b"GUIDE\r\n")
        await wait_until(lambda: np.linalg.norm(rig.model.pose().xyz - HOME.xyz) > 3.0)
        assert (await ask(c2, "DETECT")).code == "BUSY"
        assert (await ask(c2, "RESET")).code == "BUSY"
        ab = await ask(c2, "ABORT")
        assert ab.ok and ab.get("held") == "1" and ab.get("cmd") == "GUIDE"
        g = await read(c1)
        assert g.code == "ABORTED" and "robot held" in g.message
        assert rig.model.status().hold_command
        assert rig.model.wait_until_still(5.0)
        stopped = rig.model.pose().xyz
        assert np.linalg.norm(stopped - SWP) > 100.0            # nowhere near the target
        assert (await ask(c2, "GUIDE")).code == "HELD"        # held until RESET
        assert np.allclose(rig.model.pose().xyz, stopped)
        assert (await ask(c2, "RESET")).ok
        assert not rig.model.status().held


async def test_doubtful_or_missing_detection_never_moves():
    no_recapture = fast_settings(motion__recapture_attempts=0)
    async with Rig(no_recapture, ray_gap=3.0) as rig:
        c = await rig.conn()
        rep = await ask(c, "GUIDE")
        assert rep.code == "DOUBT" and "not moving" in rep.message and "3.0 mm" in rep.message
        assert rig.model.moves_accepted == 0
    async with Rig(no_recapture, confidence=0.3) as rig:
        rep = await ask(await rig.conn(), "GUIDE")
        assert rep.code == "DOUBT" and "confidence" in rep.message
        assert rig.model.moves_accepted == 0
    async with Rig(no_recapture, not_found=True) as rig:
        rep = await ask(await rig.conn(), "GUIDE")
        assert rep.code == "NOTFOUND" and rig.model.moves_accepted == 0
    # a sure-looking 2D result whose 3D uncertainty is too large, or unknown, is not moved on
    async with Rig(no_recapture, uncertainty=2.5) as rig:
        rep = await ask(await rig.conn(), "GUIDE")
        assert rep.code == "DOUBT" and "3D uncertainty 2.50 mm" in rep.message and "max_uncertainty_mm" in rep.message
        assert rig.model.moves_accepted == 0
    async with Rig(no_recapture, uncertainty=float("nan")) as rig:
        rep = await ask(await rig.conn(), "GUIDE")
        assert rep.code == "DOUBT" and "no 3D uncertainty" in rep.message
        assert rig.model.moves_accepted == 0


class FailingFirstPipeline(TruthPipeline):
    """Finds nothing in the first ``failures`` captures (an occluded SWP), then the truth."""

    def __init__(self, model, failures):
        super().__init__(model)
        self.failures = failures

    def run(self, left, right, capture_pose):
        if len(self.capture_poses) < self.failures:
            self.capture_poses.append((capture_pose, self.model.pose()))
            raise PlcError("NOTFOUND", "no SWP in the left image: occluded")
        return super().run(left, right, capture_pose)


async def test_guide_recaptures_from_other_poses_and_moves_only_on_a_confirmed_result():
    rig = Rig()
    rig.pipeline = rig.service.pipeline = FailingFirstPipeline(rig.model, failures=2)
    async with rig:
        rep = await ask(await rig.conn(), "GUIDE")
        # poses 0 (origin) and 1 fail, 2 is sure, 3 is sure and confirms it
        assert rep.ok and rep.get("recaptures") == "3"
        poses = [p for p, _ in rig.pipeline.capture_poses]
        m = rig.settings.motion
        pivot = (0.0, 0.0, 660.0)  # unused by the first three (shifts)
        planned = motion.recapture_poses(HOME, CALIB.tool_from_camera, pivot, m.recapture_shift_mm,
                                         m.recapture_orbit_deg)
        for pose, (_, want) in zip(poses[1:], planned, strict=False):
            assert np.allclose(pose.xyz, want.xyz, atol=0.01)
            assert motion.rotation_deg(pose, HOME) < 1e-3
        # 3 re-capture moves, back to the first pose, then the two-speed approach onto the SWP,
        # with the orientation the robot had when GUIDE came.
        assert rig.model.moves_accepted == 6
        end = rig.model.pose()
        assert np.linalg.norm(end.xyz - SWP) < 0.05 and motion.rotation_deg(end, HOME) < 1e-3


def test_recapture_poses_shift_sideways_and_orbit_about_the_working_point():
    pivot = np.array([0.0, 0.0, 660.0])
    planned = motion.recapture_poses(HOME, CALIB.tool_from_camera, pivot, 60.0, 20.0)
    assert len(planned) == 10
    T0 = HOME.matrix() @ CALIB.tool_from_camera
    for label, pose in planned:
        T = pose.matrix() @ CALIB.tool_from_camera
        move_cam = np.linalg.inv(T0)[:3, :3] @ (T[:3, 3] - T0[:3, 3])   # camera motion, camera frame
        if label.startswith("shift"):
            assert motion.rotation_deg(pose, HOME) < 1e-6
            assert abs(move_cam[2]) < 1e-6                       # same distance to the workpiece
            assert np.linalg.norm(move_cam) == pytest.approx(120.0 if "120" in label else 60.0)
        else:
            assert motion.rotation_deg(pose, HOME) == pytest.approx(20.0, abs=1e-6)
            # the working point stays where it was in front of the left camera
            p_base = T0[:3, :3] @ pivot + T0[:3, 3]
            p_cam = np.linalg.inv(T)[:3, :3] @ p_base + np.linalg.inv(T)[:3, 3]
            assert np.allclose(p_cam, pivot, atol=1e-6)


class DisagreeingPipeline(TruthPipeline):
    """Nothing at the first pose, then sure results that wander 2 mm from pose to pose."""

    def run(self, left, right, capture_pose):
        n = len(self.capture_poses)
        if n == 0:
            self.capture_poses.append((capture_pose, self.model.pose()))
            raise PlcError("NOTFOUND", "no SWP in the left image: reflection")
        det = super().run(left, right, capture_pose)
        det.swp_base = det.swp_base + np.array([2.0 * n, 0.0, 0.0])
        return det


@pytest.mark.slow
async def test_guide_refuses_when_recaptured_results_disagree():
    rig = Rig()
    rig.pipeline = rig.service.pipeline = DisagreeingPipeline(rig.model)
    async with rig:
        rep = await ask(await rig.conn(), "GUIDE")
        assert rep.code == "DOUBT" and "mm apart" in rep.message
        # every re-capture pose, then back to where GUIDE started; never towards the part
        assert rig.model.moves_accepted == rig.settings.motion.recapture_attempts + 1
        assert np.linalg.norm(rig.model.pose().xyz - HOME.xyz) < 0.01


@pytest.mark.slow
async def test_guide_refuses_after_every_recapture_pose_failed():
    rig = Rig()
    rig.pipeline = rig.service.pipeline = FailingFirstPipeline(rig.model, failures=99)
    async with rig:
        rep = await ask(await rig.conn(), "GUIDE")
        assert rep.code == "NOTFOUND" and "occluded" in rep.message and "from 11 capture poses" in rep.message
        assert rig.model.moves_accepted == rig.settings.motion.recapture_attempts + 1
        assert np.linalg.norm(rig.model.pose().xyz - HOME.xyz) < 0.01


async def test_camera_loss_fails_the_job_with_a_clear_error():
    async with Rig() as rig:
        rig.camera.fail = True
        c = await rig.conn()
        rep = await ask(c, "GUIDE")
        assert rep.code == "CAMERA" and "/dev/video0 stopped delivering frames" in rep.message
        assert rig.model.moves_accepted == 0
        rig.camera.fail = False
        assert (await ask(c, "DETECT")).ok     # the daemon goes on


async def test_alarm_during_guide_fails_with_the_alarm_text():
    s = replace(fast_settings(), motion__fast_speed_mm_s=100.0, motion__slow_speed_mm_s=50.0)
    async with Rig(s) as rig:
        c = await rig.conn()
        c[1].write(b"GUIDE\r\n")
        await wait_until(lambda: rig.model.is_moving)
        rig.model.inject_alarm(4100, "OVERRUN (ROBOT)")
        rep = await read(c)
        assert rep.code == "ALARM" and "4100 OVERRUN (ROBOT)" in rep.message
        assert (await ask(c, "STATUS")).get("robot") == "alarm"


@pytest.mark.slow
async def test_garbage_and_connection_floods_while_a_job_completes():
    s = replace(fast_settings(), motion__fast_speed_mm_s=100.0, motion__slow_speed_mm_s=30.0,
                plc__max_clients=4, plc__max_line=64)
    async with Rig(s) as rig:
        job = await rig.conn()
        job[1].write(b"GUIDE\r\n")
        await wait_until(lambda: rig.model.is_moving)
        other = await rig.conn()
        for line in ["HELLO", "GUIDE now", "\x7f\x01", "X" * 500, "WATCH -1"]:
            rep = await ask(other, line)
            assert not rep.ok
        flood = []
        for _ in range(20):
            flood.append(await rig.conn())
        plc = rig.service.plc
        await wait_until(lambda: plc.connections + plc.refused + plc.reserved == 2 + 20)
        answers = [await ask(c, "PING") for c in flood]   # refused ones already hold ERR FULL
        refused = sum(a.code == "FULL" for a in answers)
        served = sum(a.ok for a in answers)
        # 4 slots: the job's, "other" and 2 of the flood; one more on the reserved ABORT slot
        assert (refused, served) == (17, 3)
        rep = await read(job)
        assert rep.ok and rep.command == "GUIDE", rep.line()
        assert np.linalg.norm(rig.model.pose().xyz - SWP) <= 0.1
        for _, w in flood:
            w.close()


async def test_shutdown_mid_move_holds_the_robot_and_answers_shutdown():
    s = replace(fast_settings(), motion__fast_speed_mm_s=30.0, motion__slow_speed_mm_s=10.0)
    rig = Rig(s)
    await rig.service.start()
    c = await rig.conn()
    c[1].write(b"GUIDE\r\n")
    await wait_until(lambda: np.linalg.norm(rig.model.pose().xyz - HOME.xyz) > 3.0)
    await asyncio.wait_for(rig.service.shutdown("SIGTERM"), T)
    rep = await read(c)
    assert rep.code == "SHUTDOWN" and "robot held" in rep.message
    assert rig.model.status().hold_command
    assert rig.service.state == "stopped"


async def test_ready_status_and_watchdog_on_a_notify_socket(tmp_path):
    path = str(tmp_path / "notify")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.setblocking(False)
    try:
        class NotifyRig(Rig):
            def env(self):
                return {"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "200000", "WATCHDOG_PID": str(os.getpid())}

        async with NotifyRig() as rig:
            await wait_until(lambda: rig.service.watchdog_pings >= 2)
        msgs = []
        while True:
            try:
                msgs.append(sock.recv(4096).decode())
            except BlockingIOError:
                break
        ready = [m for m in msgs if "READY=1" in m]
        assert len(ready) == 1 and "STATUS=idle; PLC 127.0.0.1:" in ready[0]
        assert msgs.index(ready[0]) > 0 and msgs[0].startswith("STATUS=starting")
        assert sum(m == "WATCHDOG=1" for m in msgs) >= 2
        assert msgs.index(ready[0]) < msgs.index("WATCHDOG=1")
        assert any(m.startswith("STOPPING=1") for m in msgs)
    finally:
        sock.close()


async def test_start_up_failures_are_one_line_start_up_errors():
    from swpd.robot.base import LinkDown
    from swpd.assembly import StartupError

    class DeadLink(FakeController):
        async def connect(self):
            raise LinkDown("HSES 127.0.0.1:10040: no reply (is the controller on?)")

    rig = Rig()
    rig.service.controller = DeadLink(rig.model)
    with pytest.raises(StartupError, match=r"^controller \(fake\): HSES 127.0.0.1:10040: no reply"):
        await rig.service.start()

    class NoCamera(StillCamera):
        async def open(self):
            raise CameraError("left camera /dev/video0: cannot open (device missing or busy)")

    rig = Rig()
    rig.service.camera = NoCamera()
    with pytest.raises(StartupError, match=r"^cameras: left camera /dev/video0: cannot open"):
        await rig.service.start()
    assert not rig.service.plc.is_serving()


async def test_a_job_goes_on_when_its_plc_disconnects():
    async with Rig() as rig:
        c = await rig.conn()
        c[1].write(b"GUIDE\r\n")
        await wait_until(lambda: rig.model.is_moving)
        c[1].close()
        await wait_until(lambda: rig.service.job is None)
        assert np.linalg.norm(rig.model.pose().xyz - SWP) <= rig.settings.motion.arrival_tolerance_mm
        status = await ask(await rig.conn(), "STATUS")
        assert status.get("last").endswith(":GUIDE:OK")
