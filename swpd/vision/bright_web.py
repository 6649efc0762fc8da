"""A declared tee whose web is as bright as its flange: the two views' SWPs must agree.

A tee's signature in one view is a wide surface of its own level on each side of the crevice,
the flange and the web's face, clearly different (:func:`swpd.vision.stepped._web_face_beside`).
A web lit as brightly as the flange has no such face: the crevice is a thin dark line between
two surfaces of one level, as a butt joint's seam is. One view then cannot tell the crevice
from clutter: accepting a declared tee without the face took a ruler mark 380 px off at
confidence 0.58, a dark line on the table 375 px off at 0.89 (random dev cells 1054, 1224).

Two views can. Where a declared tee's view is refused for that reason alone, it is analysed
again without the web-face test, and the result is kept only when the pair's two SWPs are one
point (the right one within EPIPOLAR_AGREE_PX of the left one's epipolar line) and both views
are confident: clutter taken for the crevice in one view lies elsewhere in the other. Over the
random dev cells with a declared tee, analysed without the test: the pairs whose views were both
within 1 px of the truth matched to 0.0-0.7 px; those with a view over 3 px off, 2.6-393 px,
but one (seed 1090: both views 69 / 94 px off, on one feature of the workpiece, 1.15 px apart)
whose views' own fits refused them (0.0). The match is needed, not enough: both views'
confidence is the other half.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from contextvars import ContextVar

#: The refusal this module looks at again (:func:`swpd.vision.stepped._stepped_swp`'s reason)
NO_WEB_FACE = "no wide web face beside the crevice"
#: The two views' SWPs must match: the right one within this distance (px) of the left one's
#: epipolar line (the daemon's stereo check's default, ``stereo.max_epipolar_px``)
EPIPOLAR_AGREE_PX = 2.0

_web_face_optional: ContextVar[bool] = ContextVar("web_face_optional", default=False)


def web_face_optional() -> bool:
    """Whether the tee's web-face test is waived (only inside :func:`without_web_face`)."""
    return _web_face_optional.get()


@contextmanager
def without_web_face():
    """The tee analyses run inside accept a crevice with no web face beside it."""
    token = _web_face_optional.set(True)
    try:
        yield
    finally:
        _web_face_optional.reset(token)


def views_match(left_px, right_px, calib) -> bool:
    """The two SWPs are one point: the right one near the left one's epipolar line (False
    without a calibration or a SWP in each view: nothing says they match)."""
    if calib is None or left_px is None or right_px is None:
        return False
    from ..stereo import triangulate  # (vision does not need the stereo package otherwise)

    tri = triangulate.triangulate(calib, left_px, right_px)
    return bool(math.isfinite(tri.epipolar_px) and tri.epipolar_px <= EPIPOLAR_AGREE_PX)


def refused_for_no_web_face(det) -> bool:
    """``det`` (an ImageDetection) was refused only because no web face showed."""
    return not det.ok and NO_WEB_FACE in det.reason


def rescue_pair(an_l, an_r, analyse_again, calib):
    """The pair's two Analyses with the views refused for no web face analysed again by
    ``analyse_again(side)`` (``"left"`` / ``"right"``, run without the web-face test), when then
    both views are confident and their SWPs match; otherwise the inputs. Returns (left, right)."""
    redo = {side: an for side, an in (("left", an_l), ("right", an_r)) if refused_for_no_web_face(an.detection)}
    if not redo or calib is None:
        return an_l, an_r
    with without_web_face():
        again = {side: analyse_again(side) for side in redo}
    new_l, new_r = again.get("left", an_l), again.get("right", an_r)
    dl, dr = new_l.detection, new_r.detection
    if not (dl.ok and dr.ok and views_match(dl.swp_px, dr.swp_px, calib)):
        return an_l, an_r
    note = "tee joint: no web face seen (a web as bright as the flange), the two views' SWPs agree"
    for an in again.values():
        an.detection.reason = note + (f"; {an.detection.reason}" if an.detection.reason else "")
    return new_l, new_r
