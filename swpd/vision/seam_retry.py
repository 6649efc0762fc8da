"""The next-best dark lines, when the best one has no workpiece boundary at its SWP end.

On tables with fixture slots or streaks (outside rendered pairs: long dark parallel bars, a
brushed or blotchy texture darker in lines) a slot's piece can outscore the seam, above all
beside plates darker than the table (the candidates are weighed by the brightness beside
them). Such a piece runs under the plate at one end and out of the image at the other: no
boundary is found at its "SWP". The lines ranked next are tried then - and kept only when the
whole line is in view (both its ends inside the image): a slot's piece seen between the image's
border and a plate gives a plate edge at its end that the end tests cannot tell from a seam's
(outside case_008: three such pieces located at confidence 0.77-0.89, 164-248 px from the SWP).
A seam passed over for a slot shows both its ends. Also tried when the best line's end was
refused as occluded (the occlusion test's covered line: a slot's end under a plate).

When none of the ranked lines is found confidently, the line of the second-chance search
(:mod:`.relative_seam`: depth relative to the level beside it, the workpiece on both sides) is
the last one tried (:func:`reaches_an_end`): beside plates darker than the table the slots and
the plates' outline set the main search's threshold above the seam's depth, so the seam is not
among the ranked lines at all (random dev seeds: in 35 of the 65 views whose followed line was
another line, the seam's ridge lies below that threshold everywhere).
"""

from __future__ import annotations

import numpy as np

#: How many lines after the best are tried (of seam.RETRY_POOL weighed)
RETRY_RANKS = 7
#: The retried lines' depth threshold (MADs of the ridge map, seam.FIRST_PASS_DEPTH_MAD: 6): a
#: blotchy table raises the map's spread, and a seam on a quieter plate fell below 6 MADs
#: (outside case_017: ridge ~70 against a threshold of 74)
RETRY_DEPTH_MAD = 4.0
#: A retried line's ends must lie this far (px) inside the image
IN_VIEW_MARGIN_PX = 12.0


def whole_line_in_view(seam, shape) -> bool:
    """Both ends of ``seam`` (a :class:`~swpd.vision.seam._Seam`) lie IN_VIEW_MARGIN_PX inside
    an image of ``shape``; a closed seam has no ends and is never a retried line."""
    if seam.closed:
        return False
    h, w = shape[:2]
    ends = seam.curve.point_at(np.array([seam.s_lo, seam.s_hi]))
    m = IN_VIEW_MARGIN_PX
    return bool(np.all((ends[:, 0] >= m) & (ends[:, 0] <= w - 1 - m) & (ends[:, 1] >= m) & (ends[:, 1] <= h - 1 - m)))


def worth_retrying(det, no_boundary_reason: str) -> bool:
    """The best line's refusal (``det``) is one a slot's piece gives: no boundary at its end, or
    an end whose "boundary" is an object over the line (the ``occlusion`` factor: a line passing
    under a plate)."""
    return det.reason.startswith(no_boundary_reason) or det.factors.get("occlusion", 1.0) < 0.5


def next_confident_seam(grey, settings, find_ranked, analyse_seam):
    """The analysis of the first line ranked after the best that is wholly in view and whose
    SWP is found confidently, with its EWP (the line's other end located too); else None.

    ``find_ranked(rank)`` -> (seam or None, reason); ``analyse_seam(seam)`` -> Analysis."""
    for rank in range(1, RETRY_RANKS + 1):
        seam, _ = find_ranked(rank)
        if seam is None:
            return None
        if not whole_line_in_view(seam, grey.shape):
            continue
        an = analyse_seam(seam)
        det = an.detection
        if det.ok and det.confidence >= settings.min_confidence and det.ewp_px is not None:
            return an
    return None


def reaches_an_end(first, relative) -> bool:
    """The relative search's analysis (``relative``) replaces the best line's (``first``, refused
    with no boundary at its end): its line is another one and the end stage located an SWP on it.

    A line whose end meets a workpiece boundary is more like a seam than one whose end meets
    none; the answer's confidence is then that of its own end (and the relative search's
    ``dark_plate_end`` factor), so a doubtful one stays refused."""
    if relative is None or relative.seam is None or relative.detection.swp_px is None:
        return False
    if first.seam is None:
        return True
    return not np.allclose(np.mean(relative.seam.points, axis=0), np.mean(first.seam.points, axis=0), atol=SAME_LINE_PX)


#: Two lines whose points' centroids lie this close (px) are the same line
SAME_LINE_PX = 3.0
