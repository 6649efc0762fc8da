"""The plates' top-edge step at the seam (the ``jog``) measured along the coarse boundary's direction.

A butt joint's two plates end on one line; a lap's upper plate (a tee's web) ends on a line
parallel to the lower plate's, displaced along the seam by the step. The sub-pixel fits
(:func:`swpd.vision.end._refine_end`) fit each side's top edge line over ~12 px beside the band
and extrapolate it to the seam's centre line, ~9 px from the samples' middle: a slope error of
0.1 there (a few degrees: plate texture, a table's blotches or gradient beside the edge) moves
each side's line ~0.9 px along the seam at the centre line, and when both sides' slopes err the
same way (one texture, one gradient) the two lines cross the seam ~2 px apart - a "step" the
image does not have (outside rendered case_001: the truth's corners on one line, a fitted jog of
2.0 px, both slopes 0.75 where the edge's is 0.85).

The coarse boundary (the Canny chain crossing the corridor, fitted over up to 30 px) gives each
side's direction from a longer stretch. Held at that direction, each side's fit still measures
its line's offset along the seam where its samples are; two parallel lines displaced by a real
step (a lap, a tee, staggered plate ends) keep their offset, two pieces of one line do not. The
smaller of the two jogs is the joint's: it is taken only when the free fits see a step (the
second fit costs ~1 ms).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from . import edge_track as _edge_track
from . import occlusion as _occ

#: Measure a step the free fits see again with each line held at its coarse boundary's slope
JOG_AT_COARSE_SLOPE = True
#: The free fits' slope deviations from the coarse lines must explain this share of the jog (case_001:
#: 0.12 and 0.14 over a 9.3 px lever, 2.4 px for a jog of 2.0; a random lap view: 0.04 and 0.04, 0.7
#: px for 1.4)
SLOPE_EXPLAINED_SHARE = 0.8
#: A held fit's residual RMS may exceed the free fit's by this factor
HELD_RMS_RATIO = 1.25
#: ... and its step contrast must be this many times its residual RMS
HELD_MIN_CONTRAST_RMS = 2.0


def jog_at_coarse_slope(edges, sg, tu, vals, across: float, jog_free: float) -> float:
    """The jog of the two sides' top edge lines fitted (single steps) with each held parallel to
    its side's coarse boundary line (``edges``: the end step's top-edge fits, a
    :class:`swpd.vision.end._TopEdgeFits`), when the free fits' slope deviations from the coarse
    lines explain most of ``jog_free`` and both held fits are as good as the free ones
    (:func:`_held_fit_holds`); else, or when larger, ``jog_free``."""
    free, _ = replace(edges, light=True).fit(sg, tu, vals, across)
    if -1 not in free or 1 not in free:
        return jog_free
    # the slopes' deviations from the coarse lines, over the lever from the samples' middle to
    # the seam's centre line, must account for most of the step: a small real step (a lap's
    # left view, 1.4 px) beside slopes within 0.04 of the coarse lines is not their artefact
    lever = edges.edges_off + 0.5 * across
    explained = lever * sum(abs(float(free[side][2].b[1])) for side in (-1, 1))
    if explained < SLOPE_EXPLAINED_SHARE * jog_free:
        return jog_free
    held, _ = replace(edges, light=True, at_coarse_slope=True).fit(sg, tu, vals, across)
    if any(side not in held or not _held_fit_holds(held[side][2], free[side][2]) for side in (-1, 1)):
        return jog_free
    return float(min(jog_free, abs(held[1][0] - held[-1][0])))


def _held_fit_holds(held, free) -> bool:
    """The line held at the coarse direction fits the side's edge about as well as the free one
    (HELD_RMS_RATIO) and is an edge (HELD_MIN_CONTRAST_RMS): where the coarse line is the other
    side's (one side's chain crossed the corridor) and this side's edge lies stepped beyond the
    fit's window, the held fit finds no edge (a real photograph's staggered plates: contrast 3.6
    at a residual of 3.3; case_001: 24-55 at 5-8, residuals 6-13 % above the free fits')."""
    return held.rms <= HELD_RMS_RATIO * free.rms and held.contrast >= HELD_MIN_CONTRAST_RMS * held.rms


#: A walk that sees an occluder along the fitted line is walked again along the coarse
#: boundary's direction (only then): the fitted line's slope error drifts the walk off the
#: plate's edge over its 320 px (case_001: 3.3 deg, a "corner" 56 px up the edge and the edge
#: itself beyond it taken for an occluder's silhouette)
WALK_COARSE_DIRECTION = True
#: ... and that walk's verdict is taken only when it stays on the plate this many samples (2 px
#: each) longer before the plate's corner: the fitted walk's corner was its drift off the edge
#: (case_001: 28 -> 48 samples). Past the same corner the two walks are two looks at one tail, and
#: the more lenient is no evidence (a real photograph's wrong line: 41 / 45 samples, 0.05 / 0.81)
COARSE_WALK_GAIN_SAMPLES = 10


def coarse_directions(beta: dict, u, nrm) -> dict:
    """Per side, the coarse boundary line's direction away from the seam (``beta``: side ->
    (beta0, beta1), sigma = beta0 + beta1 tau in the local frame of axes ``u``, ``nrm``)."""
    out = {}
    for side, (_b0, b1) in beta.items():
        d = b1 * u + nrm
        out[side] = side * d / float((d @ d) ** 0.5)
    return out


def _corner_sample(grey_f: np.ndarray, corner, bdir, u_out) -> int | None:
    """How many samples the occlusion walk from ``corner`` along ``bdir`` stays on the plate
    (:func:`swpd.vision.occlusion._plate_corner_index` on its samples inside the boundary), or
    None when it does not leave it inside the image."""
    h, w = grey_f.shape
    dist = np.arange(4.0, _occ.OCCLUSION_WALK_PX, 2.0)
    line = np.asarray(corner)[None, :] + dist[:, None] * np.asarray(bdir)[None, :]
    inside, outside = line - 4.0 * u_out, line + 10.0 * u_out
    n_ok = _edge_track.inside_count(grey_f.shape, inside, outside)
    if n_ok < 12:
        return None
    vin = _edge_track.smoothed_levels(grey_f, inside[:n_ok])
    vout = _edge_track.smoothed_levels(grey_f, outside[:n_ok])
    plate, beyond = float(np.median(vin[:5])), float(np.median(vout[:5]))
    return _occ._plate_corner_index(vin, plate, 0.5 * (plate + beyond))


def occlusion_walks(walk, grey_f, corner, directions, u_out) -> float:
    """The occlusion factor of the walk from ``corner`` along the first of ``directions`` (the
    fitted top edge line's); when that sees an occluder, the walk along the second (the coarse
    boundary's; None: none) replaces it if it is more lenient and stays on the plate's edge
    COARSE_WALK_GAIN_SAMPLES longer. ``walk`` is the occlusion test
    (:func:`swpd.vision.occlusion._boundary_ends_at_plate`)."""
    fitted, coarse = directions
    verdict = walk(grey_f, corner, fitted, u_out)
    if verdict >= 0.5 or not WALK_COARSE_DIRECTION or coarse is None:
        return verdict
    again = walk(grey_f, corner, coarse, u_out)
    if again <= verdict:
        return verdict
    on_fitted, on_coarse = _corner_sample(grey_f, corner, fitted, u_out), _corner_sample(grey_f, corner, coarse, u_out)
    if on_fitted is not None and on_coarse is not None and on_coarse >= on_fitted + COARSE_WALK_GAIN_SAMPLES:
        return again
    return verdict
