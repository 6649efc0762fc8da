"""Whether an image shows a lap joint by itself (``vision.joint`` auto), or only a butt joint's end step.

A butt joint's plates can step at the SWP end: staggered plate ends (0.5-5 mm), a run-on
tab, a tack weld beside the end. There one end's step does not tell a butt from a lap, and the
lap's SWP (where the lower plate's top edge meets the crevice) is then the longer plate's end,
up to the whole stagger off the seam's real end, the shorter plate's (random cell seed 1011: 5 px
off at confidence 0.62 as a "lap"). A step at the seam's other end only leaves the SWP end's
corners together, so the lap's SWP is the seam's end either way (lap-steel: 0.0-0.3 px at the
SWP, 2.1-2.4 px at the other end).

So in auto mode a lap whose step shows at the SWP end is inferred only when the other end is
located and steps too, by a similar amount (one upper plate's height; the stagger of a butt's
two ends is drawn independently); otherwise the image is refused with that reason (an integrator
who knows the workpiece is a lap sets ``vision.joint: lap``, which asks for one end's step only).

Not told apart yet: a butt joint staggered at the seam's OTHER end is inferred a lap as before
(random cell seed 1057: its right view's lap SWP 10 px off, refused by the occlusion factor only).

An inferred lap or tee (auto mode) is also judged by the strict rules of the butt joint's factors
(the fits' plain qualities, no step discount of the corner agreement): :func:`inferred_confident`.
"""

from __future__ import annotations

from dataclasses import dataclass

#: A lap stepping at both ends: the smaller step is at least this share of the larger (one
#: upper plate's height; staggered butt ends at both seam ends are independent).
LAP_JOG_RATIO_MIN = 0.5


@dataclass(frozen=True)
class LapEvidence:
    """What the two seam ends' plate-edge steps say about an inferred lap."""

    shown: bool          # the step is a lap's (not at the SWP end, or at both by similar amounts)
    swp_jog_px: float    # the plates' top edges' offset along the seam at the SWP end
    ewp_jog_px: float | None  # ... at the other end (None: that end was not located)
    reason: str          # why not (empty when shown)


def lap_step_evidence(swp_jog_px: float, ewp_jog_px: float | None, step_px: float) -> LapEvidence:
    """Is an inferred lap's step (more than ``step_px``, the lap test's STEP_JOG_PX) one a
    staggered butt cannot show: not at the SWP end, or at both ends by similar amounts?"""
    if swp_jog_px <= step_px:
        return LapEvidence(True, swp_jog_px, ewp_jog_px, "")
    if ewp_jog_px is None:
        why = (f"a step of {swp_jog_px:.1f} px at the SWP end and the seam's other end not located: a lap joint "
               "or a butt joint's staggered plate ends / tab? (set vision.joint)")
        return LapEvidence(False, swp_jog_px, None, why)
    small, large = sorted((swp_jog_px, ewp_jog_px))
    if small <= step_px or small < LAP_JOG_RATIO_MIN * large:
        why = (f"the plates' top edges step by {swp_jog_px:.1f} px at the SWP end, {ewp_jog_px:.1f} px at the "
               "other: not one lap's step at both ends (a butt joint's staggered plate ends / tab?); set vision.joint")
        return LapEvidence(False, swp_jog_px, ewp_jog_px, why)
    return LapEvidence(True, swp_jog_px, ewp_jog_px, "")



def inferred_confident(confidence: float, factors: dict, strict: dict, min_confidence: float) -> bool:
    """Is a lap / tee analysis that auto mode tried (the joint not declared) confident with its
    factors by the strict rules (``strict``: factor -> value) in place of the joint's own?

    A declared lap or tee is judged by the residual the image noise does not explain
    (:func:`.confidence.stepped_fit_factor`) and its SWP's distance to the paper's corner midpoint
    less half the step (:func:`.confidence.fine_agreement`). An inferred one must show its joint
    more strongly: with those, clutter beside a butt joint passed as a tee (random cell seed 1162:
    a butt refused for a 5.4 px step, "analysed as a tee" 166 px off at 0.63; 0.52 with the plain
    fit, refused with the undiscounted agree). The pair's other view is then analysed as the
    inferred joint, as declared."""
    strict_conf = confidence
    for name, value in strict.items():
        own = factors.get(name)
        if own is None or own <= 0.0:
            continue
        strict_conf *= value / own
    return strict_conf >= min_confidence
