"""Seam finding (paper section 2.2, step 1): the seam is the best long, thin dark line.

A black-hat ridge map (at half resolution; at full resolution with a small structuring element
in the thin-line pass a tee's crevice needs) is thresholded against its own noise, cut at
junctions and sharp bends (structure-tensor coherence), and its connected components are
scored by integrated depth, length and thinness; a seam has plate on both sides. The winner is
fitted with the paper's polynomial (eq. 1). A closed seam (the component encloses a hole) is
fitted with an ellipse.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from ..config import VisionSettings
from . import clutter as _clutter
from . import fit as _fit
from . import seam_on_table as _seam_on_table



@dataclass
class _Seam:
    curve: _fit.Curve
    points: np.ndarray
    weights: np.ndarray
    half_width: float
    closed: bool
    depth: float
    s_lo: float
    s_hi: float
    ellipse: tuple | None = None
    #: the local fits at its ends (:func:`swpd.vision.end._end_curve`), made once: several
    #: stages and fallbacks look at the same end (not copied by ``replace``: a new seam refits)
    end_curves: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def extended(self, points: np.ndarray, at_hi: bool) -> "_Seam":
        """This seam with ``points`` (found beyond its end at ``at_hi``) added at its median
        weight, its extent along the curve grown to take them in."""
        s_new, _ = self.curve.to_frame(points)
        pts = np.concatenate([self.points, points])
        wts = np.concatenate([self.weights, np.full(len(points), float(np.median(self.weights)))])
        if at_hi:
            return replace(self, points=pts, weights=wts, s_hi=max(self.s_hi, float(s_new.max())))
        return replace(self, points=pts, weights=wts, s_lo=min(self.s_lo, float(s_new.min())))


def _find_seam(grey: np.ndarray, settings: VisionSettings, maps: "LineMaps | None" = None) -> tuple[_Seam | None, str]:
    """The seam: the best long, thin dark line with plate on both sides (ridge map, components).

    At half resolution. A tee's crevice runs beside the web's face, much darker than a plate,
    so its ridge (depth below the darker side) is faint, a 1-1.5 px crevice all but vanishes
    in the half-resolution map, and the face itself (a dark band ~20 px wide) can be taken for
    the seam there: analysed as a tee, :func:`_find_thin_seam` goes first and this is the
    second chance.
    """
    return _find_seam_at(grey, settings, 2, FIRST_PASS_DEPTH_MAD, maps=maps)


def _find_thin_seam(grey: np.ndarray, settings: VisionSettings, maps: "LineMaps | None" = None) -> tuple[_Seam | None, str]:
    """The second pass of :func:`_find_seam` (full resolution, thin lines, lower threshold)."""
    return _find_seam_at(grey, settings, 1, SECOND_PASS_DEPTH_MAD, maps=maps)


#: Neighbouring pixels of a dark-line component whose ridge directions differ by more than this
#: (deg) mark a bend: a seam's curvature turns it by ~1 deg per px of the half-resolution map, a
#: seam meeting a plate's end face (a dark strip seen edge-on along the boundary) by 60-90 deg
#: within 1-2 px. Measured on the bench: 0 such pixels on plain seams, 4-5 at such a junction.
BEND_DEG = 20.0
#: A part of a component split at its bends counts as a line of its own from this share of the
#: component's ridge weight
BEND_PART_SHARE = 0.15
#: ... and the seam's part has a side level (the darker side's median grey) this many times the
#: others' (bench: 140-148 against an end face's 68-74 grey)
BEND_SIDE_RATIO = 1.5


def _seam_part_at_bend(sel: np.ndarray, px: np.ndarray, py: np.ndarray, ang2: np.ndarray, wv: np.ndarray,
                       half: np.ndarray, scale: int) -> np.ndarray:
    """The seam's part of a dark-line component that bends sharply (``sel`` otherwise).

    The junction cut of :func:`_find_seam_at` (incoherent structure tensor) leaves a seam joined
    to a plate's end face seen edge-on when the face's strip is about as dark as the seam: the
    face then takes up to half the component, skews its dominant direction by ~45 deg so that the
    ``along`` filter keeps both, and the seam's end is followed up the face (no boundary is found
    there). Split at the pixels where the ridge direction jumps by more than BEND_DEG between
    neighbours; when that leaves two or more large parts, the seam is the part with plate on both
    sides (an end face has the darker table on one side), as in the candidates' weighing.

    ``px, py``: the coherent mask pixels (ridge-map coordinates), ``ang2`` their doubled ridge
    normal angles, ``wv`` their ridge depths, ``half`` the grey image at the ridge map's ``scale``.
    """
    idx = np.flatnonzero(sel)
    cx, cy = px[idx].astype(np.intp), py[idx].astype(np.intp)
    x0, y0 = int(cx.min()) - 1, int(cy.min()) - 1
    bw, bh = int(cx.max()) - x0 + 2, int(cy.max()) - y0 + 2
    lx, ly = cx - x0, cy - y0
    on = np.zeros((bh, bw), bool)
    on[ly, lx] = True
    bend = _bend_pixels(on, lx, ly, ang2[idx])
    if not bend.any():
        return sel
    n, labels = cv2.connectedComponents((on & ~bend).astype(np.uint8), connectivity=8)
    part = labels[ly, lx]
    w = wv[idx]
    share = np.bincount(part, weights=w, minlength=n) / max(float(w.sum()), 1e-9)
    big = [k for k in range(1, n) if share[k] >= BEND_PART_SHARE]
    if len(big) < 2:
        return sel
    levels = {k: _darker_side_level(px[idx[part == k]], py[idx[part == k]], half, scale) for k in big}
    seam_part = max(big, key=levels.get)
    # only a part with plate on both sides beside parts with the table on one side (tee-steel:
    # the web's end face joined to a flange's edge, 66-73 grey both, is left alone)
    if levels[seam_part] < BEND_SIDE_RATIO * max(v for k, v in levels.items() if k != seam_part):
        return sel
    out = sel.copy()
    out[idx[np.isin(part, [k for k in big if k != seam_part])]] = False
    return out


def _bend_pixels(on: np.ndarray, lx: np.ndarray, ly: np.ndarray, ang2: np.ndarray) -> np.ndarray:
    """The pixels of the mask ``on`` (the component's pixels at ``lx, ly``, doubled ridge normal
    angles ``ang2``) whose ridge direction jumps by more than BEND_DEG to an 8-neighbour's."""
    bh, bw = on.shape
    cos_a = np.zeros((bh, bw), np.float32)
    sin_a = np.zeros((bh, bw), np.float32)
    cos_a[ly, lx], sin_a[ly, lx] = np.cos(ang2), np.sin(ang2)
    # cos of the doubled angle between neighbours below that of 2 * BEND_DEG: a bend
    cos_thr = math.cos(math.radians(2 * BEND_DEG))
    bend = np.zeros((bh, bw), bool)
    for dy, dx in ((0, 1), (1, -1), (1, 0), (1, 1)):
        ys_a, xs_a = slice(0, bh - dy), slice(max(-dx, 0), bw - max(dx, 0))
        ys_b, xs_b = slice(dy, bh), slice(max(dx, 0), bw - max(-dx, 0))
        jump = on[ys_a, xs_a] & on[ys_b, xs_b]
        jump &= cos_a[ys_a, xs_a] * cos_a[ys_b, xs_b] + sin_a[ys_a, xs_a] * sin_a[ys_b, xs_b] < cos_thr
        bend[ys_a, xs_a] |= jump
        bend[ys_b, xs_b] |= jump
    return bend


def _darker_side_level(qx: np.ndarray, qy: np.ndarray, half: np.ndarray, scale: int) -> float:
    """The darker side's median grey 8 px (full resolution) across the main axis of the part at
    ``qx, qy`` (ridge-map coordinates): plate on both sides is bright."""
    hh, ww = half.shape
    _, axis = _fit._principal_frame(np.stack([qx, qy], axis=1), np.ones(len(qx)))
    nv = (-axis[1], axis[0])  # the normal of the part's main axis
    step = 8.0 / scale
    levels = []
    for sgn in (-1, 1):
        sx = np.minimum(np.maximum(np.rint(qx + sgn * step * nv[0]), 0), ww - 1).astype(np.intp)
        sy = np.minimum(np.maximum(np.rint(qy + sgn * step * nv[1]), 0), hh - 1).astype(np.intp)
        levels.append(_fit.fast_median(half[sy, sx]))
    return min(levels)


#: A seam's mean ridge depth must exceed the ridge map's median by this many MADs (texture noise)
FIRST_PASS_DEPTH_MAD = 6.0
#: ... and in the full-resolution second pass (tee-steel's crevice: 4.7-5 MADs)
SECOND_PASS_DEPTH_MAD = 4.0
#: ... whose ridge map's structuring element is this wide (px): dark lines up to ~5 px
SECOND_PASS_SE_PX = 7


@dataclass
class _RidgeMap:
    """The black-hat ridge map of one pass and its noise level."""

    half: np.ndarray  # the image it was made from (pyrDown'd in the first pass)
    ridge: np.ndarray
    med: float  # the map's median and MAD (sampled every 4th pixel)
    mad: float
    thr: float  # the dark-line threshold
    rmax: float


def _ridge_map(grey: np.ndarray, settings: VisionSettings, scale: int) -> _RidgeMap:
    """The ridge map (dark lines up to ~max_seam_width_px wide; thin lines only in the second
    pass) and its threshold against its own noise."""
    # The ridge map runs at half resolution (pyrDown) in the first pass: the seam only has to be
    # found and followed to ~1 px here; the fine step works on the full image.
    half = cv2.pyrDown(grey) if scale == 2 else grey
    max_w = float(settings.max_seam_width_px)
    # the second pass looks for thin lines only (SECOND_PASS_SE_PX): a wider element finds a tee's
    # whole web face, a dark band ~20 px wide, and the plates' end walls
    k = int(round(max_w * 2 / scale)) + 2 if scale == 2 else SECOND_PASS_SE_PX
    se = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    # replicate padding: a strip of table between a plate and the image border must not look
    # like a thin dark line (the default border would close it)
    pad = cv2.copyMakeBorder(half, k, k, k, k, cv2.BORDER_REPLICATE)
    ridge = cv2.morphologyEx(pad, cv2.MORPH_BLACKHAT, se)[k:-k, k:-k]
    rmax = float(ridge.max())
    sub = ridge[::4, ::4].astype(np.float32)
    med = float(_fit.fast_median(sub))
    mad = float(_fit.fast_median(np.abs(sub - med))) * 1.4826 + 0.5
    # (the thin-line pass keeps faint lines: one very dark line elsewhere - a web's shadow -
    # must not raise the threshold above a tee's crevice)
    thr = max(med + 5.0, med + 3.0 * mad, (0.3 if scale == 2 else 0.0) * rmax)
    return _RidgeMap(half, ridge, med, mad, thr, rmax)


@dataclass
class _CoherentPixels:
    """The ridge map's pixels above the threshold, and which of them lie on a coherent line."""

    mx: np.ndarray  # every pixel above the threshold (ridge-map coordinates)
    my: np.ndarray
    coherent: np.ndarray  # those where the structure tensor is coherent
    a_: np.ndarray  # the structure tensor (gx gx, gy gy, gx gy) at every pixel
    b_: np.ndarray
    c_: np.ndarray
    mask: np.ndarray  # the coherent pixels as a mask


#: The 5x5 neighbourhood's offsets (= np.mgrid[-2:3, -2:3], each raveled into one (1, 25) row)
_OFFSETS_5X5_Y, _OFFSETS_5X5_X = (o.ravel()[None, :] for o in np.mgrid[-2:3, -2:3])


def _coherent_pixels(ridge: np.ndarray, thr: float) -> _CoherentPixels | None:
    """Cut the dark-line network at junctions and sharp bends, where the ridge's structure
    tensor is not coherent: a side wall band or a contact shadow that touches the seam at its
    end (an L or T) then becomes a component of its own. None when nothing is above ``thr``."""
    mask_all = cv2.threshold(ridge, thr, 1, cv2.THRESH_BINARY)[1]  # = (ridge > thr).astype(np.uint8) (uint8 ridge)
    nz = cv2.findNonZero(mask_all)
    if nz is None:
        return None
    nz = nz.reshape(-1, 2)
    mx, my = nz[:, 0].astype(np.intp), nz[:, 1].astype(np.intp)
    # structure tensor of the ridge map over 5x5 neighbourhoods, at the mask pixels only, from
    # its central differences (float32, exact: whole grey steps) at the clipped neighbours
    # (flat indices, np.take: the same values as 2-D fancy indexing, half the time)
    hh, ww = ridge.shape
    # (np.clip's values on the integer indices, without its wrapper; the 5x5 offsets made once)
    ny = np.minimum(np.maximum(my[:, None] + _OFFSETS_5X5_Y, 1), hh - 2)
    nx = np.minimum(np.maximum(mx[:, None] + _OFFSETS_5X5_X, 1), ww - 2)
    # d/dx at columns 1..ww-2 and d/dy at rows 1..hh-2, once over the map (cheaper than four
    # takes of every neighbourhood's pixels)
    ddx = cv2.subtract(ridge[:, 2:], ridge[:, :-2], dtype=cv2.CV_32F)
    ddy = cv2.subtract(ridge[2:, :], ridge[:-2, :], dtype=cv2.CV_32F)
    gx = ddx.reshape(-1).take(ny * (ww - 2) + (nx - 1))
    gy = ddy.reshape(-1).take((ny - 1) * ww + nx)
    a_, b_, c_ = (gx * gx).sum(1), (gy * gy).sum(1), (gx * gy).sum(1)
    coherent = np.sqrt((a_ - b_) ** 2 + 4 * c_ * c_) > 0.45 * (a_ + b_ + 1e-6)
    mask = np.zeros_like(mask_all)
    mask[my[coherent], mx[coherent]] = 1
    return _CoherentPixels(mx, my, coherent, a_, b_, c_, mask)


@dataclass
class _Components:
    """The coherent pixels' connected components and their shape moments (full resolution)."""

    n: int
    labels: np.ndarray
    stats: np.ndarray
    lab: np.ndarray  # each coherent pixel's component
    wv: np.ndarray  # each coherent pixel's ridge depth
    xs: np.ndarray  # each coherent pixel's full-resolution coordinates
    ys: np.ndarray
    area: np.ndarray  # per component: area, summed depth, pixel count (>= 1)
    sw: np.ndarray
    a: np.ndarray
    mx: np.ndarray  # per component: centroid and covariance
    my: np.ndarray
    cxx: np.ndarray
    cyy: np.ndarray
    cxy: np.ndarray
    l1: np.ndarray  # the covariance's larger eigenvalue
    length: np.ndarray
    width: np.ndarray


def _components(ridge: np.ndarray, pix: _CoherentPixels, scale: int) -> _Components | None:
    """The components of the coherent mask with their moments; None when there are none."""
    # BBDT: the same components, ~2x faster than the default algorithm on this mask
    n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(pix.mask, 8, cv2.CV_32S, cv2.CCL_BBDT)
    if n <= 1:
        return None
    ys, xs = pix.my[pix.coherent], pix.mx[pix.coherent]
    lab = labels[ys, xs]
    wv = ridge[ys, xs].astype(np.float64)
    xs = xs.astype(np.float64) * scale  # full-resolution pixel coordinates
    ys = ys.astype(np.float64) * scale
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64) * scale * scale
    sw = np.bincount(lab, weights=wv, minlength=n)
    cnt = np.bincount(lab, minlength=n).astype(np.float64)
    sx = np.bincount(lab, weights=xs, minlength=n)
    sy = np.bincount(lab, weights=ys, minlength=n)
    sxx = np.bincount(lab, weights=xs * xs, minlength=n)
    syy = np.bincount(lab, weights=ys * ys, minlength=n)
    sxy = np.bincount(lab, weights=xs * ys, minlength=n)
    a = np.maximum(cnt, 1)
    mx, my = sx / a, sy / a
    cxx, cyy, cxy = sxx / a - mx * mx, syy / a - my * my, sxy / a - mx * my
    tr = cxx + cyy
    det = cxx * cyy - cxy * cxy
    l1 = tr / 2 + np.sqrt(np.maximum(tr * tr / 4 - det, 0))
    length = np.sqrt(12 * np.maximum(l1, 0))
    extent = np.sqrt(12 * np.maximum(tr, 0))
    width = area / np.maximum(extent, 1)
    return _Components(n, labels, stats, lab, wv, xs, ys, area, sw, a, mx, my, cxx, cyy, cxy, l1, length, width)


def _component_scores(c: _Components, rm: _RidgeMap, grey: np.ndarray, settings: VisionSettings, scale: int,
                      depth_mad: float, rank: int) -> np.ndarray:
    """Each component's score as the seam: integrated depth along the line, zero for what is not
    a long, thin, clearly dark line inside the workpiece."""
    max_w = float(settings.max_seam_width_px)
    # integrated depth along the line (not over its area): a thin seam beats a wider dark band
    # such as a plate's side wall seen edge-on
    score = c.sw / np.maximum(c.width, 1.0) * np.clip(c.length / np.maximum(c.width, 1) / 8.0, 0, 1)
    score[0] = 0
    mean_ridge = c.sw / c.a
    # a seam is long, thin and clearly darker than what noise and texture make of the map
    score[(c.area < 40) | (c.length < 24) | (c.width > 3 * max_w) | (c.length < 5 * c.width)] = 0
    score[mean_ridge < rm.med + depth_mad * rm.mad] = 0
    # a line that runs out of the frame at both ends has no end to find (a fixture slot, a
    # streak of table texture; they outscored the seam between dark plates on bright slotted
    # tables in the outside rendered pairs)
    score[_runs_out_at_both_ends(c.lab, c.xs, c.ys, c.mx, c.my, c.cxx, c.cyy, c.cxy, grey.shape, score > 0)] = 0
    # one of a periodic row of parallel lines (a slotted table's slots; :mod:`.clutter`) is never the seam
    line_like = (c.area >= 40) & (c.length >= 24) & (c.width <= 3 * max_w) & (c.length >= 5 * c.width)
    line_like[0] = False
    lines = _clutter.LineComponent(c.mx, c.my, 0.5 * np.arctan2(2 * c.cxy, c.cxx - c.cyy), c.width, line_like)
    _clutter.drop_periodic(lines, score, 5 if not rank else RETRY_POOL)   # (every line the ranking weighs)
    if scale == 1:
        # The thin-line pass also sees the plates' end walls edge-on (a thin dark line between a
        # plate and the table, ending at the seam in a T): a seam runs *inside* the workpiece's
        # outline, an end wall on it. Candidates are weighed by their share of points well
        # inside the convex hull of the bright (plate) area.
        inside = _inside_workpiece(grey, c.xs, c.ys)
        if inside is not None:
            share = np.bincount(c.lab, weights=inside, minlength=c.n) / c.a
            score *= np.clip((share - 0.5) / 0.4, 0, 1)
    return score


def _weigh_by_plate_sides(c: _Components, score: np.ndarray, top: np.ndarray, half: np.ndarray, scale: int) -> None:
    """A seam runs inside the workpiece: bright plate on both sides. A plate's side wall seen
    edge-on is also a thin dark line, but with the (darker) table on one side. The best few
    candidates' scores are weighed by the darker of their two sides."""
    hh2, ww2 = half.shape
    for lb in top:
        m = c.lab == lb
        px, py = c.xs[m] / scale, c.ys[m] / scale  # ridge-map coordinates
        ev_u = np.array([c.cxx[lb] - c.l1[lb], c.cxy[lb]])  # normal of the main axis if abs(cxy[lb]) > 1e-9 else (np.array([0.0, 1.0]) if cxx[lb] >= cyy[lb] else np.array([1.0, 0.0]))
        nv = ev_u / max(math.sqrt(ev_u.dot(ev_u)), 1e-9)  # (= np.linalg.norm's dot and sqrt)
        side_levels = []
        for sgn in (-1, 1):
            # (np.clip's values, cast to pixels, without its wrapper: ~1000 calls a detection)
            qx = np.minimum(np.maximum(np.rint(px + sgn * 8 / scale * nv[0]), 0), ww2 - 1).astype(int)
            qy = np.minimum(np.maximum(np.rint(py + sgn * 8 / scale * nv[1]), 0), hh2 - 1).astype(int)
            side_levels.append(float(_fit.fast_median(half[qy, qx])))
        score[lb] *= (min(side_levels) / 255.0) ** 2


def _seam_pixels(c: _Components, pix: _CoherentPixels, best: int, half: np.ndarray, scale: int):
    """The seam component's points and weights: its part at a bend (:func:`_seam_part_at_bend`),
    without the pixels whose ridge runs across its dominant direction."""
    sel = c.lab == best
    ang2_all = np.arctan2(2 * pix.c_[pix.coherent], pix.a_[pix.coherent] - pix.b_[pix.coherent])  # doubled normal angle
    sel = _seam_part_at_bend(sel, c.xs / scale, c.ys / scale, ang2_all, c.wv, half, scale)
    # Drop pixels whose ridge runs across the component's dominant direction: a side-wall band
    # or shadow joined to the seam in an L or T (the junction cut above can miss a faint one).
    ang2 = ang2_all[sel]
    wsel = c.wv[sel]
    dom = np.arctan2((wsel * np.sin(ang2)).sum(), (wsel * np.cos(ang2)).sum())
    dev = np.abs(np.angle(np.exp(1j * (ang2 - dom)))) / 2
    along = dev < np.radians(50)
    if along.sum() >= 0.5 * sel.sum():
        idx = np.flatnonzero(sel)
        sel = np.zeros_like(sel)
        sel[idx[along]] = True
    return np.stack([c.xs[sel], c.ys[sel]], axis=1), c.wv[sel]


def _encloses_hole(c: _Components, best: int) -> bool:
    """A closed seam: the component encloses a large hole."""
    x0, y0, bw, bh = (int(v) for v in c.stats[best, :4])
    comp = (c.labels[y0 : y0 + bh, x0 : x0 + bw] == best).astype(np.uint8)
    comp = cv2.morphologyEx(cv2.copyMakeBorder(comp, 2, 2, 2, 2, cv2.BORDER_CONSTANT, value=0), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    cnts, hier = cv2.findContours(comp, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    closed = False
    if hier is not None:
        for i, cnt in enumerate(cnts):
            if hier[0][i][3] != -1 and cv2.contourArea(cnt) > 0.15 * bw * bh:
                closed = True
    return closed


def _closed_seam(pts: np.ndarray, wts: np.ndarray, depth: float, scale: int, max_w: float) -> _Seam:
    """A closed seam, fitted with an ellipse."""
    ell = cv2.fitEllipse(pts.astype(np.float32))
    (ex, ey), (ea, eb), _ = ell
    curve = _fit.Curve(np.array([ex, ey]), np.array([1.0, 0.0]), np.array([0.0]), (0.0, 0.0), 0.0, len(pts), np.ones(len(pts), bool))
    hw = float(np.clip(scale * scale * len(pts) / max(np.pi * (ea + eb) / 2, 1) / 2 - scale / 2, 0.5, max_w))
    return _Seam(curve, pts, wts, hw, True, depth, 0.0, 0.0, ell)


def _open_seam(pts: np.ndarray, wts: np.ndarray, depth: float, ridge: np.ndarray, pix: _CoherentPixels,
               settings: VisionSettings, scale: int) -> tuple[_Seam | None, str]:
    """An open seam, fitted with the paper's polynomial (eq. 1), its ends at the points' extremes."""
    max_w = float(settings.max_seam_width_px)
    curve = _fit.fit_curve(pts, degree=settings.poly_degree, weights=wts, reject=3.0, min_tol_px=2.0)
    if curve is None:
        return None, "no seam: the dark line cannot be fitted"
    s, _ = curve.to_frame(pts[curve.inliers])
    s_lo, s_hi = float(_fit.fast_quantile(s, 0.3)), float(_fit.fast_quantile(s, 99.7))
    # The first pass does not extend the seam's ends through the junction zones cut above: an
    # extension through the full mask's pixels on the curve was measured - S-curve p95 0.21 ->
    # 0.28 px - and the local end fits of _end_curve find the ends as well. The thin-line pass
    # does: a tee's faint crevice breaks into pieces, the longest of which may stop short of the
    # plate's end (bench: 12-60 px short on 2 of 48 views).
    if scale == 1:
        mx_px, my_px = pix.mx, pix.my
        on_mask = np.stack([mx_px, my_px], axis=1).astype(np.float64)
        s_lo = _extend_end(curve, s_lo, on_mask, -1)
        s_hi = _extend_end(curve, s_hi, on_mask, +1)
        # the seam's points become the mask's pixels on the curve between the new ends (the
        # local end fits of _end_curve work from the points)
        es, et = curve.to_frame(on_mask)
        keep = (np.abs(et - curve.t_at(es)) <= 1.5) & (es >= s_lo - 0.5) & (es <= s_hi + 0.5)
        if keep.sum() > len(pts):
            pts = on_mask[keep]
            wts = ridge[my_px[keep], mx_px[keep]].astype(np.float64)
    length_px = max(s_hi - s_lo, 1.0)
    # half-resolution mask pixels each stand for 4; the pyrDown blur widens the mask ~2 px
    hw = float(scale * scale * curve.inliers.sum() / length_px / 2) - scale / 2
    return _Seam(curve, pts, wts, float(min(max(hw, 0.5), max_w)), False, depth, s_lo, s_hi, None), ""  # (np.clip's value)


@dataclass(frozen=True)
class _LineMap:
    """One pass's dark lines in an image before any depth threshold or choice among them: the
    ridge map, its coherent pixels and their components (None where there are none)."""

    rm: _RidgeMap
    pix: _CoherentPixels | None
    comps: _Components | None
    scale: int

    @functools.cached_property
    def closing_table(self) -> _seam_on_table.ClosingTable:
        """The map's closing and its table level, made on first use: the first pass, the retried
        ranks and the fallback searches over this map look at the same ones."""
        return _seam_on_table.ClosingTable(_seam_on_table.coarse_closing(self.rm.half, self.rm.ridge, self.scale))


def _line_map(grey: np.ndarray, settings: VisionSettings, scale: int) -> _LineMap:
    rm = _ridge_map(grey, settings, scale)
    pix = _coherent_pixels(rm.ridge, rm.thr) if rm.rmax >= 8.0 else None
    comps = _components(rm.ridge, pix, scale) if pix is not None else None
    return _LineMap(rm, pix, comps, scale)


class LineMaps:
    """The dark-line maps of one image (:class:`_LineMap`), each made on first use and kept.

    One image is searched for its seam several times: the first pass, the retried ranks
    (:mod:`.seam_retry`), the lap and tee analyses of auto mode, the other view's joint in a pair.
    The map depends only on the image, the scale and ``max_seam_width_px``, and the passes only
    read it, so it is made once (~5 ms of a detection each time it is not)."""

    def __init__(self, grey: np.ndarray):
        self.grey = grey
        self._maps: dict[tuple[int, float], _LineMap] = {}

    def at(self, grey: np.ndarray, settings: VisionSettings, scale: int) -> _LineMap:
        if grey is not self.grey:  # (another image: nothing kept for it)
            return _line_map(grey, settings, scale)
        key = (scale, float(settings.max_seam_width_px))
        if key not in self._maps:
            self._maps[key] = _line_map(grey, settings, scale)
        return self._maps[key]


def _find_seam_at(grey: np.ndarray, settings: VisionSettings, scale: int, depth_mad: float,
                  rank: int = 0, maps: LineMaps | None = None) -> tuple[_Seam | None, str]:
    """One pass of :func:`_find_seam` on the image reduced by ``scale`` (2: pyrDown, 1: as is).

    ``rank``: the candidate line of that rank (0: the best) is the seam (:mod:`.seam_retry`);
    ``maps``: the image's line maps made so far (:class:`LineMaps`)."""
    lines = maps.at(grey, settings, scale) if maps is not None else _line_map(grey, settings, scale)
    rm, pix, comps = lines.rm, lines.pix, lines.comps
    if comps is None:
        return None, "no seam: no dark line in the image"
    score = _component_scores(comps, rm, grey, settings, scale, depth_mad, rank)
    top = np.argsort(-score)[: 5 if not rank else RETRY_POOL]
    top = top[score[top] > 0]
    if len(top) == 0:
        return None, "no seam: no long thin dark line in the image"
    _weigh_by_plate_sides(comps, score, top, rm.half, scale)
    # a line with the table on both sides (a wire, a slot, the gap between clamps) is no seam
    score[_seam_on_table.table_lines(comps, top[np.argsort(-score[top], kind="stable")],
                                     lines.closing_table, rank + 1).on_table] = 0
    best = int(top[np.argmax(score[top])])
    if rank:
        ranked = top[np.argsort(-score[top], kind="stable")]
        best = int(ranked[rank]) if rank < len(ranked) else 0
    if score[best] <= 0:
        return None, "no seam: no long thin dark line in the image"
    pts, wts = _seam_pixels(comps, pix, best, rm.half, scale)
    return _component_seam(comps, pix, best, pts, wts, rm.ridge, settings, scale)


def _component_seam(comps: _Components, pix: _CoherentPixels, best: int, pts: np.ndarray, wts: np.ndarray,
                    ridge: np.ndarray, settings: VisionSettings, scale: int) -> tuple[_Seam | None, str]:
    """The seam of component ``best`` (its points ``pts``, weights ``wts``): an ellipse when it
    encloses a hole, else the paper's polynomial; its depth the weights' 90th percentile."""
    depth = float(_fit.fast_quantile(wts, 90))
    if _encloses_hole(comps, best):
        return _closed_seam(pts, wts, depth, scale, float(settings.max_seam_width_px)), ""
    return _open_seam(pts, wts, depth, ridge, pix, settings, scale)


#: The candidate lines weighed when a line of ``rank`` > 0 is asked for (:mod:`.seam_retry`;
#: the best is chosen among five)
RETRY_POOL = 8
#: A dark line's end this close (px) to the image border runs out of the frame there.
FRAME_END_MARGIN_PX = 6.0


def _runs_out_at_both_ends(lab, xs, ys, mx, my, cxx, cyy, cxy, shape, candidates) -> np.ndarray:
    """Per component (only the ``candidates``, a boolean per label, are looked at): both ends of
    its main axis (its extreme pixels along the axis of the component's covariance) lie within
    FRAME_END_MARGIN_PX of the image border."""
    out = np.zeros(len(mx), bool)
    sel = candidates[lab]
    if not sel.any():
        return out
    lb, x, y = lab[sel], xs[sel], ys[sel]
    theta = 0.5 * np.arctan2(2 * cxy, cxx - cyy)
    ax, ay = np.cos(theta), np.sin(theta)
    proj = (x - mx[lb]) * ax[lb] + (y - my[lb]) * ay[lb]
    order = np.lexsort((proj, lb))  # by label, then along the axis
    labels, first = np.unique(lb[order], return_index=True)
    last = np.append(first[1:], len(order)) - 1
    h, w = shape[:2]
    m = FRAME_END_MARGIN_PX
    at_border = []
    for t in (proj[order][first], proj[order][last]):
        ex, ey = mx[labels] + t * ax[labels], my[labels] + t * ay[labels]
        at_border.append((ex < m) | (ey < m) | (ex > w - 1 - m) | (ey > h - 1 - m))
    out[labels] = at_border[0] & at_border[1]
    return out


def _inside_workpiece(grey: np.ndarray, xs: np.ndarray, ys: np.ndarray, margin_px: float = 6.0) -> np.ndarray | None:
    """1.0 for the points (full-resolution xs, ys) more than ``margin_px`` inside the convex hull
    of the image's bright areas (the plates, Otsu's threshold at half resolution), else 0."""
    half = cv2.pyrDown(grey)
    _, bright = cv2.threshold(half, 0, 1, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(bright, 8, cv2.CV_32S)
    if n <= 1:
        return None
    # the plates, and bright parts of the workpiece beyond a dark face (a tee's web top): every
    # bright area of some size; specks of table texture are far smaller
    areas = stats[:, cv2.CC_STAT_AREA]
    keep = np.flatnonzero(areas >= max(50, 0.02 * areas[1:].max()))
    keep = keep[keep > 0]
    pts = cv2.findNonZero(np.isin(labels, keep).astype(np.uint8))
    if pts is None or len(pts) < 3:
        return None
    hull = cv2.convexHull(pts)
    mask = np.zeros_like(half)
    cv2.fillConvexPoly(mask, hull, 1)
    dist = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
    hx = np.clip((xs / 2).astype(int), 0, half.shape[1] - 1)
    hy = np.clip((ys / 2).astype(int), 0, half.shape[0] - 1)
    return (dist[hy, hx] > margin_px / 2).astype(np.float64)  # (half-resolution distances)


def _extend_end(curve: _fit.Curve, s_end: float, pts: np.ndarray, sign: int, tol: float = 1.5, step: float = 4.0) -> float:
    """Move a seam end (sign +1: the high-s end) along the curve through the ridge-mask pixels
    ``pts`` that lie on it (within ``tol`` px) and follow each other without a gap over ``step`` px."""
    es, et = curve.to_frame(pts)
    near = np.abs(et - curve.t_at(es)) <= tol
    beyond = np.sort((es[near] - s_end) * sign)
    beyond = beyond[beyond > 0]
    if not len(beyond):
        return s_end
    steps = np.diff(np.concatenate([[0.0], beyond]))
    stop = np.flatnonzero(steps > step)
    reach = beyond[stop[0] - 1] if len(stop) and stop[0] > 0 else (0.0 if len(stop) else beyond[-1])
    return float(s_end + sign * reach)
