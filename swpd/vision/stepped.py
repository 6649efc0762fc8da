"""Lap and tee geometry: which plate is the lower one and where its top edge meets the crevice.

See :mod:`swpd.vision.swp`'s docstring ("Lap and tee joints").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import bright_web as _bright_web
from . import fit as _fit
from . import tee_tack as _tee_tack
from .frames import _local, _pixels_box

if TYPE_CHECKING:
    from .end import _BandGeometry


def _lower_plate_side(boundary: dict, occ_side: dict, blurs, q_side: dict, joint: str, geo: _BandGeometry | None = None) -> int:
    """Which side of a lap / tee seam (-1 / +1 in the local frame) the lower plate (flange) is on.

    Lap: the side of the sharper band edge - the upper plate's face beside the crevice makes
    the other edge a staircase of two steps, softer (bench: the face side's edge blur is the
    larger on all 46 lap-steel views, by 7-190 %). Tee (the web's face is wide, both band edges
    are clean): the side whose "top edge" is a crisp step - the flange's end edge is one, blurred
    like the band's edges, while on the web's side the step model meets the web's end edge and
    end face, a soft or no step (guide runs: a blur of 2.2-2.6 px against 0.6) - then the only
    side where a boundary edge was found, the side whose boundary ends at the plate's corner
    (the web's end edge runs on up the web, like an occluder's silhouette). Then, for both: the
    side whose top edge the step model fits better.
    """
    if joint == "lap" and blurs is not None and abs(blurs[0] - blurs[1]) > LOWER_BLUR_MIN_PX:
        return -1 if blurs[0] < blurs[1] else 1
    if joint == "tee" and geo is not None and (crisp_side := _tee_crisp_side(geo)):
        return crisp_side
    if len(boundary) == 1:
        return next(iter(boundary))
    if abs(occ_side[-1] - occ_side[1]) > 0.3:
        return -1 if occ_side[-1] > occ_side[1] else 1
    if blurs is not None and max(blurs) > LOWER_BLUR_RATIO * min(blurs):
        return -1 if blurs[0] < blurs[1] else 1
    return -1 if q_side[-1] >= q_side[1] else 1


#: A tee's flange edge is a crisp step: its blur at most this many times the band's
LOWER_CRISP_RATIO = 1.8
#: A tee whose flange side is told neither by a crisp edge nor by the fits and the brightness
#: together: the ``flange`` factor is exp(-(d / this)^2), d = how far apart (px) the two sides'
#: top edges meet the crevice. Along the seam 1 px is ~3 mm of depth at 660 mm: a wrong choice
#: costing ~1 mm (d >= 0.35 px, factor <= 0.47) is refused, one costing 0.6 mm (0.2 px, 0.78) is not
TEE_SIDE_SCALE_PX = 0.4


def _brighter_side(geo: _BandGeometry) -> int:
    """The side (-1 / +1) of the seam whose plate level (the band model's) is the brighter."""
    return -1 if geo.prof.level_neg > geo.prof.level_pos else 1


def _tee_crisp_side(geo: _BandGeometry) -> int:
    """The side (-1 / +1) of a tee whose top edge alone is a crisp step (the flange's), else 0."""
    crisp_limit = LOWER_CRISP_RATIO * max(geo.prof.blur, 0.5)
    crisp = [sd for sd in (-1, 1) if geo.res[sd][2].blur <= crisp_limit]
    return crisp[0] if len(crisp) == 1 else 0
#: Edge-blur ratio that tells a step face's side (the softer band edge) from the flange's (tee)
LOWER_BLUR_RATIO = 1.25
#: ... and the smallest blur difference (px) that does (lap; bench: 0.07-0.7 px)
LOWER_BLUR_MIN_PX = 0.03


def _stepped_swp(geo: _BandGeometry, lower: int, joint: str, grey: np.ndarray):
    """The SWP of a lap or tee seam: the crevice's centre line meets the lower plate's top edge.

    Tee: the web's face is wide (~20 px): the band model's two edges are the crevice's own, and
    its centre (the edges' midpoint, unbiased by the face being darker than the flange) is the
    crevice's. Lap: the upper plate's face beside the crevice is as narrow as the crevice
    (1-2 px), the band is crevice + face; the crevice | face | upper plate profile
    (fit.fit_shoulder_profile) is fitted over a longer stretch of the seam (SHOULDER_PATCH_PX,
    ending SHOULDER_END_GAP_PX before the boundary, where the upper plate's end begins), the
    face on the side away from ``lower``. (Fitting the face on either side and keeping the lower
    residual does not tell the sides: the two fits' RMS agree to 1 % on the bench views.)
    Each refuses a workpiece that is the other: a lap with a wide face beside the crevice (a
    tee's web), a tee without one.
    Returns (swp, [corner, corner], lower side, shoulder quality), or a reason (str).
    """
    prof, res, o, u, nrm = geo.prof, geo.res, geo.o, geo.u, geo.nrm
    centre, half, quality = prof.centre, max(prof.width, 0.0) / 2, 1.0
    web_face = _web_face_beside(grey, geo, lower)
    if joint == "lap":
        if web_face:
            return "a wide face beside the crevice (a tee's web?), not a lap's narrow step face"
        b_end = float(res[lower][0])
        mid = o + (b_end - SHOULDER_END_GAP_PX - SHOULDER_PATCH_PX / 2) * u
        box = _pixels_box(grey.shape, mid, SHOULDER_PATCH_PX / 2 + 8)
        if box is None:
            return "the seam runs out of the image before the SWP"
        x0, y0, x1, y1, xx, yy = box
        vals = grey[y0:y1, x0:x1].ravel().astype(np.float64)
        sg, tu = _local(np.stack([xx, yy], 1), o, u, nrm)
        m = (sg <= b_end - SHOULDER_END_GAP_PX) & (sg >= b_end - SHOULDER_END_GAP_PX - SHOULDER_PATCH_PX)
        m &= np.abs(tu - prof.centre(sg)) <= SHOULDER_HALF_ACROSS_PX
        sh = _fit.fit_shoulder_profile(sg[m], tu[m], vals[m], prof, -lower, max_face_px=SHOULDER_MAX_FACE_PX)
        if sh is None or not sh.converged:
            return "the crevice | face | plate profile cannot be fitted"
        centre, half = sh.centre, sh.crevice_width / 2
        # a crevice narrower than the blur or a face at its bound is a doubtful split
        quality = float(np.clip(sh.crevice_width / max(sh.blur, 0.3), 0.1, 1.0))
        if sh.face_width >= SHOULDER_MAX_FACE_PX - 1e-3:
            quality = min(quality, 0.3)
        lower_edge = geo.lap_edge(lower) if geo.lap_edge is not None else res[lower]
    else:
        if not web_face and not _bright_web.web_face_optional():
            return "no wide web face beside the crevice (is the workpiece a tee joint?)"
        lower_edge = res[lower]
    b0, b1, _ = lower_edge

    def on_boundary(offset: float) -> np.ndarray:
        sig = b0
        for _ in range(8):
            tau = float(centre(sig)) + offset
            sig = b0 + b1 * tau
        return o + sig * u + tau * nrm

    swp = on_boundary(0.0)
    corners = [on_boundary(-half), on_boundary(half)]
    if not np.all(np.isfinite(swp)) or np.linalg.norm(swp - o) > 12:
        return "the crevice's centre line misses the lower plate's edge"
    return swp, corners, lower, quality


def _web_face_beside(grey: np.ndarray, geo: _BandGeometry, lower: int) -> bool:
    """A tee's signature: on both sides of the crevice a wide surface of its own level - the
    flange, and away from it the web's face - the two levels clearly different, each level over
    WEB_FACE_MIN_PX.

    A lap's upper plate face is 1-2 px wide, a V-groove's bevels a few px, a butt joint's other
    side is a plate like the first: vision.joint tee on such a workpiece is refused.
    """
    prof, res, o, u, nrm = geo.prof, geo.res, geo.o, geo.u, geo.nrm
    b_end = float(res[lower][0])
    ss = _tee_tack.web_face_stations(b_end, geo.tack_span)
    dist = np.arange(2.0, WEB_FACE_MIN_PX + 2.5, 1.0)

    def side_levels(side: int):
        edge = prof.centre(ss) + side * max(prof.width, 0.0) / 2
        out = []
        for d in dist:
            pts = o[None] + ss[:, None] * u[None] + (edge + side * d)[:, None] * nrm[None]
            ij = np.round(pts).astype(int)
            ok = (ij[:, 0] >= 0) & (ij[:, 0] < grey.shape[1]) & (ij[:, 1] >= 0) & (ij[:, 1] < grey.shape[0])
            if ok.sum() < 8:
                return None
            out.append(float(_fit.fast_median(grey[ij[ok, 1], ij[ok, 0]].astype(np.float64))))
        return np.array(out)

    face_l, flange_l = side_levels(-lower), side_levels(lower)
    if face_l is None or flange_l is None:
        return False
    face, flange = float(np.mean(face_l[:3])), float(np.mean(flange_l[:3]))
    contrast = abs(flange - face)
    if contrast < WEB_FACE_CONTRAST * max(flange, face, 1.0):
        return False
    return bool(np.all(np.abs(face_l - face) <= 0.35 * contrast) and np.all(np.abs(flange_l - flange) <= 0.35 * contrast))


#: the web's face: at least this wide (px) beside the crevice, and its level this different
#: from the flange's (relative; bench tee-steel 0.43-0.85, lap / butt / S-curve sides <= 0.1).
#: (6 px would take a small or far view's ~9 px face, random dev 1059 left, but auto mode then
#: inferred tees on dark lines beside other surfaces: dev 1198 left, 1299 right, 59 / 253 px off)
WEB_FACE_MIN_PX = 8.0
WEB_FACE_CONTRAST = 0.2


#: The lap's shoulder fit: how much of the seam (px along it), ending how far before the lower
#: plate's boundary, and how far across the band's centre line
SHOULDER_PATCH_PX = 44.0
SHOULDER_END_GAP_PX = 5.0
SHOULDER_HALF_ACROSS_PX = 6.0
#: the widest face the shoulder model allows (px; fit.fit_shoulder_profile's max_face_px)
SHOULDER_MAX_FACE_PX = 12.0
