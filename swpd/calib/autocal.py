"""``swpd calibrate auto`` / CALIBRATE: the robot calibrates its own cameras on a fixed board.

The robot starts at a pose from which the left camera sees the whole board (the operator
jogs it there, or ``--start`` names it). Then:

1. a pair at the start pose; the board's place in the cell estimated with the current
   (rough) calibration;
2. poses planned around the board (:mod:`swpd.calib.poses`);
3. at each pose: an absolute move at ``calibration.auto.speed_mm_s`` through
   :func:`swpd.motion.move_to` (envelope, arrival read back, alarms hold the robot), a
   capture between two position reads (a robot that moved is a rejected view), the
   corners found (a view without the board in the left image is rejected, with why);
4. the calibration solved (:mod:`swpd.calib.solve`) and its meaning computed
   (:mod:`swpd.calib.report`);
5. whatever happened, the robot goes back to the start pose — except after an ABORT from
   the PLC, which holds it where it is (ABORT's contract), and after an alarm, which holds
   it too (the way back is then refused and logged). Interrupted on the command line
   (Ctrl-C, SIGTERM), the held move's robot is released once it stands and goes back.

Nothing is written here: the caller saves the result (:func:`swpd.calib.record.save`).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone

import numpy as np

from .. import motion
from ..errors import CodedError
from ..geometry import Pose
from ..log import get_logger
from ..robot.base import ControllerError
from ..stereo import handeye
from ..stereo.calibration import StereoCalibration
from . import poses, retreat
from .board import Board, find_in_pair
from .record import CalibrationRecord
from .report import ImpliedError, handeye_line, implied_error
from .solve import Capture, Solution, SolveError, solve

log = get_logger("swpd.calib")

#: A capture is rejected when the TCP moved more than this between the reads around it.
STILL_MM = 0.5
#: A result worse than this is refused (never installed): rendered boards give ~0.05 px and
#: ~0.05 mm, real cameras well under 0.5 px; more means blur, a bent board or bad poses.
MAX_STEREO_RMS_PX = 0.5
MAX_HANDEYE_RESIDUAL_MM = 1.0


class AutoCalError(CodedError):
    """The automatic calibration could not be made; ``code`` is a PLC error code."""


@dataclass
class AutoCalResult:
    solution: Solution
    record: CalibrationRecord
    implied: ImpliedError
    planned: int
    captured: int
    rejected: list[tuple[str, str]] = field(default_factory=list)
    motion_s: float = 0.0            # time the robot spent moving (the robot's clock)

    @property
    def calib(self) -> StereoCalibration:
        return self.solution.calib

    def report_lines(self) -> list[str]:
        s, i = self.solution, self.implied
        st = s.stereo
        lines = [
            f"poses planned {self.planned}, captured {self.captured}, used {len(s.used)}, "
            f"rejected {len(self.rejected) + len(s.rejected)}; robot moving {self.motion_s:.0f} s",
            f"reprojection RMS: left {st.rms_left_px:.3f} px, right {st.rms_right_px:.3f} px, "
            f"stereo {st.rms_stereo_px:.3f} px; joint fit on the robot poses {s.refined.rms_px:.3f} px",
            "hand-eye methods (board spread RMS): " + ", ".join(
                f"{m.method} {m.residual_mm:.3f} mm/{m.residual_deg:.3f} deg" if not m.error else f"{m.method} failed"
                for m in s.scores) + f"; kept {s.best_method}, refined jointly",
            f"hand-eye residual: {s.residual_mm:.3f} mm, {s.residual_deg:.3f} deg (the fixed board's spread "
            "across views in the base frame)",
            handeye_line(s.calib),
            f"baseline {s.calib.baseline_mm:.2f} mm; fx {s.calib.K1[0, 0]:.2f} / {s.calib.K2[0, 0]:.2f} px",
            f"implied SWP error at the working distance {i.working_distance_mm:.0f} mm: {i.swp_mm:.2f} mm "
            f"(stereo {i.stereo_mm:.2f}, hand-eye {i.handeye_mm:.2f})",
        ]
        lines += [f"rejected {n}: {why}" for n, why in self.rejected + s.rejected]
        return lines


@dataclass
class _Session:
    controller: object
    camera: object
    settings: object
    board: Board
    clock: Callable[[], float]
    poll_s: float
    motion_s: float = 0.0
    rejected: list[tuple[str, str]] = field(default_factory=list)

    @property
    def speed(self) -> float:
        return self.settings.calibration.auto.speed_mm_s

    async def move(self, target: Pose, label: str) -> None:
        rep = await motion.move_to(self.controller, target, self.settings.motion, self.speed, label,
                                   absolute=True, poll_s=self.poll_s, clock=self.clock)
        self.motion_s += rep.duration_s

    async def capture(self, name: str) -> Capture | None:
        """A pair between two position reads, its corners found; None (and why) when poor."""
        try:
            before = await self.controller.read_position()
            frame = await self.camera.grab()
            after = await self.controller.read_position()
        except ControllerError as exc:
            raise AutoCalError("ROBOT", f"cannot read the robot position: {exc}") from None
        moved = float(np.linalg.norm(after.xyz - before.xyz))
        if moved > STILL_MM:
            self.rejected.append((name, f"the robot moved {moved:.2f} mm during the capture"))
            return None
        cap = Capture(name, before, frame.left, frame.right)
        cap.view = await asyncio.to_thread(find_in_pair, self.board, frame.left, frame.right)
        if cap.view.left is None:
            self.rejected.append((name, f"left: {cap.view.why_left}"))
            return None
        return cap


def _board_in_base(calib: StereoCalibration, cap: Capture, board: Board) -> np.ndarray:
    try:
        B, _ = handeye.board_pose_from_corners(calib, cap.view.left, board.corners)
    except handeye.HandEyeError as exc:
        raise AutoCalError("CALIB", f"start pose: {exc}") from None
    return cap.tcp.matrix() @ calib.tool_from_camera @ B


def _limits(settings) -> poses.PlanLimits:
    a = settings.calibration.auto
    return poses.PlanLimits(a.poses, a.max_tilt_deg, a.distance_spread, a.clearance_mm, settings.motion.envelope)


def _check_poses(start: Pose, planned: list[poses.PlannedPose], used: set[str], n: int) -> list[Pose]:
    """The start pose and the most tilted used views, spread over the plan."""
    tilted = sorted((p for i, p in enumerate(planned) if f"pose{i + 1:02d}" in used),
                    key=lambda p: -p.tilt_deg)[: max(0, 3 * (n - 1))]
    step = max(1, len(tilted) // max(1, n - 1))
    return [start] + [p.tcp for p in tilted[::step]][: n - 1]


async def _collect(session: _Session, calib: StereoCalibration, start: Pose) -> tuple[list[Capture], list]:
    first = await session.capture("start")
    if first is None:
        why = session.rejected[-1][1] if session.rejected else "no board"
        raise AutoCalError("CALIB", f"no usable board view at the start pose ({why}): jog the robot so that "
                           "the left camera sees the whole board")
    try:
        planned = poses.plan(start, calib, session.board, _board_in_base(calib, first, session.board),
                             _limits(session.settings))
    except poses.PlanError as exc:
        raise AutoCalError("CALIB", str(exc)) from None
    captures = [first]
    for k, p in enumerate(planned, start=1):
        await session.move(p.tcp, f"calibration pose {k}/{len(planned)}")
        cap = await session.capture(f"pose{k:02d}")
        if cap is not None:
            captures.append(cap)
    return captures, planned


async def run_auto(controller, camera, calib: StereoCalibration, settings, *, start: Pose | None = None,
                   return_on_cancel: bool = True, clock: Callable[[], float] = time.monotonic,
                   poll_s: float = 0.01) -> AutoCalResult:
    """The whole procedure (module docstring). :class:`AutoCalError` or MotionError on failure."""
    board = Board.from_settings(settings.calibration.board)
    try:
        board.check_orderable()
    except ValueError as exc:
        raise AutoCalError("CALIB", str(exc)) from None
    session = _Session(controller, camera, settings, board, clock, poll_s)
    await motion.ensure_can_move(controller)
    if start is not None:
        await session.move(start, "to the calibration start pose")
    try:
        start = await controller.read_position()
    except ControllerError as exc:
        raise AutoCalError("ROBOT", f"cannot read the robot position: {exc}") from None
    log.info("calibration start", start=[round(v, 3) for v in start.as_list()])
    try:
        captures, planned = await _collect(session, calib, start)
    except asyncio.CancelledError:
        if return_on_cancel:
            await asyncio.shield(_back_after_cancel(session, start))
        raise
    except Exception:
        # The first failure is the one to report; a robot held by an alarm stays held.
        session.motion_s += await retreat.back_after_failure(
            controller, start, settings, session.speed, "back to the calibration start pose",
            poll_s=poll_s, clock=clock)
        raise
    await session.move(start, "back to the calibration start pose")
    try:
        solution = await asyncio.to_thread(solve, captures, board, settings.calibration.auto.min_views)
    except SolveError as exc:
        raise AutoCalError("CALIB", str(exc)) from None
    _refuse_poor(solution)
    return _result(solution, start, planned, captures, session)


def _refuse_poor(solution: Solution) -> None:
    rms = solution.stereo.rms_stereo_px
    if rms > MAX_STEREO_RMS_PX or solution.residual_mm > MAX_HANDEYE_RESIDUAL_MM:
        raise AutoCalError("CALIB", f"result too poor to use (stereo RMS {rms:.2f} px, max {MAX_STEREO_RMS_PX:g}; "
                           f"hand-eye residual {solution.residual_mm:.2f} mm, max {MAX_HANDEYE_RESIDUAL_MM:g}): "
                           "not written; check the board (flat, clean, evenly lit) and the focus")


async def _back_after_cancel(session: _Session, start: Pose) -> None:
    session.motion_s += await retreat.go_back(session.controller, start, session.settings, session.speed,
                                              "back to the calibration start pose (interrupted)",
                                              poll_s=session.poll_s, clock=session.clock)


def _result(solution: Solution, start: Pose, planned, captures, session: _Session) -> AutoCalResult:
    used = set(solution.used)
    implied = implied_error(solution.calib, solution.stereo.rms_stereo_px, solution.residual_mm, len(used))
    record = CalibrationRecord(
        calibrated_at=datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        board=session.board, base_from_board=solution.refined.base_from_board,
        poses=[c.tcp for c in captures if c.name in used],
        check_poses=_check_poses(start, planned, used, session.settings.calibration.check.poses),
        residuals={"rms_left_px": solution.stereo.rms_left_px, "rms_right_px": solution.stereo.rms_right_px,
                   "rms_stereo_px": solution.stereo.rms_stereo_px, "bundle_rms_px": solution.refined.rms_px,
                   "handeye_residual_mm": solution.residual_mm, "handeye_residual_deg": solution.residual_deg,
                   "swp_error_mm": implied.swp_mm, "working_distance_mm": implied.working_distance_mm},
        handeye_method=solution.best_method)
    return AutoCalResult(solution, record, implied, len(planned), len(captures), session.rejected,
                         session.motion_s)


__all__ = ["AutoCalError", "AutoCalResult", "run_auto"]
