"""The occlusion walk's line kept on the plate's edge (:mod:`.occlusion`).

The occlusion test walks up to OCCLUSION_WALK_PX along the boundary line fitted at the seam end
over ~12 px. A slope error of 1-1.5 deg there (plate texture beside the edge, a soft edge) moves
the extrapolated line 4-6 px off the plate's edge 170-250 px on: its samples "inside" the plate
then cross the edge gradually, the walk takes that for the plate's corner, and the edge it still
sees on the line beyond for an occluder's silhouette (outside rendered pairs: clean plates on
blotchy tables refused at occlusion 0.05-0.33). Here the line is moved across onto the edge
wherever the edge is seen (a step from the plate's level to the level beyond across a short
profile), and extrapolated from the last stretch where it was seen beyond that (past the plate's
corner, where an occluder's silhouette would have to be on the line).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The across profile (px, along the seam's outward direction) on which the edge is looked for
TRACK_HALF_WIDTH_PX = 6.0
#: An edge is seen on a profile whose inner and outer ends are within this share of the plate's
#: and the beyond's levels
TRACK_LEVEL_SHARE = 0.3
#: The edge is followed until this many samples in a row do not see it (the plate's corner)
TRACK_LOST_SAMPLES = 3
#: Running median (samples) over the edge's offsets: texture moves single profiles
TRACK_SMOOTH_SAMPLES = 7
#: The line is corrected only when the edge was seen over at least this many samples (2 px
#: each); past the last one the offset is extrapolated along the line fitted to the seen ones
TRACK_SLOPE_SAMPLES = 40
#: The largest direction error of the fitted line that is corrected: 3 deg (per 2 px sample);
#: the outside pairs' clean plates drifted 1.4-2.4 deg. A steeper edge is another edge (a streak
#: of the table, a neighbouring object), not the line's
TRACK_MAX_SLOPE_PER_SAMPLE = 2.0 * math.tan(math.radians(3.0))
#: Passes of the tracking (each centres its profiles on the line the previous one fitted)
TRACK_PASSES = 3


@dataclass
class TrackedLine:
    """The walk's sample points moved onto the edge, and how many of them saw it."""

    points: np.ndarray  # (n, 2) image points
    seen: int  # the first ``seen`` samples are on the edge; the rest extrapolate it


def _edge_offsets(grey_f: np.ndarray, line: np.ndarray, u_out: np.ndarray, plate: float, beyond: float):
    """Per sample of ``line``: the edge's offset along ``u_out`` and whether the edge is seen."""
    h, w = grey_f.shape
    offs = np.arange(-TRACK_HALF_WIDTH_PX, TRACK_HALF_WIDTH_PX + 0.5, 1.0)
    pts = np.rint(line[:, None, :] + offs[None, :, None] * u_out[None, None, :]).astype(int)
    inside = np.all((pts >= 0) & (pts <= np.array([w - 1, h - 1])), axis=(1, 2))
    pts = np.minimum(np.maximum(pts, 0), np.array([w - 1, h - 1]))  # (np.clip's values)
    p = (grey_f[pts[..., 1], pts[..., 0]].astype(np.float64) - plate) / (beyond - plate)
    seen = inside & (p[:, :3].mean(1) < TRACK_LEVEL_SHARE) & (p[:, -3:].mean(1) > 1.0 - TRACK_LEVEL_SHARE)
    # a step's position from the area under its normalised profile (0 on the plate, 1 beyond)
    offset = offs[0] + (1.0 - np.clip(p, 0.0, 1.0)).sum(1) - 0.5
    return offset, seen


def track_edge(grey_f: np.ndarray, line: np.ndarray, u_out: np.ndarray, plate: float, beyond: float) -> TrackedLine:
    """``line`` (the walk's samples, 2 px apart, from the seam end outwards) moved along ``u_out``
    onto the plate's edge where it is seen, extrapolated past where it is last seen.

    The profiles are centred on the previous pass's line (TRACK_PASSES passes): a drift larger
    than the profile's half width is followed as the seen stretch grows."""
    best = TrackedLine(line, 0)
    centre = line
    for _ in range(TRACK_PASSES):
        offset, n_seen, seen = _seen_stretch(grey_f, centre, u_out, plate, beyond)
        if n_seen < TRACK_SLOPE_SAMPLES or n_seen <= best.seen:
            break
        # the drift's slope from the whole stretch where the edge was seen (a short one's slope
        # is texture: extrapolated 150 px on it moved the line off a clean edge)
        idx = np.arange(len(line), dtype=np.float64)
        good = seen[:n_seen]
        slope, intercept = np.polyfit(idx[:n_seen][good], offset[:n_seen][good], 1)
        if abs(slope) > TRACK_MAX_SLOPE_PER_SAMPLE:
            return TrackedLine(line, 0)  # not the line's drift: another edge (table streaks) followed
        full = np.concatenate([_running_median(offset[:n_seen], good), intercept + slope * idx[n_seen:]])
        best = TrackedLine(centre + full[:, None] * u_out[None, :], n_seen)
        # the next pass's profiles are centred on the fitted line (not on single samples' noise)
        centre = centre + (intercept + slope * idx)[:, None] * u_out[None, :]
    return best


def _seen_stretch(grey_f, centre, u_out, plate, beyond):
    """The edge's offsets from ``centre``, how many leading samples see it (until
    TRACK_LOST_SAMPLES in a row do not), and the per-sample seen flags."""
    offset, seen = _edge_offsets(grey_f, centre, u_out, plate, beyond)
    lost = np.convolve(~seen, np.ones(TRACK_LOST_SAMPLES), mode="valid") >= TRACK_LOST_SAMPLES
    n_seen = int(np.argmax(lost)) if lost.any() else len(centre)
    return offset, n_seen, seen


def _running_median(offset: np.ndarray, good: np.ndarray) -> np.ndarray:
    """TRACK_SMOOTH_SAMPLES running median of ``offset`` over the ``good`` samples (0 where none)."""
    k = TRACK_SMOOTH_SAMPLES // 2
    o = np.where(good, offset, np.nan)
    padded = np.concatenate([np.full(k, np.nan), o, np.full(k, np.nan)])
    # each window sorted (its unseen samples, NaN, last) and its seen samples' middle taken: the
    # values of np.nanmedian over the windows, without its per-row masked-array path (~10x slower)
    windows = np.sort(np.lib.stride_tricks.sliding_window_view(padded, TRACK_SMOOTH_SAMPLES), axis=1)
    seen = np.count_nonzero(~np.isnan(windows), axis=1)
    rows = np.arange(len(windows))
    lo = windows[rows, np.maximum((seen - 1) // 2, 0)]
    hi = windows[rows, seen // 2]
    return np.where(seen > 0, (lo + hi) / 2, 0.0)  # (a window of unseen samples only: 0)


def inside_count(shape, *point_sets: np.ndarray) -> int:
    """How many leading samples lie inside an image of ``shape`` in every one of ``point_sets``."""
    h, w = shape[:2]
    ok = np.ones(len(point_sets[0]), bool)
    for pts in point_sets:
        ok &= np.all((pts >= 0) & (pts <= np.array([w - 1, h - 1])), axis=1)
    return int(np.argmin(ok)) if not ok.all() else len(ok)



def smoothed_levels(grey_f: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The grey levels at ``points`` (rounded to pixels), a 3-sample running mean (edge padded)."""
    ij = np.rint(points).astype(int)
    v = grey_f[ij[:, 1], ij[:, 0]].astype(np.float64)
    return np.convolve(np.concatenate((v[:1], v, v[-1:])), np.ones(3) / 3, mode="valid")
