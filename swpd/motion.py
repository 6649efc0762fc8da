"""Guided motion: the paper's two-speed approach to the SWP, the end-position watch, leaving.

Section 5.2 of the paper: the robot "moves in a high speed when the torch is far away from
work-piece, and moves in a lower speed when the torch is close to the SWP", with
incremental moves; the end welding position (EWP) is found before welding, stored, and
"when the value of position read from robot controller in real time equals to the stored
data" the robot has arrived there; finally the robot is guided to leave the workpiece.

Geometry: the approach direction is the torch axis, the tool z axis, which points out of the
torch towards the workpiece. The approach point lies ``standoff`` behind the SWP along it,
``approach = SWP - standoff * tool_z``; a fast straight move goes there, a slow one onto
the SWP. Moves are translations only: the torch keeps the orientation it had at capture -
unless :func:`guide` is given ``orient`` (``seam.orient_torch``): then the fast move is one
absolute move to the approach point in the target's orientation, and the slow one runs
along the new torch axis.

Safety rules, all enforced here (every caller gets them):

- refuse before any move when a target is outside ``motion.envelope``;
- arrival is confirmed by position reads (within ``arrival_tolerance_mm``), never assumed;
- an alarm during motion holds the robot and fails with the alarm's text;
- every move goes through the move transactions (``swpd.robot.transaction``), the one place
  that applies the motion-fault rule of protocols/motion-faults.md: a move whose outcome is
  unknown is never re-sent on any link while a copy could still arrive; it is resolved by
  watching the robot, and when it did not run the robot is held on every link that answers
  before the job fails;
- cancellation (ABORT, SIGTERM, SIGHUP) and every failure during motion hold the robot on
  every link, and each failure says whether the hold was confirmed.

Doubt checks on the detection (confidence, ray gap, epipolar distance) are made by
:func:`check_detection`, which the daemon calls before :func:`guide`.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .errors import CodedError
from .geometry import Pose
from .log import get_logger
from .robot.base import (
    Controller,
    ControllerError,
    ControllerRefused,
)
from .robot.transaction import HoldReport, MoveLost, MoveWindowOpen, hold_everywhere, transactions_for

log = get_logger("swpd.motion")

#: Consecutive failed position/status reads during a move before giving up (each read is
#: already retried by the backend).
MAX_READ_FAILURES = 3
#: Reads without the running bit (and not at the target) that mean the robot stopped short...
STOPPED_READS = 5
#: ...counted only after this long: a real controller may take a few interpolation cycles
#: after accepting a move before its running bit rises.
START_GRACE_S = 0.3


class MotionError(CodedError):
    """A guided motion that could not be done; ``code`` is the PLC error code."""


# ---------------------------------------------------------------------------------------
# Pure geometry and checks


def tool_z(pose: Pose) -> np.ndarray:
    """The torch axis (tool z, pointing at the workpiece) of a TCP pose, base frame, unit."""
    z = pose.rotation[:, 2]
    return z / np.linalg.norm(z)


@dataclass(frozen=True)
class ApproachPlan:
    target: Pose          # the SWP, with the torch orientation kept from capture
    approach: Pose        # the approach point, standoff behind the SWP along the torch axis
    direction: np.ndarray  # unit approach direction (tool z)
    standoff_mm: float


def plan_approach(target: Pose, standoff_mm: float) -> ApproachPlan:
    d = tool_z(target)
    return ApproachPlan(target, target.translated(-standoff_mm * d), d, float(standoff_mm))


def outside_envelope(point, envelope) -> str | None:
    """A refusal reason when ``point`` (x, y, z mm) is outside the envelope box, else None."""
    p = np.asarray(point, dtype=float).reshape(3)
    if not np.all(np.isfinite(p)):
        return "target has a non-finite coordinate"
    for axis, v, lo, hi in zip("XYZ", p, envelope.min, envelope.max):
        if not lo <= v <= hi:
            return f"{axis} = {v:.1f} mm outside the envelope [{lo:g}, {hi:g}]"
    return None


def check_detection(
    confidence: float,
    ray_gap_mm: float,
    epipolar_px: float,
    motion_settings,
    stereo_settings,
) -> str | None:
    """Why a detection is too doubtful to move on, or None (the paper guides only on a sure SWP)."""
    if not np.isfinite(confidence) or confidence < motion_settings.min_confidence:
        return f"confidence {confidence:.2f} below motion.min_confidence {motion_settings.min_confidence:g}"
    if not np.isfinite(ray_gap_mm) or ray_gap_mm > stereo_settings.max_ray_gap_mm:
        return f"ray gap {ray_gap_mm:.2f} mm above stereo.max_ray_gap_mm {stereo_settings.max_ray_gap_mm:g}"
    if not np.isfinite(epipolar_px) or epipolar_px > stereo_settings.max_epipolar_px:
        return (f"epipolar distance {epipolar_px:.2f} px above stereo.max_epipolar_px "
                f"{stereo_settings.max_epipolar_px:g}")
    return None


#: An absolute move must end within this angle of the commanded orientation.
ORIENTATION_TOLERANCE_DEG = 0.05


def rotation_deg(a: Pose, b: Pose) -> float:
    """The angle of the rotation between two poses' orientations, deg."""
    c = (np.trace(a.rotation.T @ b.rotation) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def recapture_poses(origin: Pose, tool_from_camera: np.ndarray, pivot_cam: np.ndarray,
                    shift_mm: float, orbit_deg: float) -> list[tuple[str, Pose]]:
    """The other capture poses GUIDE tries when the first capture failed (pure geometry).

    Two kinds, for the paper's two failure modes (section 5.2): an occluder (torch, wire
    feeder) is rigidly mounted with the cameras, so a *sideways shift* of the cameras (same
    orientation and height) moves the workpiece in the image from behind it; a reflection
    depends on the viewing direction, so an *orbit* about ``pivot_cam`` (the point in
    front of the left camera where the optical axes cross, where the PLC puts the SWP)
    changes the view of it by ``orbit_deg`` and keeps it near the image centre. Axes are
    the left camera's image axes x (right) and y (down). Order: shifts by ``shift_mm``
    along +x, -x, +y, -y; orbits about the image y then x axis, +/-; shifts by twice
    ``shift_mm`` along +x, -x.
    """
    T_bc = origin.matrix() @ tool_from_camera
    R_bc = T_bc[:3, :3]
    camera_from_tool = np.linalg.inv(tool_from_camera)
    pivot = T_bc[:3, :3] @ np.asarray(pivot_cam, float) + T_bc[:3, 3]
    poses: list[tuple[str, Pose]] = []

    def shifted(axis: int, amount: float) -> Pose:
        return origin.translated(amount * R_bc[:, axis])

    def orbited(axis: int, deg: float) -> Pose:
        import cv2  # Rodrigues: axis-angle -> rotation matrix

        R, _ = cv2.Rodrigues(R_bc[:, axis] * np.radians(deg))
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = pivot - R @ pivot
        return Pose.from_matrix(T @ T_bc @ camera_from_tool)

    for axis, name in ((0, "x"), (1, "y")):
        for sign in (1, -1):
            poses.append((f"shift {'+' if sign > 0 else '-'}{shift_mm:g} mm along image {name}",
                          shifted(axis, sign * shift_mm)))
    for axis, name in ((1, "y"), (0, "x")):
        for sign in (1, -1):
            poses.append((f"orbit {'+' if sign > 0 else '-'}{orbit_deg:g} deg about image {name}",
                          orbited(axis, sign * orbit_deg)))
    for sign in (1, -1):
        poses.append((f"shift {'+' if sign > 0 else '-'}{2 * shift_mm:g} mm along image x",
                      shifted(0, 2 * sign * shift_mm)))
    return poses


def _distance(a: Pose, b) -> float:
    bx = b.xyz if isinstance(b, Pose) else np.asarray(b, dtype=float)
    return float(np.linalg.norm(a.xyz - bx))


# ---------------------------------------------------------------------------------------
# Controller helpers


async def hold_robot(controller: Controller, why: str, timeout_s: float = 2.0) -> HoldReport:
    """Hold the robot on every link; never raises (it is what every failure path calls)."""
    return await hold_everywhere(controller, why, timeout_s)


async def alarm_text(controller: Controller) -> str:
    try:
        alarms = await controller.read_alarms()
    except ControllerError as exc:
        return f"alarm (alarm list unreadable: {exc})"
    if not alarms:
        return "alarm or error on the controller"
    return "; ".join(f"alarm {a.code}" + (f" {a.text}" if a.text else "") for a in alarms)


async def ensure_can_move(controller: Controller) -> None:
    """Refuse (HELD / ALARM) before any move when the robot cannot move."""
    try:
        st = await controller.read_status()
    except ControllerError as exc:
        raise MotionError("ROBOT", f"cannot read the robot status: {exc}") from None
    if st.alarm or st.error:
        raise MotionError("HELD", f"robot in {await alarm_text(controller)}; send RESET")
    if st.held:
        src = [n for n, on in (("command", st.hold_command), ("pendant", st.hold_pendant),
                               ("external", st.hold_external)) if on]
        raise MotionError("HELD", f"robot held ({', '.join(src)}); send RESET")
    if not st.servo_on:
        raise MotionError("HELD", "servo is off; send RESET")
    if st.running:
        raise MotionError("BUSY", "the robot is already moving")


@dataclass
class MoveReport:
    target: Pose
    reached: Pose
    error_mm: float
    duration_s: float
    resolved_unknown: bool = False


@dataclass
class GuideResult:
    plan: ApproachPlan
    fast: MoveReport
    slow: MoveReport
    timings_s: dict = field(default_factory=dict)

    @property
    def reached(self) -> Pose:
        return self.slow.reached

    @property
    def error_mm(self) -> float:
        return self.slow.error_mm


class _Mover:
    """One straight translation to a target, watched to arrival (see the module rules)."""

    def __init__(self, controller: Controller, settings, poll_s: float, clock: Callable[[], float]):
        self.c = controller
        self.s = settings
        self.poll_s = poll_s
        self.clock = clock

    async def _read(self) -> tuple[Pose, object]:
        failures = 0
        while True:
            try:
                return await self.c.read_position(), await self.c.read_status()
            except ControllerError as exc:
                failures += 1
                if failures >= MAX_READ_FAILURES:
                    report = await hold_robot(self.c, "lost the robot position")
                    raise MotionError("ROBOT", f"lost the robot position during the move: {exc}; "
                                      f"{report.text()}") from None
                await asyncio.sleep(self.poll_s)

    async def move(self, target: Pose, speed_mm_s: float, label: str, absolute: bool = False) -> MoveReport:
        """Translate to ``target`` by an incremental move (orientation kept), or with
        ``absolute`` go to the whole pose (position and orientation) by an absolute move."""
        if not 0 < speed_mm_s <= self.s.max_speed_mm_s:
            raise MotionError("ROBOT", f"{label}: speed {speed_mm_s} mm/s above motion.max_speed_mm_s")
        t0 = self.clock()
        start, status = await self._read()
        d = target.xyz - start.xyz
        # Translation only: the orientation stays, so the rotation part of the increment is
        # exactly zero (a difference of reported angles could wrap by 360 deg).
        delta = Pose(float(d[0]), float(d[1]), float(d[2]), 0.0, 0.0, 0.0)
        turn = rotation_deg(start, target) if absolute else 0.0
        log.info("move", phase=label, speed_mm_s=speed_mm_s, distance_mm=round(float(np.linalg.norm(d)), 3),
                 target=[round(v, 3) for v in target.xyz.tolist()], absolute=absolute, turn_deg=round(turn, 3))
        resolved = False
        if np.linalg.norm(d) > self.s.arrival_tolerance_mm / 2 or turn > ORIENTATION_TOLERANCE_DEG:
            resolved = await self._send(target, delta, speed_mm_s, label, absolute, start, status)
        reached = await self._wait_arrival(target, label, t0)
        if absolute and rotation_deg(reached, target) > ORIENTATION_TOLERANCE_DEG:
            report = await hold_robot(self.c, f"{label}: wrong orientation")
            raise MotionError("ROBOT", f"{label}: arrived {rotation_deg(reached, target):.2f} deg off the "
                              f"commanded orientation; {report.text()}")
        return MoveReport(target, reached, _distance(reached, target), self.clock() - t0, resolved)

    async def _send(self, target: Pose, delta: Pose, speed_mm_s: float, label: str, absolute: bool,
                    start: Pose, status) -> bool:
        """Send the move as one transaction; True when its lost reply was resolved by watching."""
        if absolute:
            send = lambda: self.c.move_absolute(target, speed_mm_s)  # noqa: E731
        else:
            send = lambda: self.c.move_increment(delta, speed_mm_s)  # noqa: E731
        try:
            outcome = await transactions_for(self.c).send(label, send, start, status,
                                                          self.s.arrival_tolerance_mm)
            return outcome.resolved
        except MoveLost as exc:
            raise MotionError("ROBOT", f"{label}: {exc}") from None
        except MoveWindowOpen as exc:
            raise MotionError("HELD", f"{label} refused: {exc}") from None
        except ControllerRefused as exc:
            await self._refused(label, exc)
        except ControllerError as exc:
            raise MotionError("ROBOT", f"{label}: {exc}") from None
        return False

    async def _refused(self, label: str, exc: ControllerRefused) -> None:
        """A refused move: an alarm holds the robot and says so; else a plain refusal."""
        st = None
        try:
            st = await self.c.read_status()
        except ControllerError:
            pass
        if st is not None and (st.alarm or st.error):
            text = await alarm_text(self.c)
            report = await hold_robot(self.c, f"{label}: {text}")
            raise MotionError("ALARM", f"{label} refused: {text}; {report.text()}") from None
        raise MotionError("ROBOT", f"{label} refused by the controller: {exc}") from None

    async def _wait_arrival(self, target: Pose, label: str, t0: float) -> Pose:
        tol = self.s.arrival_tolerance_mm
        t_sent = self.clock()
        still = 0
        while True:
            pos, st = await self._read()
            dist = _distance(pos, target)
            if st.alarm or st.error:
                text = await alarm_text(self.c)
                report = await hold_robot(self.c, f"{label}: {text}")
                raise MotionError("ALARM", f"{label}: {text}; {report.text()} at "
                                  f"{pos.x:.1f},{pos.y:.1f},{pos.z:.1f}")
            if not st.running:
                if dist <= tol:
                    return pos
                if self.clock() - t_sent >= START_GRACE_S:
                    still += 1
                if st.held:
                    raise MotionError("HELD", f"{label}: robot held {dist:.1f} mm before the target")
                if not st.servo_on:
                    raise MotionError("HELD", f"{label}: servo went off {dist:.1f} mm before the target")
                if still >= STOPPED_READS:
                    report = await hold_robot(self.c, f"{label}: stopped short")
                    raise MotionError("ROBOT", f"{label}: robot stopped {dist:.2f} mm from the target; "
                                      f"{report.text()}")
            else:
                still = 0
            if self.clock() - t0 > self.s.move_timeout_s:
                report = await hold_robot(self.c, f"{label}: timeout")
                raise MotionError("TIMEOUT", f"{label}: not at the target after {self.s.move_timeout_s:g} s "
                                  f"({dist:.1f} mm away); {report.text()}")
            await asyncio.sleep(self.poll_s)


async def _guarded(controller: Controller, label: str, coro):
    """Run a motion coroutine; cancellation and unexpected failures hold the robot."""
    try:
        return await coro
    except asyncio.CancelledError:
        # ABORT or SIGTERM: the robot must not go on moving on its own.
        await asyncio.shield(hold_robot(controller, f"{label} cancelled"))
        raise
    except MotionError:
        raise
    except ControllerError as exc:
        report = await hold_robot(controller, f"{label}: {exc}")
        raise MotionError("ROBOT", f"{label}: {exc}; {report.text()}") from None
    except Exception as exc:  # noqa: BLE001 - a bug during motion must still stop the robot
        log.exception("unexpected failure during motion", phase=label)
        report = await hold_robot(controller, f"{label}: {type(exc).__name__}")
        raise MotionError("INTERNAL", f"{label}: {type(exc).__name__}: {exc}; {report.text()}") from None


async def guide(
    controller: Controller,
    target: Pose,
    settings,
    *,
    poll_s: float = 0.01,
    clock: Callable[[], float] = time.monotonic,
    on_phase: Callable[[str], None] | None = None,
    orient: bool = False,
) -> GuideResult:
    """Move the torch onto ``target`` (the SWP): fast to the approach point, slow onto it.

    ``settings`` is ``Settings.motion``. Raises :class:`MotionError` (robot held whenever
    it may have been moving) and re-raises cancellation after holding the robot. With
    ``orient`` the fast move is an absolute one to the approach point *in the target's
    orientation* (the approach point is on the target's torch axis), so the slow move runs
    along the new torch axis and ends in the target pose; without it both moves translate.
    """
    plan = plan_approach(target, settings.approach_standoff_mm)
    for name, p in (("SWP", plan.target), ("approach point", plan.approach)):
        why = outside_envelope(p.xyz, settings.envelope)
        if why:
            raise MotionError("ENVELOPE", f"{name} refused: {why}")
    await ensure_can_move(controller)
    mover = _Mover(controller, settings, poll_s, clock)

    async def run() -> GuideResult:
        if on_phase:
            on_phase("fast")
        fast = await mover.move(plan.approach, settings.fast_speed_mm_s, "fast approach", absolute=orient)
        if on_phase:
            on_phase("slow")
        slow = await mover.move(plan.target, settings.slow_speed_mm_s, "slow approach")
        return GuideResult(plan, fast, slow, {"fast": fast.duration_s, "slow": slow.duration_s})

    result = await _guarded(controller, "guide", run())
    log.info("at SWP", error_mm=round(result.error_mm, 4),
             fast_s=round(result.fast.duration_s, 3), slow_s=round(result.slow.duration_s, 3))
    return result


async def move_to(
    controller: Controller,
    target: Pose,
    settings,
    speed_mm_s: float,
    label: str,
    *,
    absolute: bool = False,
    poll_s: float = 0.01,
    clock: Callable[[], float] = time.monotonic,
) -> MoveReport:
    """One straight move of the TCP to ``target`` with every rule of this module (envelope,
    arrival by position reads, alarms hold, a lost reply never re-sent): a translation by
    an incremental move, or with ``absolute`` the whole pose by an absolute move."""
    why = outside_envelope(target.xyz, settings.envelope)
    if why:
        raise MotionError("ENVELOPE", f"{label} refused: {why}")
    await ensure_can_move(controller)
    mover = _Mover(controller, settings, poll_s, clock)
    return await _guarded(controller, label, mover.move(target, speed_mm_s, label, absolute=absolute))


async def leave(
    controller: Controller,
    settings,
    *,
    direction: np.ndarray | None = None,
    distance_mm: float | None = None,
    poll_s: float = 0.01,
    clock: Callable[[], float] = time.monotonic,
) -> tuple[Pose, Pose]:
    """Retract from the workpiece along the approach direction (default: the torch axis now).

    Slow for the first standoff (the torch is close to the part), fast for the rest, the
    approach mirrored. Returns (start, reached)."""
    distance = float(distance_mm if distance_mm is not None else settings.leave_distance_mm)
    await ensure_can_move(controller)
    try:
        start = await controller.read_position()
    except ControllerError as exc:
        raise MotionError("ROBOT", f"cannot read the robot position: {exc}") from None
    d = tool_z(start) if direction is None else np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    end = start.translated(-distance * d)
    why = outside_envelope(end.xyz, settings.envelope)
    if why:
        raise MotionError("ENVELOPE", f"retract point refused: {why}")
    slow_part = min(settings.approach_standoff_mm, distance)
    mid = start.translated(-slow_part * d)
    mover = _Mover(controller, settings, poll_s, clock)

    async def run() -> Pose:
        reached = (await mover.move(mid, settings.slow_speed_mm_s, "leave slow")).reached
        if distance > slow_part:
            reached = (await mover.move(end, settings.fast_speed_mm_s, "leave fast")).reached
        return reached

    reached = await _guarded(controller, "leave", run())
    return start, reached


async def watch_end(
    controller: Controller,
    ewp,
    settings,
    *,
    timeout_s: float,
    poll_s: float = 0.02,
    clock: Callable[[], float] = time.monotonic,
) -> tuple[Pose, float, float]:
    """Follow the robot (welding under its own program) until it is at the stored EWP.

    Polls the position until it is within ``ewp_tolerance_mm`` of ``ewp``. Returns (pose,
    distance, elapsed). The robot is not ours to move here, so nothing is held: an alarm
    fails the watch (ALARM), a timeout fails it (TIMEOUT)."""
    ewp = np.asarray(ewp, dtype=float).reshape(3)
    t0 = clock()
    failures = 0
    closest = float("inf")
    while True:
        try:
            pos = await controller.read_position()
            st = await controller.read_status()
            failures = 0
        except ControllerError as exc:
            failures += 1
            if failures >= MAX_READ_FAILURES:
                raise MotionError("ROBOT", f"watch: lost the robot position: {exc}") from None
            await asyncio.sleep(poll_s)
            continue
        dist = _distance(pos, ewp)
        closest = min(closest, dist)
        if dist <= settings.ewp_tolerance_mm:
            return pos, dist, clock() - t0
        if st.alarm or st.error:
            raise MotionError("ALARM", f"watch: {await alarm_text(controller)} ({dist:.1f} mm from the EWP)")
        if clock() - t0 > timeout_s:
            raise MotionError("TIMEOUT", f"watch: the robot did not reach the EWP in {timeout_s:g} s "
                              f"(closest {closest:.1f} mm, now {dist:.1f} mm)")
        await asyncio.sleep(poll_s)


__all__ = [
    "MotionError",
    "ApproachPlan",
    "GuideResult",
    "MoveReport",
    "tool_z",
    "plan_approach",
    "outside_envelope",
    "check_detection",
    "ensure_can_move",
    "hold_robot",
    "guide",
    "leave",
    "watch_end",
]
