"""A tack weld near the seam's end that leaves the band shallower rather than gone.

:mod:`.tack_end` bridges a tack where the band's depth falls below a quarter of the seam's
(RESUME_DEPTH_SHARE) and the plates beside it keep their level all along the tack. A round or
dark bead often does neither: across it the band is still a third to a half as deep as the open
seam (the bead's own shading, its toes in the gap), and the bead spreads over the plates beside
the seam, so their level changes over the tack - yet the ridge component stops at it, and the end
step finds no boundary there (it lies 10-25 px further out, past the open stretch beyond the
tack). Random dev cells 1000-1299: 21 of the 96 "no workpiece boundary" refusals on qualified
pairs are a ridge ending at a tack 8-26 px before the SWP (and 4 more 30-80 px before it);
the first rule bridged 8 of them, none to a confident end.

This is the second rule for the same bridge: the interruption begins where the band falls below
INTERRUPT_DEPTH_SHARE of its depth (hysteresis: it resumes only at that depth again), the plates'
level is not tested over the tack itself (the bead), only where the band resumes: there the
band again lies between the plates seen before the tack (beyond the plate's end lies the table
or clutter, at another level: either polarity). Tried only where the first rule found no
confident end. The end located beyond the tack goes through
every fit and confidence test a crisp one does, and is kept only when confident.

Not for a tee (``vision.joint`` tee): a bead on the web's face changes the face the tee's
model measures (random dev cell 1050: an end 3.2 px off at confidence 0.54).
"""

from __future__ import annotations

import numpy as np

from . import seam_end as _seam_end
from . import tack_end as _tack_end

#: The band is interrupted (a tack) where its depth falls below this share of the seam's depth
#: before the ridge's end, and resumes where it is that deep again (random dev tack ends: across
#: the bead 0.3-0.7, beyond it 0.5-3)
INTERRUPT_DEPTH_SHARE = 0.5


def _resumed_here(grey, p, nrm, hw: float, depth: float, keep: float, plate0, tolerance) -> bool:
    """The band is open at ``p``: deep enough, between plates at their level before the tack."""
    levels = _tack_end._plate_levels(grey, p, nrm, hw)
    return bool(depth >= keep and levels is not None and not np.any(np.abs(levels - plate0) > tolerance))


def bridge_shallow_tack(grey: np.ndarray, curve, s_end: float, hw: float) -> _tack_end.TackBridge | None:
    """Walk from the ridge's end ``s_end`` along ``curve`` (oriented outwards) across a shallow
    stretch of the band (a tack's bead) to the open seam beyond it; None when the band does not
    resume within TACK_MAX_PX between the plates, or it resumes for too short."""
    start = _tack_end.walk_start(grey, curve, s_end, hw)
    if start is None:
        return None
    p_end, u, nrm, plate0, tolerance = start.p_end, start.u, start.nrm, start.plate0, start.tolerance
    keep = INTERRUPT_DEPTH_SHARE * start.depth0
    stay = _tack_end.RESUME_DEPTH_SHARE * start.depth0  # once resumed, the band lasts while this deep
    found, miss, gap_from = [], 0.0, None
    for d in np.arange(_tack_end.STEP_PX, _tack_end.TACK_MAX_PX + 40.0 + 1e-9, _tack_end.STEP_PX):
        p = p_end + d * u
        depth = _seam_end._depth_at(grey, p, nrm, hw)
        if not np.isfinite(depth):
            return None
        if gap_from is None:  # the ridge's own last px, then the shallow stretch begins
            gap_from = d if depth < keep else None
            continue
        if not found:
            if d - gap_from > _tack_end.TACK_MAX_PX:
                return None  # no open band beyond: the end is here (or the tack covers it)
            if _resumed_here(grey, p, nrm, hw, depth, keep, plate0, tolerance):
                found.append(p)
        elif _resumed_here(grey, p, nrm, hw, depth, stay, plate0, tolerance):
            found.append(p)
            miss = 0.0
        else:
            miss += _tack_end.STEP_PX
            if miss > _tack_end.OPEN_BREAK_PX:
                break
    gap = float((found[0] - p_end) @ u) - gap_from if found else 0.0
    if len(found) * _tack_end.STEP_PX < _tack_end.MIN_OPEN_PX or gap < _tack_end.MIN_GAP_PX:
        return None
    return _tack_end.TackBridge(np.array(found), p_end + gap_from * u, found[0], gap)


def end_beyond_shallow_tack(grey: np.ndarray, seam, at_hi: bool, settings, edges, cache):
    """The seam end at ``at_hi`` located beyond a shallow tack (:func:`bridge_shallow_tack`):
    (end, the seam with the open stretch's points added), or None when there is none to bridge,
    the joint is a tee, or the end located beyond it is not confident."""
    if getattr(settings, "joint", "auto") == "tee":
        return None
    return _tack_end.end_beyond(bridge_shallow_tack, grey, seam, at_hi, settings, edges, cache)
