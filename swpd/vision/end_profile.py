"""The seam's end seen along the seam: where the plates beside it stop.

At a plate's end the plates' top faces stop at the top edge, and the SWP lies on it. Two looks
of a plate's end make the end stage's fits put the top edge short of it, in one view:

- a rounded, defocused edge seen obliquely (random cell 1281, a lap: 5.4 px off at confidence
  0.74): the plate's grey falls to the table's over a ramp several px long, the end face a grey
  strip in it, and the top edge is fitted where the ramp begins;
- a tack at a lap's seam end with the end face seen as a grey strip between the top's grey
  and the table's (random cell 1104, 6.8 px off at 0.90): the top edge fitted where the strip
  begins, the truth past it.

Any symmetric blur (defocus, a rounded edge) leaves a plain step half way between its two
greys at the edge itself. This module reads the grey along the seam's continuation through
the SWP on the plates beside the seam (:mod:`.seam_resumes`' across-profiles, each side on
its own, their mean cancelling a slanted boundary) and measures how far past the SWP they
get half way to the table's grey, relative to their own grey inside and the table's past the
end, so for either polarity and any contrast. Where the end face is seen as a strip beyond
the top's grey (darker than a dark top on a bright table), the top edge is where the strip
begins and the half way point lies past it: such a view is not judged (dev seeds 1120, 1124,
1181 with the plate-region seam search: right answers, the half way point 5-12 px past).

One documented function, :func:`measure_end_profile`, and :func:`refuse_if_ambiguous_end`
(the hook).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from . import fit as _fit
from . import seam_resumes as _resumes

#: The along-seam samples (px from the SWP, outward positive) and their spacing
ALONG_FROM_PX, ALONG_TO_PX, ALONG_STEP_PX = -16.0, 16.0, 0.5
#: The seam's look inside: over this stretch before the SWP (px)
INSIDE_FROM_PX, INSIDE_TO_PX = -16.0, -6.0
#: A side whose grey changes past the SWP by less than this share of the other side's change
#: does not end there (staggered plates, a plate running on): its crossing is not used
SIDE_STEP_SHARE = 0.25
#: A side's grey first going away from the table's by this share of its step is an end face
#: seen darker (brighter) than the top
STRIP_SHARE = 0.15
#: The table's grey: over this many px at the far end of the samples
TABLE_STRETCH_PX = 4.0


@dataclass(frozen=True)
class SideEnd:
    """One side's plate (beside the seam) along the seam past the SWP (px, outward positive)."""

    half_way_px: float      # where its grey is first half way from its level to the table's
    strip: bool             # its grey goes away from the table's first (an end face darker / brighter than the top)


@dataclass(frozen=True)
class EndProfile:
    """The along-seam look at a located seam end (px from the SWP, outward positive)."""

    sides: tuple            # a SideEnd per side that ends here
    depth: float            # the band's depth inside (grey levels)

    @property
    def side_edges_px(self) -> tuple:
        return tuple(sd.half_way_px for sd in self.sides)

    @property
    def plate_edge_px(self) -> float:
        """Where the plates' grey is half way to the table's on the seam: the sides' mean (the
        sides lie symmetric about the seam, so a slanted boundary's crossings average out)."""
        return float(np.mean(self.side_edges_px))

    @property
    def strip(self) -> bool:
        return any(sd.strip for sd in self.sides)


def _first_false(mask: np.ndarray, start: int) -> int:
    """The index of the first False in ``mask`` from ``start`` on (len(mask) when none)."""
    off = np.flatnonzero(~mask[start:])
    return start + int(off[0]) if len(off) else len(mask)


def _half_way(along: np.ndarray, grey: np.ndarray, i0: int, level: float, table: float) -> float:
    """Where ``grey`` (samples at ``along``) first gets half way from ``level`` to ``table``
    past index ``i0``, linearly interpolated between the samples."""
    gone = (level - grey) / (level - table)
    i = min(_first_false(gone < 0.5, i0), len(along) - 1)
    if i == 0 or gone[i] == gone[i - 1]:
        return float(along[i])
    f = (0.5 - gone[i - 1]) / (gone[i] - gone[i - 1])
    return float(along[i - 1] + min(max(f, 0.0), 1.0) * (along[i] - along[i - 1]))


def _side_end(along, g: np.ndarray, i0: int, level: float, table: float) -> SideEnd:
    """One side's SideEnd, its grey ``g`` per along-sample at ``level`` inside, ``table`` past."""
    away = (level - g[i0:]) * np.sign(table - level)     # > 0: the grey going away from the table's
    return SideEnd(_half_way(along, g, i0, level, table), bool(away.max() > STRIP_SHARE * abs(level - table)))


def _side_ends(along, sides: list, inside, i0: int) -> tuple:
    """The SideEnds of the ``sides`` (per side, its grey per along-sample) that end past the
    SWP: those whose grey changes by at least SIDE_STEP_SHARE of the larger change."""
    far = along >= along[-1] - TABLE_STRETCH_PX
    levels = [(_fit.fast_median(g[inside]), _fit.fast_median(g[far])) for g in sides]
    biggest = max(abs(lv - tb) for lv, tb in levels)
    if biggest < 1e-6:
        return ()
    return tuple(_side_end(along, g, i0, lv, tb) for g, (lv, tb) in zip(sides, levels, strict=True)
                 if abs(lv - tb) >= SIDE_STEP_SHARE * biggest)


def measure_end_profile(grey: np.ndarray, swp, seam_px) -> EndProfile | None:
    """The seam's end along the seam at ``swp`` (``seam_px``: the seam's centre line, SWP end
    first, every ~2 px), or None when it cannot be read (the seam too short, the profiles
    leaving the image, no band inside, no side ending)."""
    line = _resumes.continuation(swp, seam_px)
    if line is None:
        return None
    g = grey if grey.ndim == 2 else cv2.cvtColor(grey, cv2.COLOR_BGR2GRAY)
    along = np.arange(ALONG_FROM_PX, ALONG_TO_PX + 1e-9, ALONG_STEP_PX)
    rows = _resumes.across_profiles(g, line, along)
    if rows.min() < 0:
        return None
    mid = _resumes.PROFILE_HALF_PX
    near, far = _resumes.SIDE_NEAR_PX, _resumes.SIDE_FAR_PX
    centre = rows[:, mid - 1: mid + 2].mean(axis=1)
    sides = [_fit.axis_medians(rows[:, mid - far: mid - near + 1], 1),
             _fit.axis_medians(rows[:, mid + near: mid + far + 1], 1)]
    inside = (along >= INSIDE_FROM_PX) & (along <= INSIDE_TO_PX)
    i0 = int(np.flatnonzero(inside)[-1])
    dark_seam = _fit.fast_median(centre[inside]) < _fit.fast_median(sides[0][inside])
    plate = np.minimum(*sides) if dark_seam else np.maximum(*sides)
    depth_along = np.abs(plate - centre)
    depth = _fit.fast_median(depth_along[inside])
    edges = _side_ends(along, sides, inside, i0)
    if depth <= 0 or not edges:
        return None
    return EndProfile(edges, depth)


#: The most (px) the plates' grey may stay above half way to the table's past the SWP. A plate's
#: end blurred by any symmetric blur (defocus, a rounded edge) is half way at its edge, so a SWP
#: this far short of that point was put where the boundary only begins: before a long ramp or a
#: strip of the end face between the top's grey and the table's. Not judged where the end face
#: is seen as a strip darker (brighter) than the top on a brighter (darker) table: the top edge
#: is then where the strip begins, the half way point past it (dev seeds 1000-1299: right
#: answers (< 1 px) <= 1.7 px, answers 5.4-6.8 px off at 3.15-3.46 px)
PLATE_EDGE_MAX_PX = 2.75


def refuse_if_ambiguous_end(det, grey: np.ndarray) -> EndProfile | None:
    """Refuse an ok ``det`` (an :class:`~swpd.vision.swp.ImageDetection`) whose plates beside
    the seam are still far from the table's grey past its SWP: the top edge fitted is not where
    the plates end. Returns the profile measured (None when none was)."""
    if not det.ok or det.swp_px is None or not det.seam_px:
        return None
    prof = measure_end_profile(grey, det.swp_px, det.seam_px)
    if prof is None or prof.strip or prof.plate_edge_px <= PLATE_EDGE_MAX_PX:
        return prof
    det.ok = False
    det.factors["end_profile"] = 0.0
    det.confidence = 0.0
    det.reason = (f"past the SWP found the plates' grey is half way to the table's only {prof.plate_edge_px:.1f} px "
                  "further on along the seam: the boundary fitted is not where the plates end (a long ramp, "
                  "an end face)")
    return prof
