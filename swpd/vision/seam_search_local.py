"""The fallback seam search: the dark line that divides a plate region, against the plate's noise.

The main search (:func:`.seam._find_seam`) thresholds the whole view's ridge map at the larger
of its noise and 0.3 x its deepest line, and weighs its candidates by the brightness beside
them. Where the darkest thing in view is clutter - a slotted table's slots, a dark table, a
torch - or the workpiece is small, dark, defocused or darker than its table, the seam's ridge
falls below that threshold and no line is found at all (random cells, dev seeds: the seam's
ridge 16-51 grey against thresholds of 37-59 set by slots; a plate of grey 55 in an image of
mean 9).

Run only when the main search finds no line, this search looks for the seam where it must
be: inside a plate region (:mod:`.plate_region`: an area of the closing that differs from
the table, either polarity). In each region the ridge map is thresholded against the region's
own ridge statistics (the plate's texture), and a candidate line must

- be long and thin, as in the main search, and deep against the region's noise;
- have the region on both sides (a dark line along a plate's outline has the table on one);
- divide the region into two wide parts (each reaching PLATE_WIDTH_SHARE of the line's
  length across it) and run over at least SPAN_SHARE of the region's chord along the line (a
  butt joint's seam runs from the workpiece's outline to its outline, or out of the image; a
  scratch, a rust streak or a mark on a plate does not);
- not run out of the image at both ends, nor be one of a periodic row of parallel lines (a
  ruler's ticks where the ruler touches the plates: :mod:`.clutter`).

A slot, a wire or a streak of texture lies on the table on the closing (the closing fills
it to the table's level), in no region: it can never be the seam here.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..config import VisionSettings
from . import clutter as _clutter
from . import fit as _fit
from . import plate_region as _plate_region
from . import seam as _seam

#: A seam's line runs over at least this share of its plate region's chord along the line
SPAN_SHARE = 0.6
#: A seam's mean ridge exceeds the region's ridge median by this many sigmas (MAD-based; the
#: main search: 6 MADs of the whole view, the retried lines and the thin-line pass 4) and by at
#: least MIN_DEPTH grey levels. The region's spread is the plate's texture alone: a dark plate's
#: seam, 30 % below the plate's level, is 4-5 sigmas deep (random cells 1013, 1014)
REGION_DEPTH_MAD = 4.0
MIN_DEPTH = 5.0
#: The region's pixel threshold: this many MADs above its ridge median, at least MIN_STEP grey
PIXEL_MAD = 3.0
MIN_STEP = 3.0
#: A seam has its region on both sides: at SIDE_PX (half-resolution px) across the line, on both
#: sides, for this share of its pixels (a plate's outline - a burr's or a shadow's dark line along
#: the plate's edge - has the table on one side)
BOTH_SIDES_SHARE = 0.8
SIDE_PX = 4.0
#: ... and each plate is wide: the region reaches at least this share of the line's length across
#: it on both sides (two plates of a butt joint, 0.12 for long 60 mm strips joined over 500 mm;
#: a ruler's printed line along its middle, 0.03: random cell 1159)
PLATE_WIDTH_SHARE = 0.08
#: The seam's points are its line's pixels at least this share of its depth (90th percentile) deep
LINE_CORE_SHARE = 0.5
#: The region's chord is measured over region pixels this close (half-resolution px) to the line's axis
CHORD_BAND_PX = 2.0


@dataclass
class RegionCandidate:
    """The best seam line in one plate region."""

    region: _plate_region.PlateRegion
    comps: _seam._Components
    pix: _seam._CoherentPixels
    ridge: np.ndarray  # the ridge map inside the region (zero elsewhere)
    label: int
    score: float


def find_seam_in_plates(grey: np.ndarray, settings: VisionSettings) -> tuple[_seam._Seam | None, str]:
    """The seam as the dark line dividing a plate region (module docstring); (None, reason) if none."""
    rm = _seam._ridge_map(grey, settings, 2)
    closing = cv2.add(rm.half, rm.ridge)  # (black-hat = closing - image, so this is the closing)
    plates = _plate_region.plate_regions(closing)
    best: RegionCandidate | None = None
    for region in plates.regions:
        cand = _best_line_in_region(region, rm, grey, settings)
        if cand is not None and (best is None or cand.score > best.score):
            best = cand
    if best is None:
        return None, "no seam: no long thin dark line in the image, none dividing a plate region either"
    pts, wts = _seam._seam_pixels(best.comps, best.pix, best.label, rm.half, 2)
    depth = float(_fit.fast_quantile(wts, 90))
    # the line's pixels at half its depth and more: the region's low threshold also takes the
    # blurred flanks, which widen the seam's half-width (the end steps' band model starts from it)
    core = wts >= LINE_CORE_SHARE * depth
    if core.sum() >= 0.5 * len(wts):
        pts, wts = pts[core], wts[core]
    if _seam._encloses_hole(best.comps, best.label):
        seam, why = _seam._closed_seam(pts, wts, depth, 2, float(settings.max_seam_width_px)), ""
    else:
        seam, why = _seam._open_seam(pts, wts, depth, best.ridge, best.pix, settings, 2)
    if seam is not None:
        seam.found_by = "plate_region"
    return seam, why


def _best_line_in_region(region: _plate_region.PlateRegion, rm: _seam._RidgeMap, grey: np.ndarray,
                         settings: VisionSettings) -> RegionCandidate | None:
    """The region's best candidate line, thresholded against the region's own ridge statistics."""
    vals = rm.ridge[region.mask > 0].astype(np.float32)
    med = float(_fit.fast_median(vals))
    mad = max(float(_fit.fast_median(np.abs(vals - med))) * 1.4826, 1.0)
    ridge = rm.ridge * region.mask
    pix = _seam._coherent_pixels(ridge, med + max(PIXEL_MAD * mad, MIN_STEP))
    if pix is None:
        return None
    comps = _seam._components(ridge, pix, 2)
    if comps is None:
        return None
    score = _line_scores(comps, grey.shape, settings, med + max(REGION_DEPTH_MAD * mad, MIN_DEPTH))
    for lb in np.flatnonzero(score > 0):
        if _span_share(comps, int(lb), region.mask) < SPAN_SHARE or \
                _both_sides_share(comps, int(lb), region.mask) < BOTH_SIDES_SHARE:
            score[lb] = 0
    lb = int(np.argmax(score))
    if score[lb] <= 0:
        return None
    return RegionCandidate(region, comps, pix, ridge, lb, float(score[lb]))


def _line_scores(c: _seam._Components, shape, settings: VisionSettings, min_mean_ridge: float) -> np.ndarray:
    """Each component's score (integrated depth along the line, the main search's), zero for what
    is not a long, thin line clearly deeper than the region's noise, or runs out of the image at
    both ends."""
    max_w = float(settings.max_seam_width_px)
    score = c.sw / np.maximum(c.width, 1.0) * np.clip(c.length / np.maximum(c.width, 1) / 8.0, 0, 1)
    score[0] = 0
    # (no wider than a seam: the main search allows 3 x max_w for the pyrDown blur of a wide
    # gap; here a slot seen inside a region - a bright patch of table - is 15-16 px wide)
    score[(c.area < 40) | (c.length < 24) | (c.width > max_w) | (c.length < 5 * c.width)] = 0
    score[c.sw / c.a < min_mean_ridge] = 0
    score[_seam._runs_out_at_both_ends(c.lab, c.xs, c.ys, c.mx, c.my, c.cxx, c.cyy, c.cxy, shape, score > 0)] = 0
    # one of a periodic row of parallel lines (a ruler's ticks, a grating joined to the plates'
    # region: random cell 1159) is never the seam (:mod:`.clutter`)
    line_like = (c.area >= 40) & (c.length >= 24) & (c.width <= max_w) & (c.length >= 5 * c.width)
    line_like[0] = False
    lines = _clutter.LineComponent(c.mx, c.my, 0.5 * np.arctan2(2 * c.cxy, c.cxx - c.cyy), c.width, line_like)
    _clutter.drop_periodic(lines, score, _seam.RETRY_POOL)
    return score


def _both_sides_share(c: _seam._Components, lb: int, region_mask: np.ndarray) -> float:
    """The share of the line's pixels with region pixels SIDE_PX across the line on both sides."""
    theta = 0.5 * np.arctan2(2 * c.cxy[lb], c.cxx[lb] - c.cyy[lb])
    nrm = np.array([-np.sin(theta), np.cos(theta)])
    m = c.lab == lb
    px, py = c.xs[m] / 2, c.ys[m] / 2
    h, w = region_mask.shape
    inside = np.ones(len(px), bool)
    for sgn in (-1, 1):
        qx = np.clip(np.round(px + sgn * SIDE_PX * nrm[0]), 0, w - 1).astype(np.intp)
        qy = np.clip(np.round(py + sgn * SIDE_PX * nrm[1]), 0, h - 1).astype(np.intp)
        inside &= region_mask[qy, qx] > 0
    return float(inside.mean()) if len(inside) else 0.0


def _span_share(c: _seam._Components, lb: int, region_mask: np.ndarray) -> float:
    """The line's extent along its axis over the region's chord along that axis (both in
    half-resolution px): 1 when the line runs across the whole region; 0 when the region does
    not reach PLATE_WIDTH_SHARE of the line's length across it on both sides."""
    theta = 0.5 * np.arctan2(2 * c.cxy[lb], c.cxx[lb] - c.cyy[lb])
    u = np.array([np.cos(theta), np.sin(theta)])
    centre = np.array([c.mx[lb], c.my[lb]]) / 2
    m = c.lab == lb
    s_line = (c.xs[m] / 2 - centre[0]) * u[0] + (c.ys[m] / 2 - centre[1]) * u[1]
    nz = cv2.findNonZero(region_mask)
    if nz is None:
        return 0.0
    rp = nz.reshape(-1, 2).astype(np.float64) - centre
    s_reg, t_reg = rp @ u, rp @ np.array([-u[1], u[0]])
    on_axis = s_reg[np.abs(t_reg) <= CHORD_BAND_PX]
    if len(on_axis) < 2:
        return 0.0
    chord = float(on_axis.max() - on_axis.min())
    extent = float(s_line.max() - s_line.min())
    # each plate is wide: the region reaches across the line's middle half on both sides
    mid = np.abs(s_reg) <= extent / 4
    if not mid.any() or min(t_reg[mid].max(), -t_reg[mid].min()) < PLATE_WIDTH_SHARE * extent:
        return 0.0
    return extent / max(chord, 1.0)


#: The plate region's line is the main search's own when its centre lies this close (px) to the
#: main seam's curve, within the main seam's extent, and their directions agree within SAME_LINE_DEG
SAME_LINE_PX = 4.0
SAME_LINE_DEG = 10.0


def _same_line(a: _seam._Seam, b: _seam._Seam) -> bool:
    """Is seam ``b`` (open) the line of seam ``a``? (the centre of ``b`` on ``a``'s curve, parallel)"""
    if a.closed or b.closed:
        return False
    mid = b.curve.point_at(np.array([(b.s_lo + b.s_hi) / 2]))
    s, t = a.curve.to_frame(mid)
    on_curve = abs(float(t[0] - a.curve.t_at(s)[0])) <= SAME_LINE_PX and a.s_lo <= float(s[0]) <= a.s_hi
    cos = abs(float(np.dot(a.curve.direction, b.curve.direction)))
    return on_curve and cos >= np.cos(np.radians(SAME_LINE_DEG))


def plate_seam_instead(grey: np.ndarray, settings: VisionSettings, refused_seam: _seam._Seam, analyse_seam):
    """When the main search's line was refused (and no next-ranked line was confident): the
    analysis of the line dividing a plate region, when it is another line and is located
    confidently at both ends (its SWP at the configured confidence, its EWP found too, as for
    :mod:`.seam_retry`'s lines, or its other end out of the image); else None. A slot, a
    ruler's edge, a wire or a torch taken for the seam by the main search lies in no plate region.

    ``analyse_seam(seam)`` -> Analysis (:func:`.swp._analyse_seam` from a fresh detection)."""
    if getattr(settings, "joint", "auto") in ("lap", "tee") or refused_seam.found_by == "plate_region":
        return None   # (the refused line is this search's own)
    seam, _ = find_seam_in_plates(grey, settings)
    if seam is None or seam.closed or _same_line(refused_seam, seam):
        return None
    an = analyse_seam(seam)
    det = an.detection
    if det.ok and det.confidence >= settings.min_confidence and (det.ewp_px is not None
                                                                  or _other_end_out_of_view(an.seam, det, grey.shape)):
        return an
    return None


#: A seam end this close (px) to the image border runs out of the image (no EWP to locate there)
OUT_OF_VIEW_PX = 12.0


def _other_end_out_of_view(seam: _seam._Seam, det, shape) -> bool:
    """The seam's end away from the located SWP lies within OUT_OF_VIEW_PX of the image border."""
    ends = seam.curve.point_at(np.array([seam.s_lo, seam.s_hi]))
    far = ends[int(np.argmax(np.linalg.norm(ends - np.asarray(det.swp_px), axis=1)))]
    h, w = shape[:2]
    return bool(min(far[0], far[1], w - 1 - far[0], h - 1 - far[1]) < OUT_OF_VIEW_PX)
