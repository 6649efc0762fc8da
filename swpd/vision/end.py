"""One seam end: the coarse step, the paper's fine step and the sub-pixel refinement.

Paper section 3.1-3.2 (Figure 4): the boundary edges near the seam end (Canny chains crossing
the corridor beside the seam), their least-squares lines and the seam's local curve meet in the
initial SWP; the fine step's window, the corner detectors, then the sub-pixel band and step
fits and the confidence factors of :mod:`swpd.vision.swp`'s docstring.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..config import VisionSettings
from . import band_run_on as _run_on
from . import confidence as _conf
from . import corners as _corners
from . import edges as _edges
from . import edge_slope as _edge_slope
from . import faint_edge as _faint
from . import fit as _fit
from . import plate_corner as _plate_corner
from . import tack_at_plate_end as _tack_at_plate_end
from . import tack_boundary as _tack_boundary
from .occlusion import _boundary_ends_at_plate
from .frames import _local, _pixels_box
from .seam import _Seam
from .stepped import TEE_SIDE_SCALE_PX, _brighter_side, _lower_plate_side, _stepped_swp, _tee_crisp_side  # noqa: F401

# The widest seam is ``settings.max_seam_width_px`` (config vision.max_seam_width_px, default
# 9): the dark-ridge map's structuring element at half resolution is that + 2 px, so bands up
# to ~2x that many full-resolution pixels are found; a fitted band wider than that is refused.
#: Offset (px) between the two plates' top edges at the seam above which the joint is taken
#: for a stepped one (lap / tee). Bench at the SWP: butt and V joints <= 0.4 px; lap-steel's right
#: views 1.7-1.8 px, its left views only 0.1-0.3 px (the step projects across the seam there).
STEP_JOG_PX = 1.2
#: With ``vision.joint`` butt or v-groove (declared, not ``auto``) the plates' top edges may step
#: by up to this much (px) at the seam: staggered or offset plate ends, a tack or a tab at the
#: end - each corner is still where the seam's edge meets its own plate's top edge, and the
#: SWP their midpoint. A lap's step face is not expected there. Larger steps are refused.
BUTT_MAX_JOG_PX = 8.0


def _declared_butt(settings: VisionSettings) -> bool:
    return getattr(settings, "joint", "auto") in ("butt", "v-groove")


def _overlap_end(corners, u: np.ndarray) -> np.ndarray:
    """A staggered butt's seam end: where the shorter plate ends, midway between the corners.

    The plates are joined only where both are: the weld starts (and ends) where their overlap
    does. ``u`` points outwards along the seam; the corner less far out is the shorter plate's.
    (The midpoint of the two corners, the paper's rule for flush ends, lies half the stagger out
    over one plate only.)
    """
    mid = 0.5 * (corners[0] + corners[1])
    return mid + u * min(float((c - mid) @ u) for c in corners)


#: A seam end (its point or a corner) closer than this to the image border is not located: the
#: top-edge fits need the table beyond the edge (TOP_EDGE_STRIP_OUT_PX) plus the blur
END_BORDER_MARGIN_PX = 8.0
#: Edge-blur ratio above which a narrow band counts as asymmetric (a step face beside the crevice).
#: A second line of defence behind the jog tests: lap-steel views reach 1.5-2.5, but butt gaps
#: reach 1.56 too (line-steel, 48 cases), so only clear cases are refused.
BLUR_RATIO = 1.8
#: The ``boundary`` factor when the coarse search found the boundary on one side of the seam
#: only but the sub-pixel top-edge fits found it on both (0.7 before: S-curve right views sat at
#: confidence ~0.66, just above min_confidence, with errors <= 0.3 px)
BOUNDARY_COARSE_ONE_SIDE = 0.95
#: How far a visible side wall may put the ridge's end beyond the top edge (px).
WALL_MAX_PX = 15.0
#: The top-edge (boundary) step fit: samples from TOP_EDGE_IN_PX inside the coarse boundary to
#: TOP_EDGE_OUT_PX beyond it; a strip beyond the edge (wall, shadow) is fitted out to TOP_EDGE_STRIP_OUT_PX
TOP_EDGE_IN_PX = 6.0
TOP_EDGE_OUT_PX = 3.5
TOP_EDGE_STRIP_OUT_PX = 6.0
#: The plates' top edges are fitted over this many px beside the seam band (across the seam)
TOP_EDGE_ACROSS_PX = 12.0
#: ... and a lap's lower plate's, for its SWP: where that edge line alone, extrapolated to the
#: crevice, meets it - a slope error of 0.02 at 8 px from the crevice is 0.16 px along the seam,
#: which for a seam along the baseline is all depth (~0.5 mm). (A butt joint's SWP is the
#: midpoint of two edges' corners.) Bench, 24 lap pairs: 3D median / p95 / max 0.31 / 0.95 /
#: 0.99 mm over 12 px, 0.17 / 0.52 / 0.58 mm over 24 px. Only that line: the sides' fit
#: qualities from 24 px picked the wrong plate as the lower one on a bench_stereo view (1.1 px
#: off at confidence 0.96). Not a tee's: its web side's "top edge" is the web's end edge, which
#: runs up the web, and the ``flange`` factor compares the two sides' lines.
LAP_TOP_EDGE_ACROSS_PX = 24.0


def _end_curve(seam: _Seam, at_hi: bool, degree: int = 2, length: float = 70.0):
    """A local fit of the seam's last ``length`` px, oriented outwards (s grows towards the end).

    The global polynomial (paper eq. 1) cannot follow an irregular seam exactly (the paper's
    own finding), so each end is analysed with a local fit of the ridge points near it.
    Returns (curve, s_end, s_inner), fitted once per seam and end (``seam.end_curves``).
    """
    key = (at_hi, degree, length)
    if key not in seam.end_curves:
        seam.end_curves[key] = _fit_end_curve(seam, at_hi, degree, length)
    return seam.end_curves[key]


def _fit_end_curve(seam: _Seam, at_hi: bool, degree: int, length: float):
    g = seam.curve
    s_g, t_g = g.to_frame(seam.points)
    r_g = t_g - g.t_at(s_g)
    s_end_g = seam.s_hi if at_hi else seam.s_lo
    sel = (s_g >= seam.s_hi - length) if at_hi else (s_g <= seam.s_lo + length)
    sel &= np.abs(r_g) < 8
    E_g = g.point_at(np.array([s_end_g]))[0]
    if sel.sum() >= 8:
        P, wts = seam.points[sel], seam.weights[sel]
        c = (P * wts[:, None]).sum(0) / wts.sum()
        fit0 = _fit.fit_line(P, wts)
        u = fit0[1] if fit0 is not None else E_g - c
        if u @ (E_g - c) < 0:
            u = -u
        local = _fit.fit_curve(P, degree=degree, weights=wts, direction=u, origin=c, reject=3.0, min_tol_px=2.0)
        if local is not None:
            s_loc, _ = local.to_frame(P[local.inliers])
            s_end = float(_fit.fast_quantile(s_loc, 99.7))
            return local, s_end, float(s_loc.min())
    # fall back to the global curve, re-expressed outwards
    u = g.tangent_at(s_end_g) * (1.0 if at_hi else -1.0)
    pts = g.sample(s_end_g - (length if at_hi else -length), s_end_g, 1.0)
    local = _fit.fit_curve(pts, degree=degree, direction=u, origin=pts[0], min_tol_px=2.0)
    s_loc, _ = local.to_frame(pts)
    return local, float(s_loc.max()), float(s_loc.min())


# ----------------------------------------------------------------------------------------
# One seam end: coarse step, fine step, sub-pixel refinement


@dataclass
class _End:
    ok: bool
    reason: str = ""
    initial: np.ndarray | None = None
    corners: list | None = None
    swp: np.ndarray | None = None
    pixel_swp: np.ndarray | None = None
    source: str = "edges"
    window: tuple | None = None
    factors: dict = field(default_factory=dict)
    confidence: float = 0.0
    jog: float = 0.0  # offset (px) of the two plates' top edges at the seam (see STEP_JOG_PX)
    #: a lap / tee end's ``fit`` and ``agree`` factors by the strict rules (the fits' plain
    #: qualities, the noise not taken off; no step discount): what an inferred joint is judged
    #: by (:mod:`.joint_evidence`)
    strict: dict = field(default_factory=dict)


def _boundary_candidates(crossings: list) -> list:
    """Edge chains crossing the corridor beside the seam end, on one side, from the chains'
    :func:`_crossing_chain` answers there (:func:`_chain_crossings`).

    Returns a list of (sigma at the seam, points (N, 2) of the chain on that side)."""
    return [found for found in crossings if isinstance(found, tuple)]


def _chain_crossings(edge_xy, o, u, nrm, hw) -> dict:
    """Per side, every chain's :func:`_crossing_chain` answer; each chain's local frame is
    computed once for both sides (and the answers serve the straight boundaries and the corner
    pieces alike)."""
    frames = [_local(ch, o, u, nrm) for ch in edge_xy]
    return {side: [_crossing_chain(ch, o, u, nrm, hw, side, fr) for ch, fr in zip(edge_xy, frames, strict=True)] for side in (-1, 1)}


def _corner_piece_candidates(edge_xy, o, u, nrm, hw, side, crossings: list):
    """:func:`_boundary_candidates` of the chains that bend inside the corridor (a small plate's
    corner there): the straight piece of each that starts at the seam (:mod:`.plate_corner`).
    ``crossings``: the chains' :func:`_crossing_chain` answers on this side."""
    out = []
    for ch, crossing in zip(edge_xy, crossings, strict=True):
        if crossing is _NOT_STRAIGHT:
            found = _plate_corner.piece_from_seam(ch, lambda piece: _crossing_chain(piece, o, u, nrm, hw, side),
                                                  lambda pts: _local(pts, o, u, nrm)[1] * side, hw)
            if found is not None:
                out.append(found)
    return out


#: :func:`_crossing_chain`'s answer for a chain with points in the corridor that is not one straight crossing
_NOT_STRAIGHT = "not straight"


def _crossing_chain(ch, o, u, nrm, hw, side, frame=None):
    """(sigma at the seam, the chain's points in the corridor) when ``ch`` crosses the corridor
    beside the seam end on ``side`` as one straight edge; None when it has too few points there,
    _NOT_STRAIGHT when it runs along the seam or bends. ``frame``: ``_local(ch, o, u, nrm)``
    when known."""
    sg, tu = _local(ch, o, u, nrm) if frame is None else frame
    tau = tu * side
    m = (tau > hw + 1.0) & (tau < hw + 30.0) & (sg > -WALL_MAX_PX - 12) & (sg < 14)
    if np.count_nonzero(m) < 5:
        return None
    tt, ss = tau[m], sg[m]
    if tt.max() - tt.min() < 5.0:  # np.ptp
        return None
    # a crossing edge runs mostly across the seam direction
    A = np.empty((2, len(tt)))  # = np.vstack([tt, np.ones_like(tt)]).T (the same values and layout)
    A[0], A[1] = tt, 1.0
    A = A.T
    coef = np.linalg.lstsq(A, ss, rcond=None)[0]
    if abs(coef[0]) > 2.5:
        return _NOT_STRAIGHT
    resid = ss - A @ coef
    if math.sqrt(np.add.reduce(resid**2) / len(resid)) > 2.5:  # = np.sqrt(np.mean(resid**2))
        return _NOT_STRAIGHT
    sig0 = float(coef[0] * (hw + 1.0) + coef[1])
    return sig0, ch[m]


@dataclass
class _Coarse:
    """The coarse step at one seam end (paper 3.1): the seam's local curve running outwards,
    the workpiece boundary found beside it and the corners where the seam's edges meet it."""

    cv: object  # the local seam curve (a _fit curve), s growing towards the end
    u: np.ndarray  # the seam's direction at the end, outwards
    hw: float  # the seam's half width (px)
    chains: list  # the edge chains of the crop around the seam end
    boundary: dict  # side -> (sigma at the seam, points) of the nearest crossing chain
    bcurves: dict  # side -> the boundary's fitted curve (a side without one uses the other's)
    edge_curves: dict  # side -> the seam edge's curve (the centre curve when not separated)
    corners: dict  # side -> where the seam edge meets the boundary
    initial: np.ndarray  # the initial SWP: the corners' midpoint
    tack_span: tuple | None = None  # a tack beside the seam on one plate's end (:mod:`.tack_boundary`)

    @property
    def nrm(self) -> np.ndarray:
        return np.array([-self.u[1], self.u[0]])


def _crop_chains(edges, chains_cache, E, shape):
    """The edge chains of the crop around the seam end ``E`` (cached per crop), or None at the border."""
    h, w = shape
    crop_half = 48
    x0, y0 = max(0, int(E[0]) - crop_half), max(0, int(E[1]) - crop_half)
    x1, y1 = min(w, int(E[0]) + crop_half + 1), min(h, int(E[1]) + crop_half + 1)
    if x1 - x0 < 8 or y1 - y0 < 8:
        return None
    key = (x0, y0, x1, y1)
    if key not in chains_cache:
        chs = _edges.link_chains(edges[y0:y1, x0:x1], min_points=5)
        chains_cache[key] = [c.astype(np.float64) + [x0, y0] for c in chs]
    return chains_cache[key]


def _coarse_boundary(chains, E, u, nrm, hw, settings: VisionSettings, grey=None):
    """Per side, the nearest chain crossing the corridor beside the seam end and its fitted curve
    (``grey``: past a tack weld on one plate's end, :mod:`.tack_boundary`).

    Returns (boundary, bcurves, the tack's span or None), or a failure's reason (str)."""
    boundary = {}
    band = hw + 1.5
    crossings = _chain_crossings(chains, E, u, nrm, band)
    side_cands = {}
    for side in (-1, 1):
        cands = _boundary_candidates(crossings[side])
        cands = [c for c in cands if -WALL_MAX_PX - 3 <= c[0] <= 8]
        side_cands[side] = cands
        if cands:
            cands.sort(key=lambda c: c[0])
            boundary[side] = cands[0]
    tack = None if grey is None else _tack_boundary.boundary_past_tack(grey, side_cands, boundary, E, u, nrm, hw)
    tack_span = None
    if tack is not None:
        boundary = {**boundary, tack.side: tack.boundary}
        tack_span = tack.span(E, u)
    if not boundary:
        # no chain crosses straight: a small plate's corners inside the corridor, on both sides
        # of the seam at the same place (:mod:`.plate_corner`)
        boundary = _plate_corner.agreeing_sides(
            {side: [c for c in _corner_piece_candidates(chains, E, u, nrm, band, side, crossings[side])
                    if -WALL_MAX_PX - 3 <= c[0] <= 8]
             for side in (-1, 1)})
    if not boundary:
        return "no workpiece boundary found at the seam end (occluded or outside the image?)"
    bcurves = {}
    for side, (_sig0, pts) in boundary.items():
        deg = min(settings.poly_degree, 2)
        bc = _fit.fit_curve(pts, degree=deg, reject=2.5, min_tol_px=1.0)
        if bc is not None:
            bcurves[side] = bc
    if not bcurves:
        return "workpiece boundary cannot be fitted"
    for side in (-1, 1):
        if side not in bcurves:
            bcurves[side] = bcurves[-side]
    return boundary, bcurves, tack_span


def _seam_edge_pixels(edges, chains_cache, seam: _Seam, fine: bool, shape) -> np.ndarray:
    """The edge pixels in the seam's bounding box (cached); none for the EWP (it uses the centre line)."""
    exy = chains_cache.get("all") if fine else np.zeros((0, 2))
    if exy is None:
        h, w = shape
        bx0, by0 = np.maximum(np.floor(seam.points.min(0)) - 8, 0).astype(int)
        bx1, by1 = np.minimum(np.ceil(seam.points.max(0)) + 9, [w, h]).astype(int)
        # (cv2.findNonZero: the points np.nonzero gives, in its row-major order, ~2x faster)
        nz = cv2.findNonZero(edges[by0:by1, bx0:bx1])
        exy = (nz.reshape(-1, 2) + [bx0, by0]).astype(np.float64) if nz is not None else np.zeros((0, 2))
        chains_cache["all"] = exy
    return exy


def _seam_edge_curves(exy, cv, s_b: float, s_in: float, hw: float, settings: VisionSettings) -> dict:
    """The seam's two edges (paper: the parallel seam edges) before the boundary at ``s_b``, each
    fitted; the centre curve for both when the edge pixels do not form two separate edges."""
    s_all, t_all = cv.to_frame(exy)
    r_all = t_all - cv.t_at(s_all)
    in_band = np.abs(r_all) <= hw + 2.0
    in_band &= (s_all < s_b - 2.0) & (s_all > s_in)
    neg = in_band & (r_all < -0.3)
    pos = in_band & (r_all > 0.3)
    separated = neg.sum() >= 10 and pos.sum() >= 10 and _fit.fast_median(-r_all[neg]) > 0.6 and _fit.fast_median(r_all[pos]) > 0.6
    if not separated:
        return {-1: cv, 1: cv}
    edge_curves = {}
    for side, m in ((-1, neg), (1, pos)):
        ec = _fit.fit_curve(exy[m], degree=settings.poly_degree, direction=cv.direction, origin=cv.origin, reject=2.5, min_tol_px=0.75)
        edge_curves[side] = ec if ec is not None else cv
    return edge_curves


def _coarse_corners(edge_curves: dict, bcurves: dict, cv, s_b: float):
    """Where each side's seam edge (else the centre curve) meets its boundary near ``s_b``; one
    corner found serves both sides. None when neither side's meet."""
    corners = {}
    lo, hi = s_b - 25, s_b + 15
    for side in (-1, 1):
        p = _fit.intersect_curves(edge_curves[side], bcurves[side], lo, hi)
        if p is None:
            p = _fit.intersect_curves(cv, bcurves[side], lo, hi)
        if p is not None:
            corners[side] = p
    if not corners:
        return None
    if len(corners) == 1:
        only = next(iter(corners.values()))
        corners = {-1: only, 1: only}
    return corners


def _coarse_step(grey, edges, chains_cache, seam: _Seam, at_hi: bool, settings: VisionSettings, fine: bool):
    """The coarse step: a _Coarse, or a failed _End."""
    cv, s_end, s_in = _end_curve(seam, at_hi)
    # the local curve runs outwards: the end is at its high-s side
    E = cv.point_at(np.array([s_end]))[0]
    u = cv.tangent_at(s_end)
    nrm = np.array([-u[1], u[0]])
    hw = seam.half_width
    chains = _crop_chains(edges, chains_cache, E, grey.shape)
    if chains is None:
        return _End(False, "seam end at the image border")
    found = _coarse_boundary(chains, E, u, nrm, hw, settings, grey)
    if isinstance(found, str):
        return _End(False, found)
    boundary, bcurves, tack_span = found
    sigs = [boundary[s][0] for s in boundary]  # one or two sides: np.mean's sum and division
    sig_b = float(sigs[0] if len(sigs) == 1 else (sigs[0] + sigs[1]) / 2)
    exy = _seam_edge_pixels(edges, chains_cache, seam, fine, grey.shape)
    s_b = s_end + sig_b
    edge_curves = _seam_edge_curves(exy, cv, s_b, s_in, hw, settings)
    corners = _coarse_corners(edge_curves, bcurves, cv, s_b)
    if corners is None:
        return _End(False, "seam and boundary do not intersect near the seam end")
    initial = 0.5 * (corners[-1] + corners[1])
    return _Coarse(cv, u, hw, chains, boundary, bcurves, edge_curves, corners, initial, tack_span)


def _fine_window(initial, settings: VisionSettings, shape):
    """The fine step's window (x0, y0, x1, y1; x1, y1 exclusive) around the initial SWP, or None
    when too little of it lies inside the image."""
    h, w = shape
    ww, wh = settings.window_width, settings.window_height
    cx, cy = int(round(initial[0])), int(round(initial[1]))
    wx0, wy0 = max(0, cx - ww // 2), max(0, cy - wh // 2)
    wx1, wy1 = min(w, cx + ww // 2 + 1), min(h, cy + wh // 2 + 1)
    if wx1 - wx0 < 7 or wy1 - wy0 < 7:
        return None
    return wx0, wy0, wx1, wy1


def _locate_end(grey_f, grey, edges, chains_cache, seam: _Seam, at_hi: bool, settings: VisionSettings, fine: bool = True,
                tack_span=None) -> _End:
    """Coarse step, the paper's fine step (``fine``; the EWP skips it) and the sub-pixel refinement
    (``tack_span``: two points along the seam between which a tack weld fills it, left out of the
    band's fit, :mod:`.tack_end`)."""
    co = _coarse_step(grey, edges, chains_cache, seam, at_hi, settings, fine)
    if isinstance(co, _End):
        return co
    end = _End(True, initial=co.initial)
    win = _fine_window(co.initial, settings, grey.shape)
    if win is None:
        return _End(False, "window around the initial SWP is outside the image")
    end.window = (win[0], win[1], win[2] - 1, win[3] - 1)
    if not fine:  # the EWP: coarse step and sub-pixel refinement only
        return _ewp_end(end, grey_f, co, seam, settings, grey.shape)
    found, end.source = _pixel_corners(grey, edges, co, win, seam, settings)
    pix = {s: found.get(s, co.corners[s]) for s in (-1, 1)}
    end.pixel_swp = 0.5 * (pix[-1] + pix[1])
    end.factors["corners"] = {2: 1.0, 1: 0.85, 0: 0.7}[len(found)]
    # --- sub-pixel refinement --------------------------------------------------------------
    ref = _refine_end(grey_f, co.initial, co.u, co.bcurves, co.hw, seam, settings, tack_span=tack_span or co.tack_span)
    if ref is None:
        end.swp = end.pixel_swp
        end.corners = [pix[-1], pix[1]]
        end.factors["fit"] = 0.3
        end.reason = "sub-pixel fit failed; pixel-level corners used"
    else:
        failed = _apply_refinement(end, ref, co, settings, grey_f)
        if failed is not None:
            return failed
    _agreement_factors(end, co.initial, settings, grey)
    end.confidence = float(np.prod(list(end.factors.values())))
    run_on = _run_on.band_run_on(grey, end.swp, co.u, co.hw)
    if run_on.runs_on:
        return _End(False, f"the seam's dark band runs on past its end to the image border {run_on.border_px:.0f} px "
                    "away (a line leaving the frame, not a seam end)", initial=co.initial)
    return _inside_image(end, grey.shape)


def _ewp_end(end: _End, grey_f, co: _Coarse, seam: _Seam, settings: VisionSettings, shape) -> _End:
    """The EWP: the coarse step's corners refined to sub-pixel (single steps), no fine step."""
    ref = _refine_end(grey_f, co.initial, co.u, co.bcurves, co.hw, seam, settings, light=True, tack_span=co.tack_span)
    if ref is None:
        return _End(False, "EWP: sub-pixel fit failed", initial=co.initial)
    end.swp, end.corners = ref.swp, ref.corners
    end.pixel_swp = co.initial
    end.factors = {"fit": ref.fit, "contrast": ref.contrast, "symmetry": ref.symmetry}
    end.jog = float(ref.jog)
    end.confidence = float(np.prod(list(end.factors.values())))
    return _inside_image(end, shape)


# ----------------------------------------------------------------------------------------
# The fine step (paper 3.2): the pixel-level corners in the window


def _window_edge_gap(edges, shape, co: _Coarse, win, settings: VisionSettings) -> float:
    """The longest stretch (px) of the boundary and the seam edges, from each corner through the
    window, that no edge pixel covers: the paper's "broken edges" test."""
    h, w = shape
    wx0, wy0, wx1, wy1 = win
    ww, wh = settings.window_width, settings.window_height
    gaps = []
    mx0, my0 = max(0, wx0 - 8), max(0, wy0 - 8)
    crop_e = edges[my0 : min(h, wy1 + 8), mx0 : min(w, wx1 + 8)]
    dist = cv2.distanceTransform((crop_e == 0).astype(np.uint8), cv2.DIST_L2, 3)
    for side in (-1, 1):
        bc = co.bcurves[side]
        sb, _ = bc.to_frame(co.corners[side][None])
        sb = float(sb[0])
        # boundary from the corner outwards (away from the seam), inside the window
        outward = np.sign(float((bc.direction) @ co.nrm)) * side
        samp = bc.sample(sb, sb + outward * (ww / 2), 0.5)
        gaps.append(_edges.coverage_gap(dist, samp - [mx0, my0], 0.5, distance=True))
        ec = co.edge_curves[side]
        se, _ = ec.to_frame(co.corners[side][None])
        se = float(se[0])
        samp = ec.sample(se, se - (wh / 2), 0.5)
        gaps.append(_edges.coverage_gap(dist, samp - [mx0, my0], 0.5, distance=True))
    return max(gaps)


def _nearest_corners(cxy, corners: dict, reach: float) -> dict:
    """Per side, the candidate nearest to the coarse corner, if within ``reach``."""
    out = {}
    for side in (-1, 1):
        if len(cxy):
            dv = cxy - corners[side]
            d = np.sqrt(np.add.reduce(dv * dv, axis=1))  # = np.linalg.norm(dv, axis=1)
            i = int(np.argmin(d))
            if d[i] <= reach:
                out[side] = cxy[i]
    return out


def _grey_corners(grey, corners: dict, win, reach: float, seam: _Seam) -> np.ndarray:
    """SUSAN corners in the window, on the part that can hold the two corners (they are looked
    for within ``reach`` of the coarse ones; the mask radius and the 5x5 suppression need 6 px more)."""
    wx0, wy0, wx1, wy1 = win
    cc = np.stack([corners[-1], corners[1]])
    gx0 = int(max(wx0, np.floor(cc[:, 0].min() - reach - 6)))
    gy0 = int(max(wy0, np.floor(cc[:, 1].min() - reach - 6)))
    gx1 = int(min(wx1, np.ceil(cc[:, 0].max() + reach + 7)))
    gy1 = int(min(wy1, np.ceil(cc[:, 1].max() + reach + 7)))
    if gx1 - gx0 < 8 or gy1 - gy0 < 8:
        return np.zeros((0, 2))
    contrast = max(8.0, 0.3 * seam.depth)
    sc = _corners.susan_corners(grey[gy0:gy1, gx0:gx1], brightness_threshold=contrast)
    return sc.xy + [gx0, gy0] if len(sc) else np.zeros((0, 2))


def _chain_corners(chains: list, grey, win, settings: VisionSettings) -> np.ndarray:
    """The convex triangle corners of the ordered edge chains in the window (the crop's chains,
    cut to the window plus a margin so that triangles near the window's border have both arms)."""
    wx0, wy0, wx1, wy1 = win
    cand_xy = []
    mg = settings.d_max + 2
    for ch in chains:
        inside = (ch[:, 0] >= wx0 - mg) & (ch[:, 0] < wx1 + mg) & (ch[:, 1] >= wy0 - mg) & (ch[:, 1] < wy1 + mg)
        if inside.sum() < 2 * settings.d_min + 1:
            continue
        idx = np.flatnonzero(inside)
        sub = ch[idx[0] : idx[-1] + 1]
        oc = _edges.orient_chain(sub, grey)
        cc = _corners.triangle_corners(oc, settings.d_min, settings.d_max, settings.alpha_max_deg)
        if len(cc):
            xy = cc.xy[cc.convex]
            inw = (xy[:, 0] >= wx0) & (xy[:, 0] < wx1) & (xy[:, 1] >= wy0) & (xy[:, 1] < wy1)
            cand_xy.append(xy[inw])
    return np.concatenate(cand_xy) if cand_xy else np.zeros((0, 2))


def _pixel_corners(grey, edges, co: _Coarse, win, seam: _Seam, settings: VisionSettings):
    """The paper's branch: corners on the edge chains, or on the grey image (SUSAN) where the
    edges near the SWP are broken or give no corner. Returns (side -> corner found, source)."""
    gap = _window_edge_gap(edges, grey.shape, co, win, settings)
    reach = max(3.0, co.hw + 2.5)
    if gap <= settings.max_gap_px:
        source = "edges"
        found = _nearest_corners(_chain_corners(co.chains, grey, win, settings), co.corners, reach)
        if len(found) < 2:
            # the edges gave no corner where the seam meets the boundary: the recognised image
            # lacks the information (paper's branch) - try the grey window
            g_found = _nearest_corners(_grey_corners(grey, co.corners, win, reach, seam), co.corners, reach)
            if len(g_found) > len(found):
                found, source = g_found, "grey"
    else:
        source = "grey"
        found = _nearest_corners(_grey_corners(grey, co.corners, win, reach, seam), co.corners, reach)
    if len(found) == 2 and np.linalg.norm(found[-1] - found[1]) < 1e-9 and np.linalg.norm(co.corners[-1] - co.corners[1]) > 2:
        found.pop(1)
    return found, source


# ----------------------------------------------------------------------------------------
# The sub-pixel refinement's verdict: the SWP, the factors and the band's safety


def _apply_refinement(end: _End, ref: _Refined, co: _Coarse, settings: VisionSettings, grey_f):
    """The sub-pixel fits' SWP, corners and factors into ``end``; a failed _End for a lap or tee
    whose geometry the fits refuse, else None."""
    end.jog = float(ref.jog)
    end.swp = _overlap_end(ref.corners, co.u) if _declared_butt(settings) and ref.jog > STEP_JOG_PX else ref.swp
    end.corners = ref.corners
    end.factors["fit"] = ref.fit
    end.factors["contrast"] = ref.contrast
    end.factors["symmetry"] = ref.symmetry
    # the sub-pixel top-edge fits found the boundary on both sides: a coarse search that saw it
    # on one side only (bench: every S-curve right view, errors <= 0.3 px) costs little
    end.factors["boundary"] = (1.0 if len(co.boundary) == 2 else BOUNDARY_COARSE_ONE_SIDE) if ref.sides == 2 else 0.7
    faint = ref.geo.faint_side
    if faint is not None:
        end.factors["faint_edge"] = _faint.FAINT_EDGE_ONE_VIEW
        end.reason = ("one plate's top edge is too faint to measure a step against (the other's line is used "
                      "for both): a stereo pair's other view must show the plates' edges meeting at the seam")
    occ_side = {sd: _edge_slope.occlusion_walks(_boundary_ends_at_plate, grey_f, ref.corners_plain[0 if sd < 0 else 1],
                                                (ref.bdirs[sd], (ref.bdirs_coarse or {}).get(sd)), co.u) for sd in (-1, 1)}
    occ = min(occ_side.values())
    if faint is not None:  # a faint edge's walk measures the plate's texture
        occ = occ_side[-faint]
    joint = getattr(settings, "joint", "auto")
    stepped = joint in ("lap", "tee")
    if stepped:
        lower = _stepped_end(end, ref, co, occ_side, joint, grey_f)
        if isinstance(lower, _End):
            return lower
        occ = occ_side[lower]
    end.factors["occlusion"] = occ
    if occ < 0.5:
        end.reason = "SWP occluded? the boundary edge runs on past the plate (an occluder's silhouette)"
    _band_factor(end, ref, stepped, settings)
    return None


def _stepped_end(end: _End, ref: _Refined, co: _Coarse, occ_side: dict, joint: str, grey_f):
    """A lap or tee joint (vision.joint): the SWP is where the crevice's centre line meets the
    lower plate's (flange's) top edge, which runs on under the crevice; the other side's
    "boundary" is the step's: the upper plate's end (displaced along the seam by the step's
    height) or the web's end edge (which runs up the web). Returns the lower side, or a failed _End."""
    geo = ref.geo
    lower = _lower_plate_side(co.boundary, occ_side, ref.blurs, geo.q_side, joint, geo)
    st = _stepped_swp(geo, lower, joint, grey_f)
    if isinstance(st, str):
        return _End(False, f"{joint} joint: {st}", initial=co.initial)
    end.swp, end.corners, lower, shoulder_q = st
    if joint == "lap":
        end.factors["shoulder"] = shoulder_q
    elif _tee_crisp_side(geo) == 0 and _brighter_side(geo) != lower:
        # Neither side's top edge is clearly the flange's (both crisp), and the fit's
        # choice is not the brighter side (the flange faces the cameras; the bench's web
        # faces are darker on every view): the brighter side is taken, as doubtful as far
        # as the two sides' lines meet the crevice apart (the web's end edge taken for
        # the flange's moved guide-run SWPs 0.33-0.43 px along the seam, 1.6-2.6 mm).
        alt = _stepped_swp(geo, -lower, joint, grey_f)
        if not isinstance(alt, str):
            d_alt = float(np.linalg.norm(alt[0] - end.swp))
            end.swp, end.corners, lower = alt[0], alt[1], alt[2]
            end.factors["flange"] = float(np.exp(-((d_alt / TEE_SIDE_SCALE_PX) ** 2)))
            if end.factors["flange"] < 0.5:
                end.reason = (f"tee joint: the flange's side is not clear, the two sides' top edges meet "
                              f"the crevice {d_alt:.2f} px apart")
    # the crevice's edges against the noise (beside a tee's dark web face the band is
    # shallow below its darker side, but each edge is a clear step) and the lower
    # plate's top edge: the other side's "boundary" is not used
    prof = geo.prof
    band_contrast = max(min(prof.level_neg, prof.level_pos) - prof.level_gap, 1e-3)
    end.factors["fit"] = _conf.stepped_fit_factor(prof.rms, band_contrast, geo.res[lower][2].rms, geo.conts[lower], geo.noise)
    end.strict["fit"] = float(np.clip(np.sqrt(geo.q_band * geo.q_side[lower]) * 1.15, 0, 1))
    edge_contrast = min(abs(prof.level_neg - prof.level_gap), abs(prof.level_pos - prof.level_gap))
    end.factors["contrast"] = float(np.clip(min(edge_contrast * max(ref.wfit, 1.0), geo.conts[lower])
                                            / (6 * geo.noise + 1e-3), 0, 1))
    end.factors["symmetry"] = 1.0  # both corners lie on the one boundary line
    end.factors["boundary"] = 1.0 if lower in co.boundary else 0.7
    return lower


def _band_factor(end: _End, ref: _Refined, stepped: bool, settings: VisionSettings) -> None:
    """Safety: bands this model cannot locate without bias. A step at the seam (lap / tee: the
    dark band is the crevice plus the step's face, its centre ~1 px off the crevice's) and a
    band wider than the detector is tuned for are refused, not guessed."""
    wfit, jog, blurs = ref.wfit, ref.jog, ref.blurs
    end.factors["band"] = 1.0
    if stepped:
        if wfit > 2.0 * settings.max_seam_width_px + 1.0:
            end.factors["band"] = 0.05
            end.reason = f"seam band {wfit:.1f} px wide, wider than vision.max_seam_width_px"
    elif jog > (BUTT_MAX_JOG_PX if _declared_butt(settings) else STEP_JOG_PX):
        end.factors["band"] = 0.05
        end.reason = (f"the plate edges step by {jog:.1f} px at the seam (a lap or tee joint's step face beside "
                      "the crevice?): the band centre would be biased; set vision.joint for a lap or tee (butt: staggered plate ends)")
    elif blurs is not None and wfit < 5.0 and max(blurs) > BLUR_RATIO * min(blurs) and abs(blurs[0] - blurs[1]) > 0.2:
        # a narrow band with one clean edge and one soft one: a step face beside the
        # crevice (a V-groove's bevels, wide, legitimately differ; a gap's edges do not)
        end.factors["band"] = 0.1
        end.reason = (f"asymmetric seam band (edge blurs {blurs[0]:.2f} / {blurs[1]:.2f} px: a lap or tee joint's "
                      "step face beside the crevice?): the band centre would be biased; set vision.joint for a lap or tee (butt: staggered plate ends)")
    elif wfit > 2.0 * settings.max_seam_width_px + 1.0:
        end.factors["band"] = 0.05
        end.reason = f"seam band {wfit:.1f} px wide, wider than vision.max_seam_width_px"


def _agreement_factors(end: _End, initial, settings: VisionSettings, grey) -> None:
    """The ``agree`` factor (the sub-pixel SWP near the pixel and the coarse ones) and the
    ``saturation`` factor near the SWP."""
    ww, wh = settings.window_width, settings.window_height
    # (np.linalg.norm's dot and sqrt, np.clip's values and np.mean's exact count, without their wrappers)
    d_fine = _norm2(end.swp - end.pixel_swp)
    d_coarse = _norm2(end.swp - initial)
    half_win = 0.5 * min(ww, wh)
    step = end.jog if getattr(settings, "joint", "auto") in ("lap", "tee") else 0.0
    coarse_q = min(max(1.2 - d_coarse / half_win, 0), 1)
    end.factors["agree"] = float(_conf.fine_agreement(d_fine, step) * coarse_q)
    if step > 0:
        end.strict["agree"] = float(_conf.fine_agreement(d_fine) * coarse_q)
    bx = _pixels_box(grey.shape, end.swp, 6)
    if bx is not None:
        patch = grey[bx[1] : bx[3], bx[0] : bx[2]]
        sat = np.count_nonzero(patch >= 250) / patch.size
        end.factors["saturation"] = float(min(max(1 - 4 * sat, 0), 1))


def _norm2(d: np.ndarray) -> float:
    """np.linalg.norm of a 2-vector (its dot and sqrt, both correctly rounded)."""
    return math.sqrt(d.dot(d))


def _inside_image(end: _End, shape) -> _End:
    """``end``, or a failure when its point or a corner lies at the image border.

    There the plate's edge runs out of the frame and the "boundary" fitted is partly the frame's
    edge (bench_stereo: a seam leaving the image 3 px outside gave an "EWP" at x = -0.45 whose
    jog of 8.5 px refused a clean SWP as a lap's).
    """
    h, w = shape[:2]
    pts = [end.swp] + [c for c in (end.corners or []) if c is not None]
    if min(min(p[0], p[1], w - 1 - p[0], h - 1 - p[1]) for p in pts) >= END_BORDER_MARGIN_PX:
        return end
    return _End(False, f"the seam's end ({end.swp[0]:.0f}, {end.swp[1]:.0f}) lies at the image border: the "
                       "workpiece's edge there is not seen whole (move the camera to have it inside the image)",
                initial=end.initial)


# ----------------------------------------------------------------------------------------
# The sub-pixel refinement: the seam band and the plates' top edges in a local frame


@dataclass
class _TopEdgeFits:
    """Fits the plates' top edge lines (sigma = c0 + c1 tau, a step) beside the seam band, in the
    local frame at the initial SWP."""

    beta: dict  # side -> (beta0, beta1): the coarse boundary, sigma = beta0 + beta1 * tau
    prof: object  # the band's profile fit (_fit.fit_seam_profile)
    edges_off: float  # the samples start this far (px) from the band's centre
    light: bool  # the EWP: single steps only
    at_coarse_slope: bool = False  # each line held parallel to its side's coarse boundary (:mod:`.edge_slope`)

    def fit(self, sg, tu, vals, across: float, sides=(-1, 1)):
        """The top edge line of each of ``sides`` fitted over ``across`` px beside the band, and
        for strip fits the plain fit's offset (``plain``). Returns (res, plain): side -> (c0, c1,
        step fit), side -> c0."""
        beta, prof = self.beta, self.prof
        res, plain = {}, {}
        masks, deltas, masks_wide = {}, {}, {}
        off = tu - prof.centre(sg)  # (the band centre's offset, the same for both sides)
        for side in sides:
            b0, b1 = beta[side]
            rel = off * side
            m = (rel >= self.edges_off) & (rel <= self.edges_off + across) & (side * tu > 0)
            delta = sg - (b0 + b1 * tu)
            m &= delta >= -TOP_EDGE_IN_PX
            masks[side], deltas[side] = m & (delta <= TOP_EDGE_OUT_PX), delta
            masks_wide[side] = m & (delta <= TOP_EDGE_STRIP_OUT_PX)
        for side in sides:
            m, delta = masks[side], deltas[side]
            if m.sum() < 20:
                continue
            st = _fit.fit_step_edge(delta[m], tu[m], vals[m], b0=0.0, double=not self.light, noise=prof.rms,
                                    slope=0.0 if self.at_coarse_slope else None)
            if st is None:
                continue
            if not self.light and TOP_EDGE_STRIP_OUT_PX > TOP_EDGE_OUT_PX:
                # A narrow strip beyond the top edge (the end wall seen by one camera, the
                # plate's shadow on the table) recovering within a few px: a step fitted to the
                # first TOP_EDGE_OUT_PX px of it is pulled along the strip, differently in the
                # two cameras (a disparity, i.e. depth, bias). Fitted over more px as two steps.
                m2 = masks_wide[side]
                if m2.sum() >= 20:
                    st2 = _fit.fit_step_edge(delta[m2], tu[m2], vals[m2], b0=st.b[0], double=True, noise=prof.rms, strip=True)
                    if st2 is not None and st2.double:
                        plain[side] = beta[side][0] + st.b[0]
                        res[side] = (beta[side][0] + st2.b[0], beta[side][1] + st2.b[1], st2)
                        continue
            res[side] = (beta[side][0] + st.b[0], beta[side][1] + st.b[1], st)
        return res, plain


@dataclass
class _BandGeometry:
    """What a stepped joint's SWP is computed from (see :mod:`swpd.vision.stepped`): the band's
    profile and the sides' top-edge fits in the local frame at the initial SWP (origin ``o``,
    axes ``u`` along the seam outwards and ``nrm`` across)."""

    prof: object  # the band's profile fit
    res: dict  # side -> (c0, c1, step fit) of its top edge line
    o: np.ndarray
    u: np.ndarray
    nrm: np.ndarray
    q_band: float  # the band fit's plain quality
    q_side: dict  # side -> its top-edge fit's plain quality
    two_sides: bool  # both sides' lines fitted (not one side's used for both)
    sg: np.ndarray  # the band patch's samples: sigma, tau, grey value
    tu: np.ndarray
    vals: np.ndarray
    noise: float  # the patch's noise sigma
    conts: dict  # side -> its top edge's contrast
    faint_side: int | None  # the side whose faint line was replaced by the other's
    #: a lap's lower plate's top edge fitted over LAP_TOP_EDGE_ACROSS_PX: side -> (c0, c1, fit)
    lap_edge: Callable[[int], tuple] | None = None
    #: a tack weld's extent along the seam (local sigma, px) left out of the band's fit (:mod:`.tee_tack`)
    tack_span: tuple[float, float] | None = None


@dataclass
class _Refined:
    """The sub-pixel refinement's result at one seam end."""

    swp: np.ndarray
    corners: list  # [corner -1, corner +1]
    fit: float  # the ``fit`` factor
    contrast: float  # the ``contrast`` factor
    symmetry: float  # the ``symmetry`` factor
    sides: int  # 2 when both sides' top edges were fitted, else 1
    bdirs: dict  # side -> the boundary's direction away from the seam
    jog: float  # offset (px) of the two plates' top edges at the seam (see STEP_JOG_PX)
    wfit: float  # the band's fitted width (px)
    blurs: tuple | None  # the band's two edge blurs (narrow bands only)
    corners_plain: list  # the corners from the plain (not strip) top-edge fits
    geo: _BandGeometry
    #: side -> the coarse boundary's direction away from the seam (:func:`_edge_slope.walk_directions`)
    bdirs_coarse: dict | None = None


@dataclass
class _BandPatch:
    """The pixels near the initial SWP in its local frame and the seam band's profile fit."""

    sg: np.ndarray  # every pixel's sigma (along the seam), tau (across), grey value
    tu: np.ndarray
    vals: np.ndarray
    ms: np.ndarray  # the seam band's pixels: inside the plates, before the boundary
    prof: object


@dataclass
class _FitQualities:
    fit: float
    contrast: float
    symmetry: float
    q_band: float
    q_side: dict
    conts: dict
    noise: float


def _boundary_lines(bcurves: dict, o, u, nrm):
    """Each side's boundary as a line in the local frame, sigma = beta0 + beta1 * tau; None when
    a boundary runs along the seam."""
    beta = {}
    for side in (-1, 1):
        bc = bcurves[side]
        sb, _ = bc.to_frame(o[None])
        pts = bc.point_at(np.array([float(sb[0]) - 6, float(sb[0]), float(sb[0]) + 6]))
        sg, tu = _local(pts, o, u, nrm)
        if tu.max() - tu.min() < 1e-6:  # np.ptp
            return None
        b1, b0 = _fit.line_polyfit(tu, sg)  # = np.polyfit(tu, sg, 1)
        beta[side] = (float(b0), float(b1))
    return beta


def _band_patch(grey_f, o, u, nrm, hw: float, beta: dict, half_box: int, tack_span=None):
    """The patch around ``o`` and the seam band's profile fitted inside the plates, before the
    boundary (and not over ``tack_span``, a tack weld); None when too few pixels or the fit fails."""
    box = _pixels_box(grey_f.shape, o, half_box)
    if box is None:
        return None
    x0, y0, x1, y1, xx, yy = box
    vals = grey_f[y0:y1, x0:x1].ravel().astype(np.float64)
    sg, tu = _local(np.stack([xx, yy], 1), o, u, nrm)
    bside = np.where(tu < 0, -1, 1)
    b_at = np.where(bside < 0, beta[-1][0] + beta[-1][1] * tu, beta[1][0] + beta[1][1] * tu)
    half_t = hw + 6.0
    ms = sg <= np.minimum(b_at, 0) - 2.5
    s_from = -20.0
    if tack_span is not None:  # the band on both sides of the tack, as much of it as without one
        s_a, s_b = sorted(float((np.asarray(p) - o) @ u) for p in tack_span)
        ms &= (sg < s_a) | (sg > s_b)
        s_from -= s_b - s_a
    ms &= (sg >= s_from) & (np.abs(tu) <= half_t)
    if ms.sum() < 40:
        return None
    # (a band seen on the tack's inner side only, or a sliver beyond it: its curvature would be
    # extrapolated across the tack, :mod:`.tack_at_plate_end`)
    curved = tack_span is None or _tack_at_plate_end.band_beyond_tack(sg[ms], s_b)
    prof = _fit.fit_seam_profile(sg[ms], tu[ms], vals[ms], width0=2 * hw, centre0=0.0, curvature=curved)
    if prof is None or not prof.converged:
        return None
    return _BandPatch(sg, tu, vals, ms, prof)


def _local_corners(res: dict, prof, wfit: float, hw: float):
    """Per side, (sigma, tau) where the band's edge meets that side's top edge line; None when a
    corner is not finite or not near the initial SWP."""
    corners_loc = {}
    for side in (-1, 1):
        c0, c1, _ = res[side]
        sig = c0
        for _ in range(8):
            tau = prof.centre(sig) + side * wfit / 2
            sig = c0 + c1 * tau
        corners_loc[side] = (sig, tau)
    for side in (-1, 1):
        sg_c, tu_c = corners_loc[side]
        if not (math.isfinite(sg_c) and math.isfinite(tu_c)) or abs(sg_c) > 12 or abs(tu_c) > hw + 12:
            return None
    return corners_loc


def _fit_qualities(prof, res: dict, vals, wfit: float, corners_loc: dict) -> _FitQualities:
    """The ``fit``, ``contrast`` and ``symmetry`` factors. q, q_side: the fits' plain qualities
    (residual over contrast), which also decide a stepped joint's lower side; the fit factor
    counts only the residual the image noise does not explain."""
    seam_contrast = max(min(prof.level_neg, prof.level_pos) - prof.level_gap, 1e-3)
    noise = _noise_sigma_patch(vals)
    q = [_conf.fit_quality(prof.rms, seam_contrast, _conf.SEAM_FIT_SCALE)]
    q_noise = [_conf.fit_quality(prof.rms, seam_contrast, _conf.SEAM_FIT_SCALE, noise)]
    conts = []
    q_side = {}
    for side in (-1, 1):
        st = res[side][2]
        cst = max(st.contrast, 1e-3)
        q_side[side] = _conf.fit_quality(st.rms, cst, _conf.EDGE_FIT_SCALE)
        q.append(q_side[side])
        q_noise.append(_conf.fit_quality(st.rms, cst, _conf.EDGE_FIT_SCALE, noise))
        conts.append(cst)
    # (math.prod: np.prod's left-to-right products of the three; np.clip's value)
    fit_q = float(min(max(math.prod(q_noise) ** (1 / len(q_noise)) * 1.15, 0), 1))
    contrast_q = float(min(max(min(seam_contrast * max(wfit, 1.0), min(conts)) / (6 * noise + 1e-3), 0), 1))  # np.clip's value
    dt = corners_loc[1][1] - corners_loc[-1][1]
    sym_q = float(np.exp(-(((dt - wfit) / 1.5) ** 2)))
    return _FitQualities(fit_q, contrast_q, sym_q, float(q[0]), q_side, {-1: conts[0], 1: conts[1]}, noise)


def _lap_edge(grey_f, o, u, nrm, half_box: int, edges: _TopEdgeFits, res: dict, side: int):
    """A lap's lower plate's top edge line fitted over LAP_TOP_EDGE_ACROSS_PX (the usual fit's
    line where the larger patch leaves the image)."""
    box2 = _pixels_box(grey_f.shape, o, half_box + LAP_TOP_EDGE_ACROSS_PX - TOP_EDGE_ACROSS_PX)
    if box2 is None:
        return res[side]
    bx0, by0, bx1, by1, bxx, byy = box2
    sg2, tu2 = _local(np.stack([bxx, byy], 1), o, u, nrm)
    vals2 = grey_f[by0:by1, bx0:bx1].ravel().astype(np.float64)
    return edges.fit(sg2, tu2, vals2, LAP_TOP_EDGE_ACROSS_PX, (side,))[0].get(side, res[side])


def _refine_end(grey_f, initial, u, bcurves, hw, seam, settings, light: bool = False, tack_span=None) -> _Refined | None:
    """Sub-pixel seam band + top edge fits in a local frame at the initial SWP.

    ``light`` (the EWP): single steps only (no side-wall model), to save time."""
    nrm = np.array([-u[1], u[0]])
    o = np.asarray(initial, np.float64)
    beta = _boundary_lines(bcurves, o, u, nrm)
    if beta is None:
        return None
    half_box = _patch_half_box(light, tack_span)
    patch = _band_patch(grey_f, o, u, nrm, hw, beta, half_box, tack_span)
    if patch is None:
        return None
    prof, ms = patch.prof, patch.ms
    wfit = max(prof.width, 0.0)
    edges = _TopEdgeFits(beta, prof, wfit / 2 + 2.0 * prof.blur + 0.5, light)
    lines = _top_edge_lines(edges, patch, light, getattr(settings, "joint", "auto"))
    if lines is None:
        return None
    res, plain, faint = lines
    corners_loc = _local_corners(res, prof, wfit, hw)
    if corners_loc is None:
        return None
    cw = {s: o + corners_loc[s][0] * u + corners_loc[s][1] * nrm for s in (-1, 1)}
    # The occlusion test (its walk samples whole pixels, tuned on the plain fits) starts from
    # the plain fit's corners: a strip fit moves a corner by ~0.1 px only
    cw_plain = {s: cw[s] + (plain[s] - res[s][0]) * u if s in plain else cw[s] for s in (-1, 1)}
    swp = 0.5 * (cw[-1] + cw[1])
    qual = _fit_qualities(prof, res, patch.vals, wfit, corners_loc)
    bdirs = _boundary_directions(res, u, nrm)
    two_sides = len(set(id(v) for v in res.values())) == 2
    jog = _top_edge_jog(edges, patch, res) if two_sides else 0.0
    sg, tu, vals = patch.sg[ms], patch.tu[ms], patch.vals[ms]
    # (only narrow bands are judged by their edge blurs: see the ``band`` factor)
    blurs = None if light or wfit >= 5.0 else _fit.band_edge_blurs(sg, tu, vals, prof)
    geo = _BandGeometry(prof, res, o, u, nrm, qual.q_band, qual.q_side, two_sides, sg, tu, vals, qual.noise, qual.conts, faint)
    if tack_span is not None:
        geo.tack_span = tuple(float((np.asarray(p) - o) @ u) for p in tack_span)
    if not light and getattr(settings, "joint", "auto") == "lap":
        # A lap's SWP is where the lower plate's top edge line alone meets the crevice: that
        # line comes from a longer stretch of the edge (LAP_TOP_EDGE_ACROSS_PX), everything
        # else (the sides' fits and qualities, which side is the lower plate) from the usual
        # one. Fitted for the lower side only, once _stepped_swp knows it.
        geo.lap_edge = functools.partial(_lap_edge, grey_f, o, u, nrm, half_box, edges, res)
    return _Refined(swp, [cw[-1], cw[1]], qual.fit, qual.contrast, qual.symmetry, (2 if two_sides else 1), bdirs, jog, wfit,
                    blurs, [cw_plain[-1], cw_plain[1]], geo, _edge_slope.coarse_directions(beta, u, nrm))


def _patch_half_box(light: bool, tack_span) -> int:
    """Half the side (px) of the refinement's patch: the EWP (light) is an extra, reported at
    lower precision, and a smaller patch halves its fits; with a tack the patch reaches the band
    before the tack."""
    half_box = 18 if light else 26
    if tack_span is not None:
        half_box += int(math.ceil(float(np.linalg.norm(np.subtract(*tack_span)))))
    return half_box


def _top_edge_lines(edges: "_TopEdgeFits", patch, light: bool, joint: str):
    """The plates' top edge lines per side (a side with none takes the other's), the plain fits'
    positions and the faint side (None); None when no line was fitted."""
    res, plain = edges.fit(patch.sg, patch.tu, patch.vals, TOP_EDGE_ACROSS_PX)
    if not res:
        return None
    for side in (-1, 1):
        if side not in res:
            res[side] = res[-side]
    # a faint side's line is pulled off by the plate's texture: the clear side's is used for both
    # (auto mode only: a declared butt accepts a stagger, a lap or tee needs both lines)
    faint = None if light or joint != "auto" else _faint.faint_side(res, STEP_JOG_PX)
    if faint is not None:
        res[faint] = res[-faint]
    return res, plain, faint


def _boundary_directions(res: dict, u: np.ndarray, nrm: np.ndarray) -> dict:
    """Per side, the unit direction of its top edge line, pointing away from the seam."""
    bdirs = {}
    for side in (-1, 1):
        d = res[side][1] * u + nrm
        bdirs[side] = side * d / _norm2(d)
    return bdirs


def _top_edge_jog(edges: "_TopEdgeFits", patch, res: dict) -> float:
    """How far apart (px along the seam) the two sides' top edge lines meet the seam. They meet
    at one point in a butt or V joint; a lap's upper plate (a tee's web) stands above the lower
    plate, its top edge displaced along the seam by the step's height."""
    jog = float(abs(res[1][0] - res[-1][0]))
    if jog > STEP_JOG_PX and _edge_slope.JOG_AT_COARSE_SLOPE:
        jog = _edge_slope.jog_at_coarse_slope(edges, patch.sg, patch.tu, patch.vals, TOP_EDGE_ACROSS_PX, jog)
    return jog


def _noise_sigma_patch(vals: np.ndarray) -> float:
    v = np.asarray(vals, np.float64)
    d = v[1:] - v[:-1]  # = np.diff(v)
    return float(1.4826 * _fit.fast_median(np.abs(d - _fit.fast_median(d))) / _SQRT2) + 0.5


_SQRT2 = math.sqrt(2.0)  # (= np.sqrt(2): both correctly rounded)
