"""A tack weld in a tee's corner near the seam end: the web's face is judged before the tack.

A tee's signature (:func:`.stepped._web_face_beside`) is a wide surface of its own level on
each side of the crevice, the flange and the web's face, sampled over the WEB_FACE_SPAN_PX of
the crevice that end WEB_FACE_END_GAP_PX before the flange's top edge. Where a tack weld fills
the corner near the end (:mod:`.tack_end` bridges it and the band model leaves it out), those
px lie on the tack's bead, which covers both surfaces with one grey: the test then finds no
face and the tee is refused "no wide web face" although its face is plain to see just before
the tack (random dev cells 1050, 1151, 1165 left: the crevice resumes beyond a 5-11 px tack,
the face 70-90 grey off the flange before it).

Here the span sampled is moved to end WEB_FACE_END_GAP_PX before the tack's inner end when it
would overlap the tack: the same length of open crevice, the same rule. Without a tack (no
``tack_span``) the span is the one the test always used.
"""

from __future__ import annotations

import numpy as np

#: The stretch of the crevice (px along the seam) the web-face test samples ...
WEB_FACE_SPAN_PX = 20.0
#: ... ending this far (px) before the flange's top edge, or before a tack's inner end
WEB_FACE_END_GAP_PX = 4.0


def web_face_stations(b_end: float, tack_span: tuple[float, float] | None) -> np.ndarray:
    """The positions along the seam (px, in the band's local frame: outwards positive) where the
    web-face test samples the two sides: every px over WEB_FACE_SPAN_PX ending
    WEB_FACE_END_GAP_PX before ``b_end`` (the flange's top edge), or before the tack's inner end
    when ``tack_span`` (the tack's extent along the seam, local px) reaches into that stretch."""
    start, stop = b_end - (WEB_FACE_SPAN_PX + WEB_FACE_END_GAP_PX), b_end - WEB_FACE_END_GAP_PX
    if tack_span is not None:
        s_a, s_b = min(tack_span), max(tack_span)
        if s_a < stop and s_b > start:  # the stretch reaches onto the tack: it ends before it instead
            start, stop = s_a - (WEB_FACE_SPAN_PX + WEB_FACE_END_GAP_PX), s_a - WEB_FACE_END_GAP_PX
    return np.arange(start, stop, 1.0)
