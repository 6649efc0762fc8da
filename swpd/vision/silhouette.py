"""Is an edge on the boundary line past a plate's corner an occluder's silhouette, or shading?

The occlusion walk (:mod:`.occlusion`) refuses a seam end when, past the plate's corner, the
boundary line itself is still an edge: an occluder's silhouette (a torch, a wire) running on over
the table. A silhouette is as crisp as the plate's own edge - the same optics image both. A
table's shading, a brushed table's broad streak or a soft highlight that happens to lie along the
line is not: it is a ramp over many pixels, whose step over the walk's short baseline is only its
slope (outside rendered pairs: brushed tables, ramps of 40-60 grey over ~15 px lying along the
plate's edge line beyond its corner read as occluders at 0.05; the bench's occluders' silhouettes
rise within 1-2 px like the plate edges).

:func:`crisp_step` measures the part of the line's step that a ramp across the profile does not
explain; the walk compares that (not the raw step) with the plate's contrast.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import fit as _fit

#: The across profile (px along the seam's outward direction) on which the tail's edge is measured;
#: the step is looked for within +-(this - RAMP_HALF_PX) = 7 px of the line, the reach of the walk's
#: own step test (offsets +-4 px, baselines +-2.5 px; at +-5 a random cell's crisp edge at -7 px
#: was missed and a wrong lap answer cleared)
PROFILE_HALF_WIDTH_PX = 14
#: A crisp edge rises within 2 x this many px (a silhouette imaged like the plate's edge: blur <= ~1 px)
CRISP_HALF_PX = 1
#: The ramp that shading makes is the profile's slope over 2 x this many px around the step
RAMP_HALF_PX = 7


@dataclass(frozen=True)
class TailEdge:
    """The edge across the boundary line's tail (past the plate's corner)."""

    #: the largest short-baseline step beyond what the local ramp and the noise explain (grey
    #: levels, signed as the plate's edge: plate to beyond positive)
    crisp: float
    offset_px: float  # where across the line (along ``u_out``) it is


#: The crisp step counts beyond this many sigmas of its own noise (it is the largest of 15
#: positions, so noise alone reaches ~1.5 sigma; a clutter-crossed wrong line of a real photograph
#: kept its occluder verdict only below 2)
NOISE_SIGMAS = 1.0


@dataclass(frozen=True)
class AcrossProfile:
    """The grey levels across a stretch of line, and their noise."""

    levels: np.ndarray  # per 1-px offset along ``u_out``, the median over the stretch's points
    sigma: float  # the noise sigma of one level (the pixel noise over sqrt(n), times the median's 1.25)


def across_profile(grey_f: np.ndarray, points: np.ndarray, u_out: np.ndarray, sign: float) -> AcrossProfile:
    """The median grey level (times ``sign``) over ``points`` at each 1-px offset along ``u_out``
    from -PROFILE_HALF_WIDTH_PX to +PROFILE_HALF_WIDTH_PX (samples outside the image clipped), and
    its noise: the pixel noise's share in a median of that many samples."""
    h, w = grey_f.shape
    lim = np.array([w - 1, h - 1])
    offs = np.arange(-PROFILE_HALF_WIDTH_PX, PROFILE_HALF_WIDTH_PX + 1, 1.0)
    # (np.clip's and np.diff's values below, without their wrappers)
    pts = np.rint(points[:, None, :] + offs[None, :, None] * u_out[None, None, :]).astype(int)
    pts = np.minimum(np.maximum(pts, 0), lim)
    vals = grey_f[pts[..., 1], pts[..., 0]].astype(np.float64) * sign
    levels = _fit.axis_medians(vals, 0)
    # the pixel noise from neighbouring samples along the line (a robust spread of their
    # differences): not the texture's slower variation along it, nor a crossing's few jumps
    d = vals[1:] - vals[:-1] if len(vals) > 1 else np.zeros((1, vals.shape[1]))
    noise = 1.4826 * _fit.fast_median(np.abs(d - _fit.fast_median(d))) / np.sqrt(2.0)
    return AcrossProfile(levels, 1.2533 * noise / np.sqrt(max(len(points), 1)))


def crisp_step(grey_f: np.ndarray, tail: np.ndarray, u_out: np.ndarray, sign: float) -> TailEdge:
    """The crisp part of the edge across ``tail`` (points on the boundary line past the plate's
    corner): per position, the step over 2 x CRISP_HALF_PX px less what the profile's mean slope
    over 2 x RAMP_HALF_PX px around it gives over that baseline; the largest, less its noise floor. ``sign`` orients
    steps as the plate's edge goes (plate to beyond positive)."""
    ap = across_profile(grey_f, tail, u_out, sign)
    prof = ap.levels
    c, r = CRISP_HALF_PX, RAMP_HALF_PX
    i = np.arange(r, len(prof) - r)
    short = prof[i + c] - prof[i - c]
    ramp = (prof[i + r] - prof[i - r]) * c / r
    k = int(np.argmax(short - ramp))
    # (the short step is a difference of two levels: sqrt(2) sigma)
    floor = NOISE_SIGMAS * np.sqrt(2.0) * ap.sigma
    return TailEdge(max(float(short[k] - ramp[k]) - floor, 0.0), float(i[k] - PROFILE_HALF_WIDTH_PX))
