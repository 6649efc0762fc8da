"""A seam end where only one plate ends: a T-junction on a soft ramp.

A butt seam can end where one plate ends and the other runs on past it: a close-up of a short
strip laid beside a longer one, plates staggered by more than the end step's window. The seam's
dark band then stops at the ending plate's top edge; beyond it the ending side is the table
(seen through the gap too), the running side is still plate. The end step (:mod:`.end`) looks
for a boundary crossing the seam corridor as a crisp Canny chain, on both sides, within a few
px of the ridge's end, and a dark, defocused frame shows that edge as a 10-20 px gradient ramp
that no fixed-threshold edge map holds: "no workpiece boundary found".

This is the second chance for that refusal. In a local frame at the ridge's end (sigma along the
seam, outwards; tau across it) a blurred step along sigma, with a blur up to RAMP_MAX_BLUR_PX, is
fitted beside the band on each side over a window scaled to such ramps. The end is one-sided
when exactly one side shows a clear step (against the noise) from plate to a level as dark as
the seam's band (the table), and the other side's plate runs on (its own step a small share of
that). The SWP is where the band's centre line meets the ending plate's edge line at the ramp's
middle: the half-way level of the local step (its plate level fitted with a shading slope, so
the plate's slow fall-off towards a dim edge does not move it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from . import confidence as _conf
from . import fit as _fit
from . import stepfit
from .frames import _local, _pixels_box

#: The ramp's blur (sigma, px) is fitted up to this: a defocused or rounded edge in a dark frame
#: (real close-ups: ramps 10-20 px wide, sigma ~3-6)
RAMP_MAX_BLUR_PX = 14.0
#: The step is fitted over this many px on each side of the ridge's end along the seam ...
ALONG_PX = 36.0
#: ... and over this many px across, beside the band
ACROSS_PX = 36.0
#: ... starting this far (px) beyond the band's half width (clear of the band's own edges)
BAND_CLEARANCE_PX = 3.0
#: Start positions (px, along the seam from the ridge's end) of the step fit
STEP_STARTS = (-18.0, -8.0, 0.0, 8.0, 18.0)
#: The ending side's step must reach this many noise sigmas ...
MIN_STEP_NOISE = 4.0
#: ... the running plate past the edge line at least this share of its level before it (both
#: above the seam band's level)
MIN_RUNNING_SHARE = 0.5
#: ... and the level beyond the edge lie within this share of the plate-to-band contrast of the
#: band's level (beyond a plate's end lies the table, which the gap shows too)
MAX_BEYOND_SHARE = 0.25
#: The edge crosses the seam at most this steeply (|d sigma / d tau|: 1 = 45 deg off square)
MAX_EDGE_SLOPE = 1.0
#: The ridge's end lies within this many px of the fitted edge (the band reaches the plate's end)
MAX_RIDGE_GAP_PX = 24.0
#: Edges crisper than this (blur sigma, px) are the end step's (its Canny boundary): one it
#: missed is at a place its corridor rejects (a wedge-shaped gap opening at a staggered end, a
#: tab), where this model's SWP was 5-12 px from the plate's corner on the real overviews
MIN_RAMP_BLUR_PX = 1.5
#: ``ramp``: exp(-(blur / RAMP_BLUR_SCALE_PX)^2). Where on a ramp of blur b the plate's corner
#: is seen (by a labeller, and so by a welder checking it) scatters by ~+-0.8 b about its middle
#: (real close-ups, b ~9-11 px: -7..+12 px along the seam). With ``one_sided`` the confidence
#: falls below 0.5 from b ~7 px: there that scatter exceeds an 8 px tolerance
RAMP_BLUR_SCALE_PX = 11.0


@dataclass(frozen=True)
class SideStep:
    """A step along the seam fitted beside the band on one side: the edge line sigma = c0 + c1 tau
    (tau measured from the band's centre line, positive into this side), the plate level before it
    (``level_in``, at the edge), the level beyond it, the blur, the residual RMS."""

    side: int
    c0: float
    c1: float
    level_in: float
    level_out: float
    blur: float
    rms: float

    @property
    def contrast(self) -> float:
        return abs(self.level_in - self.level_out)


@dataclass(frozen=True)
class OneSidedEnd:
    """A located one-sided seam end: the SWP, the ending side and the factors of its confidence."""

    swp: np.ndarray
    corner: np.ndarray
    side: int
    edge: SideStep
    running: SideStep
    band_level: float
    noise: float
    factors: dict

    @property
    def confidence(self) -> float:
        return float(math.prod(self.factors.values()))


@dataclass(frozen=True)
class _Frame:
    """Pixels around the ridge's end in its local frame (sigma outwards, tau across from the band centre)."""

    sg: np.ndarray
    tau: np.ndarray
    vals: np.ndarray


def _frame(grey: np.ndarray, curve, s_end: float) -> _Frame | None:
    e = curve.point_at(np.array([s_end]))[0]
    u = curve.tangent_at(s_end)
    nrm = np.array([-u[1], u[0]])
    box = _pixels_box(grey.shape, e, ALONG_PX + ACROSS_PX)
    if box is None:
        return None
    x0, y0, x1, y1, xx, yy = box
    sg, tu = _local(np.stack([xx, yy], 1), e, u, nrm)
    # across from the ridge's centre line, extrapolated on beyond its end
    off = curve.t_at(s_end + sg) - curve.t_at(s_end)
    return _Frame(sg, tu - off, grey[y0:y1, x0:x1].ravel().astype(np.float64))


def fit_side_step(fr: _Frame, side: int, half_width: float) -> SideStep | None:
    """The blurred step along the seam beside the band on ``side`` (best of STEP_STARTS)."""
    tau = fr.tau * side
    m = (tau >= half_width + BAND_CLEARANCE_PX) & (tau <= half_width + BAND_CLEARANCE_PX + ACROSS_PX)
    m &= np.abs(fr.sg) <= ALONG_PX
    if np.count_nonzero(m) < 200:
        return None
    s, t, v = fr.sg[m], tau[m], fr.vals[m]
    best = None
    for c00 in STEP_STARTS:
        inner, outer = v[s < c00 - 3], v[s > c00 + 3]
        if len(inner) < 20 or len(outer) < 20:
            continue
        p0 = [_fit.fast_median(inner), _fit.fast_median(outer), 3.0, c00, 0.0, 0.0, 0.0]
        # the plate's level may fall off towards the edge (shading, a rounded edge): a slope
        # there; the far level flat
        lo = [-50, -50, 0.5, -ALONG_PX + 4, -MAX_EDGE_SLOPE - 0.5, -2.0, 0.0]
        hi = [320, 320, RAMP_MAX_BLUR_PX, ALONG_PX - 4, MAX_EDGE_SLOPE + 0.5, 2.0, 0.0]
        p, cost = stepfit.fit(stepfit.MODEL_STEP, p0, lo, hi, s, t, v, iterations=30)
        if np.all(np.isfinite(p)) and (best is None or cost < best[1]):
            best = (p, cost)
    if best is None:
        return None
    p, cost = best
    return SideStep(side, float(p[3]), float(p[4]), float(p[0]), float(p[1]), float(p[2]), math.sqrt(cost / len(v)))


def running_side_step(fr: _Frame, half_width: float, edge: SideStep) -> SideStep | None:
    """The step the running plate shows on the ending plate's edge line (its position and blur
    fixed to the ending side's), each level with its own slope along the seam (the running
    plate's shading): a plate that runs on shows none; one that ends there too shows its own edge."""
    side = -edge.side
    tau = fr.tau * side
    m = (tau >= half_width + BAND_CLEARANCE_PX) & (tau <= half_width + BAND_CLEARANCE_PX + ACROSS_PX)
    m &= np.abs(fr.sg) <= ALONG_PX
    s, t, v = fr.sg[m], -tau[m], fr.vals[m]  # -tau: the ending side's tau, which the line is in
    inner, outer = v[s < edge.c0 - 3], v[s > edge.c0 + 3]
    if len(inner) < 20 or len(outer) < 20:
        return None
    p0 = [_fit.fast_median(inner), _fit.fast_median(outer), edge.blur, edge.c0, edge.c1, 0.0, 0.0]
    lo = [-50, -50, edge.blur, edge.c0, edge.c1, -2.0, -2.0]
    hi = [320, 320, edge.blur, edge.c0, edge.c1, 2.0, 2.0]
    p, cost = stepfit.fit(stepfit.MODEL_STEP, p0, lo, hi, s, t, v, iterations=20)
    if not np.all(np.isfinite(p)):
        return None
    return SideStep(side, edge.c0, edge.c1, float(p[0]), float(p[1]), edge.blur, math.sqrt(cost / len(v)))


def _band_level(fr: _Frame, half_width: float, edge: SideStep) -> float:
    """The seam band's grey level before the edge (its darkest third's median)."""
    m = (np.abs(fr.tau) <= max(half_width - 1.0, 1.0)) & (fr.sg < edge.c0 - 2 * edge.blur - 2) & (fr.sg > -ALONG_PX)
    v = fr.vals[m]
    if len(v) < 20:
        return float("nan")
    return float(_fit.fast_quantile(v, 33))


def _plate_level(fr: _Frame, half_width: float, edge: SideStep) -> float:
    """The ending plate's grey level before its edge's ramp (the median of its strip there)."""
    tau = fr.tau * edge.side
    m = (tau >= half_width + BAND_CLEARANCE_PX) & (tau <= half_width + BAND_CLEARANCE_PX + ACROSS_PX)
    m &= (fr.sg < edge.c0 - 2 * edge.blur) & (fr.sg > -ALONG_PX)
    v = fr.vals[m]
    return float(_fit.fast_median(v)) if len(v) >= 20 else float("nan")


def _noise(fr: _Frame) -> float:
    d = np.diff(fr.vals)
    return float(1.4826 * _fit.fast_median(np.abs(d - _fit.fast_median(d))) / math.sqrt(2)) + 0.5


def _ending_side(steps: dict, noise: float) -> int:
    """The one side whose step is clear (against the noise) and crosses the seam, else 0."""
    sides = [sd for sd in (-1, 1) if steps.get(sd) is not None and steps[sd].contrast >= MIN_STEP_NOISE * noise
             and abs(steps[sd].c1) <= MAX_EDGE_SLOPE]
    return sides[0] if len(sides) == 1 else 0


def _not_a_t_junction(edge: SideStep, running: SideStep | None, band: float, plate: float, noise: float) -> str:
    """Why the levels are not those of one plate ending beside a running one ("" when they are):
    a seam band before the edge, as dark as the table beyond the ending plate (the gap shows the
    table), and past the edge line the running plate still plate."""
    if not (math.isfinite(band) and math.isfinite(plate)) or abs(plate - band) < MIN_STEP_NOISE * noise:
        return "one-sided end: no seam band before the edge"
    polarity = math.copysign(1.0, plate - band)
    if (edge.level_out - band) * polarity > MAX_BEYOND_SHARE * abs(plate - band):
        return "one-sided end: beyond the edge is not as dark as the seam (not the table)"
    if running is None:
        return "one-sided end: the other plate's side cannot be fitted"
    # most of its level above the band's on both sides of the line (a lit plate's shading
    # changes it gradually only)
    before, past = (running.level_in - band) * polarity, (running.level_out - band) * polarity
    if before < MIN_STEP_NOISE * noise or past < MIN_RUNNING_SHARE * before:
        return "one-sided end: the other plate does not run on past the edge"
    return ""


def locate_one_sided_end(grey: np.ndarray, curve, s_end: float, half_width: float) -> OneSidedEnd | str:
    """The one-sided end of the seam whose local curve ``curve`` (oriented outwards) ends at
    ``s_end``; the reason as a string when the end is not one (or not clearly one)."""
    fr = _frame(grey, curve, s_end)
    if fr is None:
        return "one-sided end: outside the image"
    noise = _noise(fr)
    steps = {sd: fit_side_step(fr, sd, half_width) for sd in (-1, 1)}
    side = _ending_side(steps, noise)
    if not side:
        return "one-sided end: no single plate edge across the seam"
    edge = steps[side]
    if abs(edge.c0) > MAX_RIDGE_GAP_PX:
        return "one-sided end: the edge does not cross the seam at its end"
    if edge.blur < MIN_RAMP_BLUR_PX:
        return "one-sided end: a crisp edge the end step did not take for the boundary"
    running = running_side_step(fr, half_width, edge)
    band = _band_level(fr, half_width, edge)
    why = _not_a_t_junction(edge, running, band, _plate_level(fr, half_width, edge), noise)
    if why:
        return why
    return _located(curve, s_end, half_width, edge, running, band, noise)


def _located(curve, s_end: float, half_width: float, edge: SideStep, running: SideStep, band: float,
             noise: float) -> OneSidedEnd:
    # the edge line meets the band's centre line (tau = 0) at sigma = c0; the ending plate's
    # corner is where it meets that plate's side of the band
    swp = curve.point_at(np.array([s_end + edge.c0]))[0]
    u = curve.tangent_at(s_end + edge.c0)
    factors = {
        # the residual the plates' own texture (the running plate's, about the same model) does
        # not explain: a dim, defocused frame's blotches are no misfit of the edge
        "fit": _conf.fit_quality(edge.rms, edge.contrast, _conf.EDGE_FIT_SCALE, max(noise, running.rms)),
        "contrast": float(np.clip(edge.contrast / (MIN_STEP_NOISE * 2 * noise), 0, 1)),
        "one_sided": _conf.ONE_SIDED_BOUNDARY,
        "ramp": float(math.exp(-((edge.blur / RAMP_BLUR_SCALE_PX) ** 2))),
    }
    corner = swp + edge.side * half_width * np.array([-u[1], u[0]])
    return OneSidedEnd(swp, corner, edge.side, edge, running, band, noise, factors)


def one_sided_fallback(grey: np.ndarray, seam, at_hi: bool, settings, refused):
    """The SWP end located as a one-sided end when the end step found no boundary there
    (``refused``, an :class:`swpd.vision.end._End`); kept only when confident, else ``refused``."""
    from .end import _End, _end_curve, _inside_image

    curve, s_end, _ = _end_curve(seam, at_hi)
    found = locate_one_sided_end(grey, curve, s_end, seam.half_width)
    if isinstance(found, str):
        return refused
    if found.confidence < settings.min_confidence:
        weakest = min(found.factors, key=found.factors.get)
        note = (f"; as a one-sided end ({found.swp[0]:.0f}, {found.swp[1]:.0f}) at confidence {found.confidence:.2f} "
                f"({weakest}; edge blur {found.edge.blur:.1f} px)")
        return replace(refused, reason=refused.reason + note)
    x, y = found.swp
    half = int(ALONG_PX)
    window = (max(int(x) - half, 0), max(int(y) - half, 0), min(int(x) + half, grey.shape[1] - 1),
              min(int(y) + half, grey.shape[0] - 1))
    end = _End(True, reason="one-sided seam end: one plate ends, the other runs on (the SWP on one soft edge)",
               initial=found.swp, corners=[found.corner, found.corner], swp=found.swp, pixel_swp=found.swp,
               source="one-sided", window=window, factors=dict(found.factors), confidence=found.confidence)
    return _inside_image(end, grey.shape)
