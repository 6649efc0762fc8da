"""The handoff to the robot's own job: the result written into robot variables.

In a recipe's ``write`` or ``both`` mode swpd writes, over the link in use (HSES 0x7F /
0x7A-0x7B, the Ethernet Server's or the serial link's LOADV):

* P ``swp_p``: the SWP, P ``approach_p``: the approach point (the SWP backed off by the
  standoff along the torch axis), P ``ewp_p``: the EWP when there is one — base frame, the
  capture pose's orientation, figure (arm configuration) and tool number, so that a job
  like ``MOVL P011 V=...; MOVL P010 V=...; ARCON; MOVL P012; ARCOF`` runs as taught;
* with ``seam_first_p`` (a recipe's ``handoff.variables``): the seam's points, SWP first,
  every ``seam.spacing_mm``, into P ``seam_first_p``, ``seam_first_p + 1``, ... and their
  count into I ``seam_count_i``; at most ``seam_max_points`` (a longer seam is refused, ERR
  DOUBT: raise ``seam.spacing_mm``). Their orientation is the SWP's: the capture pose's, or
  with ``orient_torch`` the torch pose of each point's seam frame turned about the torch
  axis to the roll nearest the SWP's (so the wrist does not spin along the seam);
* the result variable (B or I ``result_index``), last, so a job that waits on it never
  reads half-written positions:

  ====== ===================================================================
  value  meaning
  ====== ===================================================================
  0      no result yet: swpd clears it when a job of the recipe starts
  1      P swp_p, approach_p and ewp_p hold this part's result
  2      P swp_p and approach_p hold it; there is no EWP (ewp_p untouched)
  3      refused (no SWP, doubtful, part misplaced ...): do not weld
  ====== ===================================================================
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Pose, make_transform
from .log import get_logger
from .motion import outside_envelope, plan_approach
from .plc import PlcError
from .robot.base import Controller, ControllerError, RobotPosition
from .torch import roll_nearest

log = get_logger("swpd.handoff")

RESULT_NONE = 0
RESULT_WITH_EWP = 1
RESULT_NO_EWP = 2
RESULT_REFUSED = 3


@dataclass(frozen=True)
class Handoff:
    """What was written: variable numbers and the value of the result variable."""

    swp_p: int
    approach_p: int
    ewp_p: int | None
    result_var: str          # e.g. "B010"
    result: int
    form: int
    tool: int
    seam_p: range = range(0)  # the P variables the seam's points went to
    seam_count_var: str = ""  # e.g. "I011", when the seam was written

    @property
    def summary(self) -> str:
        """The reply field: ``P010,P011,P012,B010=1`` (``...,P020-P034,I011=15,B010=1`` with a seam)."""
        ps = [f"P{n:03d}" for n in (self.swp_p, self.approach_p, self.ewp_p) if n is not None]
        if self.seam_p:
            ps += [f"P{self.seam_p.start:03d}-P{self.seam_p.stop - 1:03d}", f"{self.seam_count_var}={len(self.seam_p)}"]
        return ",".join(ps + [f"{self.result_var}={self.result}"])


@dataclass(frozen=True)
class SeamHandoff:
    """The seam's points as the P variables will hold them."""

    poses: list[Pose]
    first_p: int
    count_i: int

    @property
    def p_range(self) -> range:
        return range(self.first_p, self.first_p + len(self.poses))


def seam_poses(path, swp: Pose, oriented: bool) -> list[Pose]:
    """The seam's points (``swpd.seampath.SeamPath``) with the SWP pose's orientation, or each
    point's seam-frame torch pose at the roll nearest the SWP's (``oriented``)."""
    out = []
    for point in path.points:
        xyz = np.asarray(point.frame.origin, float)
        if oriented:
            out.append(Pose.from_matrix(make_transform(roll_nearest(point.torch.rotation, swp.rotation), xyz)))
        else:
            out.append(Pose(*(float(v) for v in xyz), swp.rx, swp.ry, swp.rz))
    return out


def plan_seam(recipe, path, swp: Pose, oriented: bool) -> SeamHandoff | None:
    """What the recipe hands over of the seam; PlcError DOUBT when it has more points than fit."""
    v = recipe.handoff.variables
    if v.seam_first_p is None:
        return None
    if path is None:   # the caller measures it for such a recipe; never hand over half a result
        raise PlcError("DOUBT", f"not handing over: recipe {recipe.label} writes the seam, which was not measured")
    if len(path.points) > v.seam_max_points:
        raise PlcError("DOUBT", f"not handing over the seam: it gives {len(path.points)} points at "
                       f"seam.spacing_mm {path.spacing_mm:g}, recipe {recipe.label} has room for "
                       f"handoff.variables.seam_max_points {v.seam_max_points} (P{v.seam_first_p:03d}-"
                       f"P{v.seam_first_p + v.seam_max_points - 1:03d}): raise seam.spacing_mm")
    return SeamHandoff(seam_poses(path, swp, oriented), v.seam_first_p, v.seam_count_i)


def _result_var(recipe) -> tuple[str, int]:
    v = recipe.handoff.variables
    return v.result_kind, v.result_index


async def clear_result(controller: Controller, recipe) -> None:
    """Result variable = 0 at the start of a job (a robot job then waits for a new value)."""
    kind, index = _result_var(recipe)
    await controller.write_variable(kind, index, RESULT_NONE)


async def write_refused(controller: Controller, recipe) -> None:
    """Result variable = 3 when the job is refused; never raises (the refusal is what counts)."""
    kind, index = _result_var(recipe)
    try:
        await controller.write_variable(kind, index, RESULT_REFUSED)
    except ControllerError as exc:
        log.warning("handoff: could not write the refusal", var=f"{kind}{index:03d}", error=str(exc))


async def write_result(controller: Controller, recipe, swp: Pose, ewp: Pose | None,
                       capture: RobotPosition, standoff_mm: float, seam: SeamHandoff | None = None) -> Handoff:
    """P variables first (figure and tool of the capture pose), the seam's and their count
    next, the result variable last."""
    v = recipe.handoff.variables
    approach = plan_approach(swp, standoff_mm).approach

    def at(pose: Pose) -> RobotPosition:
        return RobotPosition(pose, form=capture.form, tool=capture.tool, user_frame=capture.user_frame)

    await controller.write_position_variable(v.swp_p, at(swp))
    await controller.write_position_variable(v.approach_p, at(approach))
    if ewp is not None:
        await controller.write_position_variable(v.ewp_p, at(ewp))
    if seam is not None:
        for n, pose in zip(seam.p_range, seam.poses, strict=True):
            await controller.write_position_variable(n, at(pose))
        await controller.write_variable("I", seam.count_i, len(seam.poses))
    result = RESULT_WITH_EWP if ewp is not None else RESULT_NO_EWP
    kind, index = _result_var(recipe)
    await controller.write_variable(kind, index, result)
    done = Handoff(v.swp_p, v.approach_p, v.ewp_p if ewp is not None else None,
                   f"{kind}{index:03d}", result, capture.form, capture.tool,
                   seam.p_range if seam is not None else range(0),
                   f"I{seam.count_i:03d}" if seam is not None else "")
    log.info("handoff written", vars=done.summary, figure=capture.form, tool=capture.tool)
    return done


async def around_job(controller: Controller, recipe, body):
    """Run ``body()`` (the job) between a cleared result variable and, when it fails, "refused".

    Recipes that do not write variables just run the body."""
    if not recipe.writes_variables:
        return await body()
    try:
        await clear_result(controller, recipe)
    except ControllerError as exc:
        raise PlcError("ROBOT", f"handoff: cannot clear the result variable: {exc}") from None
    try:
        return await body()
    except BaseException:   # refused, failed or cancelled (ABORT): the robot job must not weld
        await write_refused(controller, recipe)
        raise


async def hand_off(controller: Controller, recipe, swp: Pose, ewp_base, motion, *, seam=None,
                   oriented: bool = False) -> dict:
    """Check the SWP, approach point, EWP and seam points against the envelope, then write them.

    ``swp`` carries the torch orientation; ``seam`` is the measured ``swpd.seampath.SeamPath``
    (written when the recipe names ``seam_first_p``), ``oriented`` whether ``swp`` is its torch
    pose. The figure and tool are read from the robot, which stands at the capture pose.
    Returns the reply fields ``vars``, ``tool``, ``figure``.
    """
    plan = plan_approach(swp, motion.approach_standoff_mm)
    seam_plan = plan_seam(recipe, seam, swp, oriented)
    ends = [("SWP", swp.xyz), ("approach point", plan.approach.xyz)]
    if ewp_base is not None:
        ends.append(("EWP", ewp_base))
    if seam_plan is not None:
        ends += [(f"seam point {i}", p.xyz) for i, p in enumerate(seam_plan.poses, 1)]
    for what, point in ends:
        why = outside_envelope(point, motion.envelope)
        if why:
            raise PlcError("ENVELOPE", f"not handing over the {what}: {why}")
    ewp = None if ewp_base is None else Pose(*(float(v) for v in ewp_base), swp.rx, swp.ry, swp.rz)
    try:
        capture = await controller.read_robot_position()
        done = await write_result(controller, recipe, swp, ewp, capture, motion.approach_standoff_mm, seam_plan)
    except ControllerError as exc:
        raise PlcError("ROBOT", f"handoff: {exc}") from None
    return {"vars": done.summary, "tool": done.tool, "figure": done.form}


__all__ = ["around_job", "hand_off", "Handoff", "SeamHandoff", "plan_seam", "seam_poses", "clear_result",
           "write_refused", "write_result",
           "RESULT_NONE", "RESULT_WITH_EWP", "RESULT_NO_EWP", "RESULT_REFUSED"]
