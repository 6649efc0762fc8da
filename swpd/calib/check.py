"""``swpd calibrate check`` / CHECK: is the calibration still what the cell is?

The automatic calibration stored where the board is in the cell (``base_from_board``) and a
few poses to look at it from (``check_poses``; :mod:`swpd.calib.record`). The check goes to
those poses and compares, corner by corner, where the board *should* be — its stored place
carried into the left camera through the robot's reported pose and the hand-eye — with
where the cameras *find* it — the corners found in both images, triangulated through the
stereo calibration. The mean distance (mm, at the board) over every corner of every view is
the result; above ``calibration.check.limit_mm`` the check fails.

What it catches: a knocked bracket (the hand-eye moved: the whole board seems shifted by
the knock, or, for a turn, by the turn times the distance), a changed lens or refocused
camera (the board's depth and scale change), a moved board (which is indistinguishable and
also needs a recalibration), a robot whose tool definition changed. What it cannot tell
apart: which of those it was.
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
from ..geometry import Pose, apply, invert_transform
from ..robot.base import ControllerError
from ..stereo.calibration import StereoCalibration
from ..stereo.triangulate import triangulate_many
from . import retreat
from .board import Board, find_in_pair
from .record import CalibrationRecord

#: A capture is not used when the TCP moved more than this between the reads around it.
STILL_MM = 0.5
#: The check starts only this close to its first stored pose (the calibration's start
#: pose): the planned poses are clear of the board among themselves, but a straight move
#: from anywhere else in the cell is not known to be.
AT_START_MM = 5.0
AT_START_DEG = 1.0


class CheckError(CodedError):
    """The check could not be made (no data, no board seen); ``code`` is a PLC error code."""


@dataclass(frozen=True)
class CheckView:
    name: str
    tcp: Pose
    mean_mm: float = float("nan")    # mean corner distance, found vs predicted
    max_mm: float = float("nan")
    offset_mm: tuple[float, float, float] = (float("nan"),) * 3  # mean found - predicted, left camera axes
    why: str = ""                     # why the view is not used ("" = used)


@dataclass
class CheckResult:
    views: list[CheckView]
    limit_mm: float
    at: str = field(default_factory=lambda: datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"))

    @property
    def used(self) -> list[CheckView]:
        return [v for v in self.views if not v.why]

    @property
    def error_mm(self) -> float:
        return float(np.mean([v.mean_mm for v in self.used]))

    @property
    def max_mm(self) -> float:
        return float(np.max([v.max_mm for v in self.used]))

    @property
    def passed(self) -> bool:
        return bool(self.used) and self.error_mm <= self.limit_mm

    def summary_lines(self) -> list[str]:
        lines = []
        for v in self.views:
            if v.why:
                lines.append(f"{v.name}: not used ({v.why})")
            else:
                o = v.offset_mm
                lines.append(f"{v.name}: mean {v.mean_mm:.3f} mm, max {v.max_mm:.3f} mm; board offset in the "
                             f"left camera [{o[0]:+.2f}, {o[1]:+.2f}, {o[2]:+.2f}] mm")
        verdict = "PASS" if self.passed else "FAIL"
        lines.append(f"{verdict}: corners found vs predicted {self.error_mm:.3f} mm at the board "
                     f"(mean over {len(self.used)} views; max {self.max_mm:.3f} mm); limit {self.limit_mm:g} mm")
        return lines


def check_view(calib: StereoCalibration, board: Board, base_from_board: np.ndarray, name: str, tcp: Pose,
               left: np.ndarray, right: np.ndarray) -> CheckView:
    """Compare one pair with the prediction (the module docstring); pure."""
    view = find_in_pair(board, left, right)
    if not view.pair:
        return CheckView(name, tcp, why=f"left: {view.why_left}" if view.left is None else f"right: {view.why_right}")
    found = triangulate_many(calib, view.left, view.right)["point_mm"]
    predicted = apply(invert_transform(tcp.matrix() @ calib.tool_from_camera) @ base_from_board, board.corners)
    d = found - predicted
    dist = np.linalg.norm(d, axis=1)
    if not np.all(np.isfinite(dist)):
        return CheckView(name, tcp, why="corners could not be triangulated")
    return CheckView(name, tcp, float(dist.mean()), float(dist.max()), tuple(float(v) for v in d.mean(axis=0)))


async def run_check(controller, camera, calib: StereoCalibration, record: CalibrationRecord | None, settings,
                    *, return_on_cancel: bool = True, clock: Callable[[], float] = time.monotonic,
                    poll_s: float = 0.01) -> CheckResult:
    """Visit the stored check poses at the calibration speed, compare, go back to where the
    robot was (also when interrupted, unless ``return_on_cancel`` is false: the daemon's
    ABORT holds the robot where it is). :class:`CheckError` when there is nothing to check
    against or no view saw the board; MotionError from the moves."""
    if record is None:
        raise CheckError("NODATA", "the calibration file has no check data (board place, check poses): "
                         "make it with `swpd calibrate auto` (or CALIBRATE)")
    cfg = settings.calibration
    speed, m = cfg.auto.speed_mm_s, settings.motion
    await motion.ensure_can_move(controller)
    try:
        origin = await controller.read_position()
    except ControllerError as exc:
        raise CheckError("ROBOT", f"cannot read the robot position: {exc}") from None
    _refuse_away_from_start(origin, record.check_poses[0])
    views: list[CheckView] = []
    try:
        for k, pose in enumerate(record.check_poses[: cfg.check.poses], start=1):
            await motion.move_to(controller, pose, m, speed, f"check pose {k}", absolute=True,
                                 poll_s=poll_s, clock=clock)
            views.append(await _capture_view(controller, camera, calib, record, f"check{k}"))
    except asyncio.CancelledError:
        if return_on_cancel:
            await asyncio.shield(retreat.go_back(controller, origin, settings, speed, "back from the check "
                                                 "(interrupted)", poll_s=poll_s, clock=clock))
        raise
    except Exception:
        await retreat.back_after_failure(controller, origin, settings, speed, "back from the check",
                                         poll_s=poll_s, clock=clock)
        raise
    await motion.move_to(controller, origin, m, speed, "back from the check", absolute=True,
                         poll_s=poll_s, clock=clock)
    result = CheckResult(views, cfg.check.limit_mm)
    if not result.used:
        raise CheckError("CALIB", "no check view saw the board: " + "; ".join(f"{v.name}: {v.why}" for v in views))
    return result


def _refuse_away_from_start(here: Pose, start: Pose) -> None:
    off_mm = float(np.linalg.norm(here.xyz - start.xyz))
    off_deg = motion.rotation_deg(here, start)
    if off_mm > AT_START_MM or off_deg > AT_START_DEG:
        where = ",".join(f"{v:.3f}" for v in start.as_list())
        raise CheckError("NOTSTART", f"the robot is {off_mm:.1f} mm / {off_deg:.1f} deg from the calibration start "
                         f"pose {where}: move it there first (the check's moves are planned from there)")


async def _capture_view(controller, camera, calib, record, name) -> CheckView:
    try:
        before = await controller.read_position()
        frame = await camera.grab()
        after = await controller.read_position()
    except ControllerError as exc:
        raise CheckError("ROBOT", f"cannot read the robot position: {exc}") from None
    moved = float(np.linalg.norm(after.xyz - before.xyz))
    if moved > STILL_MM:
        return CheckView(name, before, why=f"the robot moved {moved:.2f} mm during the capture")
    return await asyncio.to_thread(check_view, calib, record.board, record.base_from_board, name, before,
                                   frame.left, frame.right)


__all__ = ["CheckError", "CheckResult", "CheckView", "check_view", "run_check"]
