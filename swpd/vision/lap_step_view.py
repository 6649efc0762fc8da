"""A declared lap whose step one view does not show, the other view does.

With ``vision.joint: lap`` a view is refused (the ``band`` factor) when the plates' top edges
show no step at either seam end: a butt or V joint declared a lap by mistake has none, and there
the shoulder model splits a plain band (SWPs up to 3 px off). But a lap's step is the upper
plate's height seen along the seam, and from one camera of a pair it can project to nothing
(random cells 1192, 1233, 1250: one view 0.0-0.3 px, the other 2.2-2.6 px, both SWPs within
0.45 px of the truth). A butt joint's plates do not do that: a stagger of their ends lies in the
plates' plane and shows as a step in every view (:mod:`.faint_edge`). So the step seen, and the
lap's SWP confidently located, in the pair's other view shows the workpiece is the lap it was
declared, and the view without the step is judged by its other factors.

Only that refusal is lifted: a view whose band was refused for another reason too (a band wider
than the detector's limit) stays refused, and so does a view whose other factors fall short.
"""

from __future__ import annotations

import math

#: The ``band`` factor of a declared lap's view whose step the pair's other view shows
STEP_SEEN_IN_OTHER_VIEW = 1.0
#: The other view's step (px, the larger of its two ends') that shows the lap: 1.5 x the
#: detector's step limit (STEP_JOG_PX). Declared-lap views of the random dev cells stepping by
#: 1.0-1.4 px were 1.0-11 px off (3 of 4 over 1 px: a step within the fits' noise of the limit);
#: the confident ones stepping by 1.97-18 px were within 1.3 px but one (seed 1199 left, 12.8 px
#: off), which the pair's other test refuses
CLEAR_STEP_RATIO = 1.5
#: The two views' SWPs must match (a view's step proves the joint, not the other view's SWP):
#: the right one within this distance (px) of the left one's epipolar line (the daemon's stereo
#: check's default, ``stereo.max_epipolar_px``)
EPIPOLAR_AGREE_PX = 2.0


def step_seen(an, step_jog_px: float) -> bool:
    """``an`` (an Analysis) is a confident view whose plates' top edges step clearly, at its SWP
    end or at its located other end."""
    step = max(an.swp_jog_px, an.ewp_jog_px or 0.0)
    return bool(an.detection.ok and step >= CLEAR_STEP_RATIO * step_jog_px)


def views_match(left_px, right_px, calib) -> bool:
    """The two SWPs are one point: the right one near the left one's epipolar line (False
    without a calibration or a SWP in each view: nothing says they match)."""
    if calib is None or left_px is None or right_px is None:
        return False
    from ..stereo import triangulate  # (vision does not need the stereo package otherwise)

    tri = triangulate.triangulate(calib, left_px, right_px)
    return bool(math.isfinite(tri.epipolar_px) and tri.epipolar_px <= EPIPOLAR_AGREE_PX)


def lift_unseen_step(this, other, step_jog_px: float, min_confidence: float) -> bool:
    """Lift ``this`` view's (an Analysis) no-step refusal when ``other`` (the pair's other view's
    Analysis, a declared lap, its SWP matching this one's: :func:`views_match`) shows the step
    (:func:`step_seen`). Returns whether ``this`` changed."""
    det = this.detection
    if not this.lap_step_unseen or det.swp_px is None or not step_seen(other, step_jog_px):
        return False
    det.factors["band"] = STEP_SEEN_IN_OTHER_VIEW
    det.confidence = float(math.prod(det.factors.values()))
    det.ok = det.confidence >= min_confidence
    weakest = min(det.factors, key=det.factors.get)
    note = "the lap's step is not seen in this view, the pair's other view shows it"
    if not det.ok:
        det.reason = f"low confidence ({det.confidence:.2f}): {weakest}; {note}"
    else:
        det.reason = note + (f"; weakest factor: {weakest}" if det.factors[weakest] < 0.8 else "")
    return True
