"""Whether the seam's dark band runs on past a located end to the image border.

A seam end is where the dark band stops at the plate's boundary. A dark line that leaves the
frame (a wire, a slot, a seam running out of view) stops only at the image border; the seam
finder's component then ends a few pixels inside it and the sub-pixel step fits, their patch
cut by the frame, can still find a "top edge" there (random cell seed 1079: a wire running out
of the top of the image, "located" 13 px below the border, 550 px from the SWP, its fits as good
as a real end's). The END_BORDER_MARGIN_PX rule of :mod:`.end` catches an end on the border;
this test catches one short of it: between the end and the border the band is still as dark
against the pixels beside it as the seam is before the end.

The depths are the image's own: the band's darkness below the pixels beside it, measured the
same way inside the seam and beyond the end, so the test is independent of the plates'
brightness, the polarity against the table and the contrast.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: only an end whose ray along the seam meets the image border within this many px is tested
#: (the sub-pixel fits' patch reaches 26 px from the end)
BORDER_REACH_PX = 30.0
#: the band beyond the end runs on when its depth is at least this share of the seam's own
RUN_ON_DEPTH_RATIO = 0.5
#: where the seam's own depth is measured: px before the end, along the seam
SEAM_SPAN_PX = (3.0, 15.0)
#: a run-on needs the band beyond the end at this many sample steps at least
MIN_SAMPLES = 3


@dataclass(frozen=True)
class BandRunOn:
    """The band's depth (grey levels below the pixels beside it) before and beyond an end."""

    runs_on: bool
    border_px: float  # distance from the end to the image border along the seam
    seam_depth: float  # median depth inside the seam, before the end
    beyond_depth: float  # median depth between the end and the border (0 when not measured)


def _sample(grey: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Grey values at the nearest pixels of ``pts`` (N, 2), clipped to the image."""
    h, w = grey.shape[:2]
    x = np.clip(np.rint(pts[:, 0]).astype(int), 0, w - 1)
    y = np.clip(np.rint(pts[:, 1]).astype(int), 0, h - 1)
    return grey[y, x].astype(np.float64)


def _depths(grey: np.ndarray, swp, u, nrm, s_values: np.ndarray, half_width: float) -> np.ndarray:
    """At each distance s along the seam from the end: the darkest pixel across the band
    (within half_width + 1 of the centre line) below the mean of the two sides' pixels
    (half_width + 3 .. + 5 off the line)."""
    across = np.arange(-np.ceil(half_width + 1), np.ceil(half_width + 1) + 1)
    side_off = np.array([3.0, 4.0, 5.0]) + half_width
    out = np.empty(len(s_values))
    for i, s in enumerate(s_values):
        c = np.asarray(swp, np.float64) + s * u
        line = _sample(grey, c + across[:, None] * nrm).min()
        sides = [np.median(_sample(grey, c + sd * side_off[:, None] * nrm)) for sd in (-1, 1)]
        out[i] = float(np.mean(sides)) - line
    return out


def _border_distance(shape, swp, u) -> float:
    """Distance from ``swp`` along ``u`` to the image border (inf when u is zero)."""
    h, w = shape[:2]
    dist = np.inf
    for p, d, hi in ((swp[0], u[0], w - 1), (swp[1], u[1], h - 1)):
        if d > 1e-9:
            dist = min(dist, (hi - p) / d)
        elif d < -1e-9:
            dist = min(dist, -p / d)
    return float(dist)


def band_run_on(grey: np.ndarray, swp, u, half_width: float) -> BandRunOn:
    """Does the seam's dark band (half width ``half_width`` px, direction ``u`` along the seam
    outwards, past the end ``swp``) run on to the image border within BORDER_REACH_PX?"""
    u = np.asarray(u, np.float64) / max(float(np.hypot(*u)), 1e-12)
    nrm = np.array([-u[1], u[0]])
    border = _border_distance(grey.shape, swp, u)
    if border > BORDER_REACH_PX:
        return BandRunOn(False, border, 0.0, 0.0)
    seam = _depths(grey, swp, u, nrm, -np.arange(SEAM_SPAN_PX[0], SEAM_SPAN_PX[1] + 1), half_width)
    beyond_s = np.arange(3.0, border)
    if len(beyond_s) < MIN_SAMPLES:
        return BandRunOn(False, border, float(np.median(seam)), 0.0)
    beyond = _depths(grey, swp, u, nrm, beyond_s, half_width)
    seam_depth, beyond_depth = float(np.median(seam)), float(np.median(beyond))
    runs_on = seam_depth > 0 and beyond_depth >= RUN_ON_DEPTH_RATIO * seam_depth
    return BandRunOn(runs_on, border, seam_depth, beyond_depth)
