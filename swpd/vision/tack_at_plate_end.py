"""A tack weld that reaches (almost) to the plates' end: the seam's line carried across it.

Plates are often tacked right at their ends. The tack fills the gap up to a few px before the
plates' edge, so the seam's dark ridge stops at the tack's inner end, 8-40 px before the SWP;
the end step finds no boundary there, and the bridges of :mod:`.tack_end` and
:mod:`.shallow_tack` need the open band to resume beyond the tack for MIN_OPEN_PX - the
1-4 px of blurred open seam left between the bead and the edge are not that deep (random dev
cells 1000-1299: the commonest "no workpiece boundary" refusal on qualified bright-plate and
classic views, 27 of 49, is a tack at the SWP end).

Here the walk goes on along the seam's local curve from the ridge's end while the plates on both
sides of the seam keep the level they have before it (the tack lies on the plates and between
them; the plates' level beside its bead does not change), and stops where both sides leave it
together: the plates' end, where the table (or clutter) begins, at another level - either
polarity. A band interruption must lie between (the ridge's end is a tack's, not the plates'),
and the plates must end within TACK_MAX_PX. The seam is then carried to just before the plates'
end along its own curve and the end located there as any other: the boundary from the edge
chains there, the corners, the sub-pixel band fit with the tack left out of it (``tack_span``:
the band before the tack gives the band's line), every confidence factor. Kept only when
confident; tried only where every other rule found no boundary at the ridge's end, and only
for a butt or V joint (or auto mode's butt analysis): a lap's or tee's tack fills the corner
their models measure. Beyond the plates' end both sides read one surface: their levels must
change the same way and by comparable amounts (MIN_CHANGE_SHARE), or the "seam" is a line along
one plate's edge with the table beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import seam_end as _seam_end
from . import shallow_tack as _shallow_tack
from . import tack_end as _tack_end

#: The plates' level is sampled over this band of offsets (px beyond the seam's half width) on
#: each side of the seam: clear of a tack's bead (1.5-4 mm beside the gap) ...
SIDE_FROM_PX = 8.0
SIDE_TO_PX = 16.0
#: ... and a side has left its level where it differs by more than this many of the level's own
#: spread before the ridge's end (and by more than MIN_LEVEL_STEP grey levels); the plates end
#: where both sides have, to levels as close to each other, for END_RUN_PX
LEVEL_SIGMAS = 4.0
MIN_LEVEL_STEP = 8.0
END_RUN_PX = 4.0
#: Beyond the plates' end one surface (the table) lies on both sides of the seam's line: both
#: sides' levels change the same way, the smaller change at least this share of the larger
#: (random dev cells: 0.85-0.98 where the end is right; 0.17 on a dark plate's edge line whose
#: table side goes on, an end 73 px off at confidence 0.76)
MIN_CHANGE_SHARE = 0.5
#: The seam is carried to this far (px) before where the plates' level ends (the end step's
#: corridor looks for the boundary from there on)
STOP_SHORT_PX = 3.0


@dataclass(frozen=True)
class PlateEnd:
    """Where the walk from the ridge's end found the plates ending (px along the seam, outwards)."""

    interruption_from: float   # where the band's depth first falls below the open seam's share
    levels: dict               # side -> the level there (the table's)
    plates_end: float          # where both sides first read it


def _side_level(grey: np.ndarray, p: np.ndarray, nrm: np.ndarray, hw: float, side: int) -> float:
    """The mean grey level over SIDE_FROM_PX..SIDE_TO_PX beyond the half width on ``side``
    (NaN outside the image)."""
    h, w = grey.shape
    offs = np.arange(hw + SIDE_FROM_PX, hw + SIDE_TO_PX + 1e-9, 1.0)
    ij = np.round(p + side * offs[:, None] * nrm).astype(int)
    if ij[:, 0].min() < 0 or ij[:, 1].min() < 0 or ij[:, 0].max() >= w or ij[:, 1].max() >= h:
        return float("nan")
    return float(grey[ij[:, 1], ij[:, 0]].astype(np.float64).mean())


def _reference_levels(grey, curve, s_end: float, hw: float):
    """Per side, the plates' level and its spread over the 16 px before the ridge's end; None
    where a side cannot be measured."""
    ref = {}
    for side in (-1, 1):
        vals = []
        for d in np.arange(2.0, 17.0, 1.0):
            s = s_end - d
            vals.append(_side_level(grey, curve.point_at(np.array([s]))[0], _seam_end._normal(curve, s), hw, side))
        v = np.array(vals)
        if not np.isfinite(v).all():
            return None
        ref[side] = (float(np.median(v)), float(1.4826 * np.median(np.abs(v - np.median(v)))) + 0.5)
    return ref


def _one_surface_beyond(levels: dict, ref: dict) -> bool:
    """Both sides' levels changed the same way from their plates' (``ref``), the smaller change
    at least MIN_CHANGE_SHARE of the larger: one surface lies beyond the end on both sides."""
    change = [levels[side] - ref[side][0] for side in (-1, 1)]
    small, large = sorted(abs(c) for c in change)
    return change[0] * change[1] > 0 and small >= MIN_CHANGE_SHARE * large


def find_plate_end(grey: np.ndarray, curve, s_end: float, hw: float) -> PlateEnd | None:
    """Walk outwards from the ridge's end ``s_end`` of ``curve`` (oriented outwards) to where the
    plates on both sides have left their level for the same one (the table beyond their end: a
    tack's bead changes one side's level, or both differently); None when a side runs out of the
    image, the plates do not end within TACK_MAX_PX, or the band is not interrupted before."""
    ref = _reference_levels(grey, curve, s_end, hw)
    start = _tack_end.walk_start(grey, curve, s_end, hw)
    if ref is None or start is None:
        return None
    keep = _shallow_tack.INTERRUPT_DEPTH_SHARE * start.depth0
    limit = {side: max(LEVEL_SIGMAS * spread, MIN_LEVEL_STEP) for side, (_lv, spread) in ref.items()}
    run, interrupted = 0.0, None
    for d in np.arange(_tack_end.STEP_PX, _tack_end.TACK_MAX_PX + END_RUN_PX + 1e-9, _tack_end.STEP_PX):
        s = s_end + d
        p, nrm = curve.point_at(np.array([s]))[0], _seam_end._normal(curve, s)
        if interrupted is None and _seam_end._depth_at(grey, p, nrm, hw) < keep:
            interrupted = float(d)
        levels = {side: _side_level(grey, p, nrm, hw, side) for side in (-1, 1)}
        if not all(np.isfinite(v) for v in levels.values()):
            return None
        left_level = all(abs(levels[side] - ref[side][0]) > limit[side] for side in (-1, 1))
        alike = abs(levels[1] - levels[-1]) <= max(limit.values())
        run = run + _tack_end.STEP_PX if left_level and alike else 0.0
        if run >= END_RUN_PX:
            plates_end = float(d) - run + _tack_end.STEP_PX
            if interrupted is None or interrupted >= plates_end - STOP_SHORT_PX:
                return None
            if not _one_surface_beyond(levels, ref):
                return None  # one side's surface goes on (a line along one plate's edge, not a seam)
            return PlateEnd(interrupted, levels, plates_end)
    return None


def bridge_to_plate_end(grey: np.ndarray, curve, s_end: float, hw: float) -> _tack_end.TackBridge | None:
    """The seam carried across a tack to just before the plates' end (:func:`find_plate_end`) as
    a :class:`.tack_end.TackBridge`: its points along the curve, the tack's span from the band's
    interruption to there (left out of the band's fit); None when no such end is found."""
    found = find_plate_end(grey, curve, s_end, hw)
    if found is None:
        return None
    stop = found.plates_end - STOP_SHORT_PX
    s = s_end + np.arange(found.interruption_from, stop + 1e-9, _tack_end.STEP_PX)
    if len(s) < 2:
        return None
    points = curve.point_at(s)
    return _tack_end.TackBridge(points, points[0], points[-1], float(stop - found.interruption_from))


#: The band's fit models the band's curvature only where the band is seen for this many px
#: beyond the tack too (otherwise its centre's curvature is extrapolated across the tack:
#: synthetic tacks 16-24 px long, the SWP 1-2.5 px off across the seam with it)
BAND_BEYOND_PX = 3.0


def band_beyond_tack(band_sigma: np.ndarray, tack_to: float) -> bool:
    """Whether the band's samples (their positions along the seam, ``band_sigma``) reach
    BAND_BEYOND_PX beyond the tack's outer end ``tack_to``: the band's curvature is fitted then."""
    beyond = band_sigma[band_sigma > tack_to]
    return bool(beyond.size and float(beyond.max() - beyond.min()) >= BAND_BEYOND_PX)


def end_at_plate_end(grey: np.ndarray, seam, at_hi: bool, settings, edges, cache):
    """The seam end at ``at_hi`` located where the plates end past a tack that reaches almost to
    it (:func:`bridge_to_plate_end`): (end, the seam carried there), or None when there is none,
    the joint is analysed as a lap or tee, or the end located there is not confident.

    Only the crisp edge map: a second-chance (blurred) map merges a plate's top edge with the
    end wall seen beyond it (random dev cell 1026: an end on the wall's far edge, 4.6 px off at
    confidence 0.56). Not for a lap or tee: their tack fills the corner beside the step face or
    web that their models measure (random dev cells: lap / tee ends 3.7 and 32.5 px off at
    confidence 0.76 and 0.49; butt and V ends more than 3 px off reach 0.29 at most)."""
    if getattr(settings, "joint", "auto") in ("lap", "tee"):
        return None
    return _tack_end.end_beyond(bridge_to_plate_end, grey, seam, at_hi, settings, edges, cache)
