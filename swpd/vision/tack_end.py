"""A tack weld across the seam near its end: the seam's band resumes beyond it, up to the boundary.

Plates are tacked before they are welded, often a few mm from the ends. A tack fills the gap
over its length (4-25 mm): the seam's dark ridge stops at the tack and the end step looks for
the boundary where the tack begins - tens of px before the plate's edge - and finds none; the
walk of :mod:`.seam_end` stops too (it bridges only a few px). The SWP is still plain to see
where the open seam beyond the tack meets the plate's edge.

Here the seam's local curve is walked on straight across an interruption of the band up to
TACK_MAX_PX long, while the plates beside it go on (a tack lies on the plates; beyond the
plate's end the table or clutter begins and the walk stops), and the band beyond it is followed
to its end. The end is then located there: the sub-pixel band model is fitted to the seam on
both sides of the tack (``tack_span``), never to the tack. Taken only when no boundary
was found at the ridge's end, kept only when it gives a confident end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import seam_end as _seam_end

#: The longest interruption (px along the seam) taken for a tack: ~25 mm at 1.4 px/mm, the
#: Canny region reaches 60 px beyond the seam's points and the boundary search 14 px more
TACK_MAX_PX = 36.0
#: A resumed band is this share of the seam's depth before the tack (the ridge often grows
#: shallower towards a tack: its bead slopes down into the gap)...
RESUME_DEPTH_SHARE = 0.25
#: ... for this many px
MIN_OPEN_PX = 3.0
#: ... and the band beyond may vanish for this many px before it ends
OPEN_BREAK_PX = 2.0
#: The plates beside the tack are sampled this far (px) beyond the seam's half width (a tack's
#: bead spreads 1.5-4 mm beside the gap)...
PLATE_SIDE_PX = 14.0
#: ... and must stay within this share of the seam's depth, or of their own level, of their level
#: before the tack (a table beyond the plate's end differs by more than both: either polarity)
PLATE_LEVEL_SHARE = 0.5
PLATE_LEVEL_REL = 0.35
#: The shortest interruption (px) taken for a tack
MIN_GAP_PX = 2.0
STEP_PX = 1.0


@dataclass(frozen=True)
class TackBridge:
    """The open seam found beyond an interruption of the band (full-resolution px)."""

    points: np.ndarray  # the band's points beyond the tack, outwards
    tack_from: np.ndarray  # where the band vanishes (the tack's inner end)...
    band_from: np.ndarray  # ... and where it resumes: the band's fit leaves out what lies between
    gap_px: float  # the interruption's length along the seam


def _plate_levels(grey: np.ndarray, p: np.ndarray, nrm: np.ndarray, hw: float):
    """The grey levels PLATE_SIDE_PX beyond the band's half width on both sides of ``p``, or None
    outside the image."""
    h, w = grey.shape
    pts = np.array([p - (hw + PLATE_SIDE_PX) * nrm, p + (hw + PLATE_SIDE_PX) * nrm])
    ij = np.round(pts).astype(int)
    if ij[:, 0].min() < 0 or ij[:, 1].min() < 0 or ij[:, 0].max() >= w or ij[:, 1].max() >= h:
        return None
    return grey[ij[:, 1], ij[:, 0]].astype(np.float64)


def _reference(grey, curve, s_end: float, hw: float):
    """The band's depth and the plates' levels over the last 12 px before the ridge's end."""
    depths, levels = [], []
    for d in np.arange(2.0, 13.0, 2.0):
        p = curve.point_at(np.array([s_end - d]))[0]
        nrm = _seam_end._normal(curve, s_end - d)
        depths.append(_seam_end._depth_at(grey, p, nrm, hw))
        lv = _plate_levels(grey, p, nrm, hw)
        if lv is not None:
            levels.append(lv)
    depth = float(np.nanmedian(depths)) if np.isfinite(depths).any() else float("nan")
    if not np.isfinite(depth) or depth <= 0 or len(levels) < 3:
        return None
    return depth, np.median(np.array(levels), axis=0)


@dataclass(frozen=True)
class WalkStart:
    """Where a walk across a tack starts: the ridge's end ``p_end`` with the seam's direction ``u``
    and normal ``nrm`` there, the open band's depth and the plates' levels inside, and how far
    the plates' levels may stray from those (``tolerance``)."""

    p_end: np.ndarray
    u: np.ndarray
    nrm: np.ndarray
    depth0: float
    plate0: np.ndarray
    tolerance: np.ndarray


def walk_start(grey: np.ndarray, curve, s_end: float, hw: float) -> WalkStart | None:
    """The walk's start at the ridge's end ``s_end`` of ``curve`` (oriented outwards), or None when
    the open band inside cannot be measured."""
    ref = _reference(grey, curve, s_end, hw)
    if ref is None:
        return None
    depth0, plate0 = ref
    u = curve.tangent_at(s_end)
    tolerance = np.maximum(PLATE_LEVEL_SHARE * depth0, PLATE_LEVEL_REL * plate0)
    return WalkStart(curve.point_at(np.array([s_end]))[0], u, np.array([-u[1], u[0]]), depth0, plate0, tolerance)


def bridge_tack(grey: np.ndarray, curve, s_end: float, hw: float) -> TackBridge | None:
    """Walk from the ridge's end ``s_end`` along ``curve`` (oriented outwards) across an
    interruption of the band (a tack) to the open seam beyond it; None when the band does not
    resume within TACK_MAX_PX, the plates beside do not go on, or it resumes for too short."""
    start = walk_start(grey, curve, s_end, hw)
    if start is None:
        return None
    p_end, u, nrm, plate0, tolerance = start.p_end, start.u, start.nrm, start.plate0, start.tolerance
    keep = RESUME_DEPTH_SHARE * start.depth0
    found, d, miss, gap_from = [], STEP_PX, 0.0, None
    while d <= TACK_MAX_PX + 40.0:
        p = p_end + d * u
        depth = _seam_end._depth_at(grey, p, nrm, hw)
        levels = _plate_levels(grey, p, nrm, hw)
        if not np.isfinite(depth) or levels is None:
            return None
        if gap_from is None:  # the ridge's own last px, then the interruption begins
            if depth < keep:
                gap_from = d
        elif not found:
            if np.any(np.abs(levels - plate0) > tolerance) or d - gap_from > TACK_MAX_PX:
                return None  # the plates end before the band resumes: no tack, the end is here
            if depth >= keep:
                found.append(p)
        elif depth >= keep:
            found.append(p)
            miss = 0.0
        else:
            miss += STEP_PX
            if miss > OPEN_BREAK_PX:
                break
        d += STEP_PX
    gap = float((found[0] - p_end) @ u) - gap_from if found else 0.0
    if len(found) * STEP_PX < MIN_OPEN_PX or gap < MIN_GAP_PX:
        return None  # nothing resumed, or no interruption
    return TackBridge(np.array(found), p_end + gap_from * u, found[0], gap)


def end_beyond_tack(grey: np.ndarray, seam, at_hi: bool, settings, edges, cache):
    """The seam end at ``at_hi`` located beyond a tack (:func:`bridge_tack`): (end, the seam with
    the open stretch's points added), or None when there is no tack to bridge or the end
    located beyond it is not confident."""
    return end_beyond(bridge_tack, grey, seam, at_hi, settings, edges, cache)


def end_beyond(bridge_of, grey: np.ndarray, seam, at_hi: bool, settings, edges, cache):
    """The seam end at ``at_hi`` located beyond the tack that ``bridge_of(grey, curve, s_end,
    half_width)`` bridges (a TackBridge, or None): (end, the seam with the open stretch's points
    added), or None when there is none or the end located beyond it is not confident."""
    from .end import _end_curve, _locate_end

    cv, s_end, _ = _end_curve(seam, at_hi)
    bridge = bridge_of(grey, cv, s_end, seam.half_width)
    if bridge is None:
        return None
    longer = seam.extended(bridge.points, at_hi)
    end = _locate_end(grey, grey, edges, cache, longer, at_hi, settings, tack_span=(bridge.tack_from, bridge.band_from))
    if not end.ok or end.confidence < settings.min_confidence:
        return None
    return end, longer
