"""A plate's top edge too faint to measure a step between the plates against.

The sub-pixel step of a butt joint's SWP end fits each plate's top edge line over a short stretch
beside the seam (:func:`swpd.vision.end._refine_end`); the offset of the two lines along the seam
(the ``jog``) tells a lap's or tee's step face apart from a butt joint. When one plate is almost
as bright as the table beyond it, its top edge is a faint step against the plate's texture and
its line is pulled off by that texture: outside rendered pairs (mill-scale steel, aluminium,
plates of two brightnesses) showed "steps" of 1.5-1.8 px at edges of 16-21 grey against 86-107
on the other side, where the truth's two corners lie on one straight line. Those views were
refused as laps; their SWP from the faint line was also ~1 px off.

What a faint side's jog cannot tell is a real stagger of the plates' ends. That one is a
displacement *in* the plates' plane along the seam: it shows in every view as a jog (a lap's
vertical step, by contrast, can hide in one view). So one view with a faint side is not
enough: its SWP is computed from the clear side's line carried across the seam (the butt
joint's model: the plates' top edges meet at the seam), it is not confident on its own
(FAINT_EDGE_ONE_VIEW), and :func:`confirm_by_other_view` lifts that only when the other image
of the pair sees both plates' top edges clearly and meeting at the seam (a butt result with
both sides fitted and no step).
"""

from __future__ import annotations

#: A side's top-edge step contrast below this share of the other side's is faint
#: (outside pairs: 0.15-0.24 on the refused views; 0.3-1 where both edges located the SWP)
FAINT_EDGE_RATIO = 0.28
#: The ``faint_edge`` factor of a view whose SWP used one side's top edge for both: below
#: ``min_confidence`` with any other factor (boundary: one side, 0.7) until the other view confirms
FAINT_EDGE_ONE_VIEW = 0.45
#: The other view's ``boundary`` factor that says both plates' top edges were fitted there
BOTH_SIDES_BOUNDARY = 0.95


def faint_side(res: dict, jog_limit_px: float) -> int | None:
    """The side (-1 / 1) of ``res`` (side -> (c0, c1, step fit), the top edge lines of
    :func:`swpd.vision.end._refine_end`) whose edge is faint, when the two lines step by more than
    ``jog_limit_px`` at the seam (where a faint edge would otherwise refuse the view); else None."""
    if res[-1] is res[1]:
        return None
    if abs(res[1][0] - res[-1][0]) <= jog_limit_px:
        return None
    contrast = {side: max(float(res[side][2].contrast), 1e-3) for side in (-1, 1)}
    weak = min(contrast, key=contrast.get)
    if contrast[weak] >= FAINT_EDGE_RATIO * contrast[-weak]:
        return None
    return weak


def confirms_butt(det) -> bool:
    """``det`` (an ImageDetection) is a butt joint's confident result with both plates' top edges
    fitted and meeting at the seam (no step, no faint side)."""
    f = det.factors
    return (det.ok and not det.joint and "faint_edge" not in f and f.get("band", 1.0) >= 1.0
            and f.get("boundary", 0.0) >= BOTH_SIDES_BOUNDARY)


def confirm_by_other_view(this, other, min_confidence: float) -> None:
    """Lift ``this`` view's ``faint_edge`` factor when ``other`` confirms a butt joint whose plate
    ends meet at the seam (:func:`confirms_butt`): the plates are not staggered, and the clear
    side's line carried across the seam is the boundary."""
    if "faint_edge" not in this.factors or not confirms_butt(other):
        return
    this.factors["faint_edge"] = 1.0
    conf = 1.0
    for v in this.factors.values():
        conf *= float(v)
    this.confidence = conf
    this.ok = conf >= min_confidence
    this.reason = ("one plate's top edge is faint: the other's carried across the seam, the other image "
                   "shows both meeting at the seam" if this.ok else this.reason)
