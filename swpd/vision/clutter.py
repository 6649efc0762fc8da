"""Dark lines that are the fixture table's, not the seam: a periodic family of parallel lines.

A slotted fixture table is a row of dark slots at one pitch (25-80 mm): thin, dark, straight
lines, each as good a "seam" as the real one by depth and length. The frame test of the seam
search (a line running out of the image at both ends) drops the slots that cross the whole
view, but not one cut by the workpiece (it ends at the plate's edge, a "seam end" with a
boundary across it) or one fading out in a dark corner (random cells, dev seeds: 6 of the 9
images with a wrong seam line looked at had taken a slot, on dark, bright and classic tables).

What no seam shows: four or more parallel neighbours at a regular spacing, itself one of
them. A butt joint's seam has at most the two plates' outer edges parallel to it (three lines,
two gaps); a ruler's edges are two more, at their own spacing. So a candidate that is one of
FAMILY_MIN_LINES parallel lines whose consecutive gaps agree within GAP_RATIO_MAX is the
table's, and is not taken for the seam. Perspective makes the slots converge and their gaps grow across the view;
both tolerances allow for the change between neighbours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Lines this parallel (deg) count as one family (perspective fans a slot row by up to ~6 deg per
#: pitch near its vanishing point: seed 1025's right view)
PARALLEL_DEG = 15.0
#: A periodic family has at least this many lines (the candidate one of them) ...
FAMILY_MIN_LINES = 5
#: ... each gap within this ratio of the next (perspective changes a row's gaps by ~5-10 % per
#: pitch; a seam, the plates' outer edges and a ruler's edges rarely line up so)
GAP_RATIO_MAX = 1.3
#: Two pieces of one slot (cut by the workpiece) are one line: offsets closer than this share of
#: the gap, or than MERGE_PX, are merged
MERGE_SHARE = 0.25
MERGE_PX = 4.0
#: ... and a family's lines are alike: widths within this ratio of the candidate's
WIDTH_RATIO_MAX = 2.0


@dataclass(frozen=True)
class LineComponent:
    """The dark-line components' geometry (per label, full-resolution px; index 0 the background)."""

    cx: np.ndarray        # centroid
    cy: np.ndarray
    theta: np.ndarray     # main-axis direction (rad, modulo pi)
    width: np.ndarray     # area over extent
    line_like: np.ndarray  # long and thin enough to be a line at all


def _offsets(lines: LineComponent, i: int) -> np.ndarray:
    """Where the lines parallel to line ``i`` and alike cross its normal through its centroid (px
    along the normal; ``i`` itself: 0). Measured there, not at each line's own centroid: under
    perspective a row's lines converge, and offsets taken at centroids along the row scatter."""
    d = np.abs(np.angle(np.exp(2j * (lines.theta - lines.theta[i])))) / 2
    ratio = lines.width / max(float(lines.width[i]), 1e-6)
    alike = lines.line_like & (d < np.radians(PARALLEL_DEG)) & (ratio < WIDTH_RATIO_MAX) & (ratio > 1 / WIDTH_RATIO_MAX)
    alike[i] = True
    nrm = np.array([-np.sin(lines.theta[i]), np.cos(lines.theta[i])])
    dx, dy = lines.cx[alike] - lines.cx[i], lines.cy[alike] - lines.cy[i]
    ux, uy = np.cos(lines.theta[alike]), np.sin(lines.theta[alike])
    # c_i + t n = c_j + s u_j  ->  t = cross(c_j - c_i, u_j) / cross(n, u_j)  (|cross(n, u_j)| ~ 1: parallel)
    return (dx * uy - dy * ux) / (nrm[0] * uy - nrm[1] * ux)


def _merged(offsets: np.ndarray) -> np.ndarray:
    """Sorted offsets with the pieces of one line (very close offsets) merged."""
    o = np.sort(offsets)
    if len(o) < 2:
        return o
    gaps = np.sort(np.diff(o))
    gap = float(gaps[len(gaps) // 2])   # (the median; np.median costs ~1 ms a call here)
    tol = max(MERGE_PX, MERGE_SHARE * gap)
    keep = [o[0]]
    for v in o[1:]:
        if v - keep[-1] > tol:
            keep.append(v)
    return np.array(keep)


def in_periodic_family(lines: LineComponent, i: int) -> bool:
    """Is line ``i`` one of FAMILY_MIN_LINES or more parallel lines at a regular spacing?"""
    o = _merged(_offsets(lines, i))
    if len(o) < FAMILY_MIN_LINES:
        return False
    k = int(np.argmin(np.abs(o)))   # the candidate's own place in the row
    n = FAMILY_MIN_LINES
    for start in range(max(0, k - n + 1), min(k, len(o) - n) + 1):
        gaps = np.diff(o[start:start + n])
        steps = gaps[1:] / np.maximum(gaps[:-1], 1e-9)
        if gaps.min() > 0 and np.all((steps <= GAP_RATIO_MAX) & (steps >= 1 / GAP_RATIO_MAX)):
            return True
    return False


def drop_periodic(lines: LineComponent, score: np.ndarray, top: int = 5) -> None:
    """Zero the ``score`` (per label, in place) of lines in a periodic family, looking only at
    the best ``top`` candidates, again until none of them is (the rest are never chosen)."""
    if np.count_nonzero(lines.line_like) + 1 < FAMILY_MIN_LINES:
        return   # (no row possible: most views, nothing to pay)
    keep = np.flatnonzero(lines.line_like | (score > 0))   # (the texture specks never count)
    compact = LineComponent(lines.cx[keep], lines.cy[keep], lines.theta[keep], lines.width[keep],
                            lines.line_like[keep])
    place = {int(label): k for k, label in enumerate(keep)}
    checked = np.zeros(len(score), bool)
    while True:
        best = np.argsort(-score)[:top]
        best = best[(score[best] > 0) & ~checked[best]]
        if not len(best):
            return
        for i in best:
            checked[i] = True
            if in_periodic_family(compact, place[int(i)]):
                score[i] = 0
