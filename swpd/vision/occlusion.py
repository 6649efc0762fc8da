"""The ``occlusion`` factor: is the boundary found at a seam end a plate edge or an occluder's?

A plate's top edge ends at the plate's corner; an occluder's silhouette (a torch, a wire) runs
on over the table. The test walks along the boundary line away from the seam.
"""

from __future__ import annotations

import numpy as np

from . import edge_track as _edge_track
from . import fit as _fit
from . import silhouette as _silhouette

#: How far (px) along the boundary from the SWP the occlusion test looks for the plate's corner
#: (shorter walks accept more shifted views of occluded-s-curve-steel but let confident wrong
#: answers through: 100 px -> 2 of 16 views wrong, 140 -> 1, 200 -> 0).
OCCLUSION_WALK_PX = 320.0
#: Judge an occluder by an edge *on* the boundary line past the plate's corner (True), not by
#: any contrast beside it (False, the first version: it refused clear views whose conduit
#: passes near the plate's corner; shifted views of occluded-s-curve-steel 44 vs 37 of 64 found).
LOCAL_OCCLUSION_TEST = True
#: The walk has passed the plate's corner where the samples inside the boundary leave the plate
#: for good: this many samples (2 px each) in a row on the table's side of the plate / table
#: midpoint. A textured plate (blotches, mill scale, a brushed highlight) dips below the midpoint
#: for several px (outside rendered pairs: 12 px on a blotchy plate, which made the walk see a
#: "corner" in mid-plate and the plate beyond it for an occluder); the first version took the
#: first sample off the plate.
CORNER_RUN_SAMPLES = 10
#: A walk that sees an occluder is walked again along the boundary line moved onto the plate's
#: edge where it is seen (:mod:`.edge_track`): the straight line fitted at the seam end moves off
#: the edge by its direction error (only then: the tracking costs ~2 ms a walk)
TRACK_EDGE = True
#: A dark line that passes under an object (a fixture slot under a plate) ends at the object's
#: edge as a seam ends at the plate's: there the region *beyond* that edge is the one that ends
#: along it (the object's corner; past it the samples beyond take the level beside the line),
#: where past a plate's corner the samples beside the line take the table's level beyond. A
#: synthetic slotted table (a slot from the image border under a dark plate) was located at the
#: slot's end at confidence 0.91 without this test.
COVERED_LINE_TEST = True
COVERED_LINE_FACTOR = 0.05
#: ... the samples beyond "at the level beside the line": within this share of the contrast (a
#: blotchy table's bright patches cross the midpoint beyond a plate's edge for 20 px and more)
COVERED_LEVEL_SHARE = 0.2
#: ... reached within this many samples (2 px each) from the beyond's level
COVERED_STEP_SAMPLES = 4
#: Only a crisp edge on the line past the corner is an occluder's silhouette: a ramp (a table's
#: shading or broad streak along the line) is not (:mod:`.silhouette`)
CRISP_SILHOUETTE_TEST = True


def _plate_corner_index(vin: np.ndarray, plate: float, mid: float) -> int | None:
    """The first walk sample of a run of CORNER_RUN_SAMPLES off the plate, or None."""
    off = (np.sign(vin - mid) != np.sign(plate - mid)).astype(np.int64)
    if len(off) < CORNER_RUN_SAMPLES:
        return None
    runs = np.convolve(off, np.ones(CORNER_RUN_SAMPLES, np.int64), mode="valid")
    starts = np.flatnonzero(runs == CORNER_RUN_SAMPLES)
    return int(starts[0]) if len(starts) else None

def _covered_index(vin: np.ndarray, vout: np.ndarray, plate: float, beyond: float) -> int | None:
    """The first walk sample of a run of CORNER_RUN_SAMPLES where the samples beyond the boundary
    are at the level beside the line (within COVERED_LEVEL_SHARE of the contrast) and those
    beside it still are too: the region beyond has ended, the one beside the line goes on."""
    tol = COVERED_LEVEL_SHARE * abs(plate - beyond)
    both = ((np.abs(vout - plate) < tol) & (np.abs(vin - plate) < tol)).astype(np.int64)
    if len(both) < CORNER_RUN_SAMPLES:
        return None
    runs = np.convolve(both, np.ones(CORNER_RUN_SAMPLES, np.int64), mode="valid")
    # an object's corner is crossed abruptly: a few samples before the run, the samples beyond
    # are still at the beyond's level (a table's shading drifts there over 100 px and more)
    for start in np.flatnonzero(runs == CORNER_RUN_SAMPLES):
        before = vout[max(start - COVERED_STEP_SAMPLES, 0) : max(start - 1, 0)]
        if len(before) and float(np.median(np.abs(before - beyond))) < tol:
            return int(start)
    return None


def _boundary_ends_at_plate(grey_f: np.ndarray, corner: np.ndarray, bdir: np.ndarray, u_out: np.ndarray) -> float:
    """1.0 when the boundary found at a seam end is a plate edge, low when it is an occluder's.

    Walks along the boundary line away from the seam, comparing the grey level just inside
    (plate side) with the level beyond (outside). A plate's top edge ends at the plate's corner:
    past it both sides are table and the contrast vanishes. An occluder's silhouette (torch,
    wire) runs on over the table with the same object beyond it, so the contrast persists.
    Inconclusive walks (the line leaves the image first) return 1.0.
    """
    h, w = grey_f.shape
    dist = np.arange(4.0, OCCLUSION_WALK_PX, 2.0)
    line = corner[None, :] + dist[:, None] * bdir[None, :]
    inside = line - 4.0 * u_out
    outside = line + 10.0 * u_out
    lim = np.array([w - 1, h - 1])
    ok = np.all((inside >= 0) & (inside <= lim) & (outside >= 0) & (outside <= lim), axis=1)
    n_ok = int(np.argmin(ok)) if not ok.all() else len(ok)
    if n_ok < 12:
        return 1.0
    ii = np.rint(inside[:n_ok]).astype(int)
    oo = np.rint(outside[:n_ok]).astype(int)
    vin = grey_f[ii[:, 1], ii[:, 0]].astype(np.float64)
    vout = grey_f[oo[:, 1], oo[:, 0]].astype(np.float64)
    k = np.ones(3) / 3
    vin = np.convolve(np.concatenate((vin[:1], vin, vin[-1:])), k, mode="valid")  # edge padding
    vout = np.convolve(np.concatenate((vout[:1], vout, vout[-1:])), k, mode="valid")
    plate = float(_fit.fast_median(vin[:5]))
    beyond = float(_fit.fast_median(vout[:5]))
    contrast = abs(plate - beyond)
    if contrast < 10:
        return 1.0
    verdict = _walk_verdict(grey_f, line, u_out, vin, vout, plate, beyond)
    if verdict < 1.0 and TRACK_EDGE:
        # walked again along the plate's edge as followed: the straight line drifts off it
        tracked = _edge_track.track_edge(grey_f, line[:n_ok], u_out, plate, beyond)
        if tracked.seen:
            line = tracked.points
            inside, outside = line - 4.0 * u_out, line + 10.0 * u_out
            n_ok = _edge_track.inside_count(grey_f.shape, inside, outside)
            vin, vout = (_edge_track.smoothed_levels(grey_f, pts[:n_ok]) for pts in (inside, outside))
            # (it only clears: where it sees more of an occluder, the straight walk's verdict
            # stands - occluded-s-curve-steel: a view at 0.68 went to 0.05, its conduit beside the line)
            verdict = max(verdict, _walk_verdict(grey_f, line, u_out, vin, vout, plate, beyond))
    return verdict


def _walk_verdict(grey_f: np.ndarray, line: np.ndarray, u_out: np.ndarray, vin: np.ndarray, vout: np.ndarray,
                  plate: float, beyond: float) -> float:
    """The occlusion factor from one walk: ``vin`` / ``vout`` the levels beside and beyond the
    boundary at the samples of ``line``; ``plate`` / ``beyond`` their levels at the seam end."""
    h, w = grey_f.shape
    lim = np.array([w - 1, h - 1])
    contrast = abs(plate - beyond)
    corner = _plate_corner_index(vin, plate, 0.5 * (plate + beyond))
    if COVERED_LINE_TEST:
        # the samples beyond the boundary take the level beside the line before (or without) the
        # samples beside it leaving it: the region beyond ends, the one beside the line goes on
        covered = _covered_index(vin, vout, plate, beyond)
        if covered is not None and (corner is None or covered < corner):
            return COVERED_LINE_FACTOR
    if corner is None:
        return 1.0  # the plate goes on to the image border: no evidence either way
    j = corner + 4  # past the plate's corner (+8 px)
    tail_in, tail_out = vin[j : j + 15], vout[j : j + 15]
    if len(tail_in) < 8:
        return 1.0
    if LOCAL_OCCLUSION_TEST:
        # Is the boundary *line itself* still an edge past the corner? An occluder's silhouette
        # runs on straight over the table (an edge right on the line); past a plate's corner the
        # line crosses bare table - an object merely *near* the line (a conduit passing the
        # plate's corner at a few px) is not on it. Lateral offsets allow for the drift of the
        # extrapolated line.
        tail = line[j : j + 15]
        sign = np.sign(beyond - plate)
        best = 0.0
        # the five offsets at once, (5, len(tail)) arrays; out-of-image samples are dropped per offset
        offs = np.array([-4.0, -2.0, 0.0, 2.0, 4.0])[:, None, None]
        a = np.rint(tail[None] + (offs - 2.5) * u_out).astype(int)
        b = np.rint(tail[None] + (offs + 2.5) * u_out).astype(int)
        okk = np.all((a >= 0) & (a <= lim) & (b >= 0) & (b <= lim), axis=2)
        a, b = np.minimum(np.maximum(a, 0), lim), np.minimum(np.maximum(b, 0), lim)  # (np.clip on the int pixels)
        steps = (grey_f[b[..., 1], b[..., 0]].astype(np.float64)
                 - grey_f[a[..., 1], a[..., 0]].astype(np.float64)) * sign
        for ok_k, step in zip(okk, steps, strict=True):
            if ok_k.sum() < 8:
                continue
            best = max(best, float(_fit.fast_median(step[ok_k])))
        rest = min(best, float(_fit.fast_median(np.abs(tail_in - tail_out))))
        if CRISP_SILHOUETTE_TEST:
            rest = min(rest, _silhouette.crisp_step(grey_f, tail, u_out, sign).crisp)
    else:
        rest = float(_fit.fast_median(np.abs(tail_in - tail_out)))
    ratio = rest / contrast
    return float(min(max(1.0 - (ratio - 0.08) / 0.1, 0.05), 1.0))  # np.clip's value
