"""The seam in 3D: the 2D seam lines of both views matched against the epipolar lines.

Three steps, each its own function:

1. :func:`refine_centreline` — the detector's coarse seam line (``ImageDetection.seam_px``)
   refined to sub-pixel: a blurred dark band is fitted (``vision.fit.fit_seam_profile``) to a
   short patch across the seam at every sample.
2. :func:`match_epipolar` — for every left sample the right seam line is cut by the sample's
   epipolar line (undistorted normalised coordinates), and the two pixels triangulated by the
   midpoint rule. How well the cut is determined depends on the angle between the right seam
   and the epipolar line: a lateral error ``e`` of the seam line moves the cut by
   ``e / sin(angle)`` along the line, i.e. in depth. Points whose angle is below
   ``seam.min_epipolar_angle_deg`` are *poorly determined* and marked so.
3. :func:`measure_seam` — the plates either side of the seam are measured by aligning the
   rectified views over a strip beside the seam (:mod:`swpd.stereo.surface`); a poorly
   determined point is placed on that surface instead (the seam lies on it: its left-image
   position with the surface's disparity there), and keeps its mark. The surface also gives
   the normal at the SWP.

All 3D results are in the left-camera frame (mm); :mod:`swpd.torch` turns them into the
robot base frame and the seam frame. Nothing here raises for bad image content: the result
says why it is not usable (``reason``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..vision import fit as _fit
from .triangulate import fundamental_matrix, triangulate_many, undistort_normalised

#: Half extent (px) of the patch fitted at each seam sample: along and across the seam.
PATCH_ALONG_PX = 4.0
PATCH_ACROSS_PX = 7.0
#: A refined centre further than this from its prediction is a failed fit (px).
MAX_REFINE_SHIFT_PX = 3.0
#: The first pass's limit: samples the coarse line misses by more are tracked from their neighbours.
COARSE_SHIFT_PX = 1.0
TANGENT_SKIP_MM = 1.5
#: Near the SWP the coarse line is replaced by a straight lead-in from the SWP, refined by
#: tracking from beyond it (px); closer than START_CLEAR_PX the band's patch would straddle
#: the plate's end: the lead-in stays straight there.
START_DROP_PX = 24.0
START_CLEAR_PX = 7.0
#: The image tangent at the SWP: from the refined samples up to this arc length (px).
TANGENT_REACH_PX = 30.0


@dataclass(frozen=True)
class CentreLine:
    """A seam centre line in raw pixels: points (N, 2), unit tangents (N, 2), fit ok (N,)."""

    points: np.ndarray
    tangents: np.ndarray
    ok: np.ndarray


@dataclass(frozen=True)
class EpipolarMatch:
    """Per left sample: the matched right pixel (NaN when the epipolar line misses the right
    seam), the sine of the angle between the right seam and the epipolar line there, and the
    midpoint triangulation (left-camera frame, mm)."""

    left_px: np.ndarray        # (N, 2)
    right_px: np.ndarray       # (N, 2)
    crossing_sine: np.ndarray  # (N,)
    point_mm: np.ndarray       # (N, 3)
    ray_gap_mm: np.ndarray     # (N,)


def _tangents(points: np.ndarray) -> np.ndarray:
    if len(points) < 2:  # a line of the start alone has no direction
        return np.zeros_like(points, dtype=np.float64)
    d = np.gradient(points, axis=0)
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return d / np.where(n > 0, n, 1.0)


def _patch(grey: np.ndarray, centre: np.ndarray, u: np.ndarray, nrm: np.ndarray):
    """Bilinear samples of ``grey`` on a grid (s along u, t along nrm) about ``centre``."""
    s, t = np.meshgrid(np.arange(-PATCH_ALONG_PX, PATCH_ALONG_PX + 0.5, 1.0),
                       np.arange(-PATCH_ACROSS_PX, PATCH_ACROSS_PX + 0.25, 0.5), indexing="ij")
    xy = centre + s[..., None] * u + t[..., None] * nrm
    mx = xy[..., 0].astype(np.float32)
    my = xy[..., 1].astype(np.float32)
    vals = cv2.remap(grey, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return s, t, vals.astype(np.float64)


def _refine_one(grey32: np.ndarray, p: np.ndarray, u: np.ndarray, width0: float,
                max_shift: float = MAX_REFINE_SHIFT_PX) -> np.ndarray | None:
    """The band centre near ``p`` across unit direction ``u``, or None (no band / too far)."""
    h, w = grey32.shape[:2]
    if not (PATCH_ACROSS_PX <= p[0] < w - PATCH_ACROSS_PX and PATCH_ACROSS_PX <= p[1] < h - PATCH_ACROSS_PX):
        return None
    nrm = np.array([-u[1], u[0]])
    s, t, vals = _patch(grey32, p, u, nrm)
    prof = _fit.fit_seam_profile(s, t, vals, width0=width0, curvature=False)
    if prof is None or not prof.converged or prof.contrast <= 0:
        return None
    shift = float(prof.centre(0.0))
    return None if abs(shift) > max_shift else p + shift * nrm


def _predict(points: np.ndarray, ok: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Where sample ``i`` should be and the seam's direction there, extrapolated from the two
    refined samples nearest to it on one side (the detector's polynomial can stray several px
    from an S-curve near its ends, and its tangent with it)."""
    for step in (-1, 1):
        j = [k for k in range(i + step, i + 7 * step, step) if 0 <= k < len(points) and ok[k]][:2]
        if len(j) == 2:
            a, b = points[j[0]], points[j[1]]
            d = a - b
            n = float(np.linalg.norm(d))
            if n > 0:
                return a + d * (i - j[0]) / (j[0] - j[1]), d / n
    return None


def _from_start(pts: np.ndarray, start_px) -> np.ndarray:
    """The coarse line with its first START_DROP_PX replaced by the straight run from the
    start point (the SWP, located by the detector's own end fits): a seam polynomial fitted to
    the whole seam can stray from it by several px at the end."""
    start = np.asarray(start_px, dtype=np.float64)
    keep = pts[np.linalg.norm(pts - start, axis=1) > START_DROP_PX]
    if len(keep) == 0:
        return np.vstack([start, pts[1:]])
    gap = float(np.linalg.norm(keep[0] - start))
    n = max(int(np.ceil(gap / 2.0)), 1)
    lead = start + (keep[0] - start) * (np.arange(n) / n)[:, None]
    return np.vstack([lead, keep])


def _end_zones(pts: np.ndarray, has_start: bool) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the samples near the seam's ends: (tracked only - not refined from the coarse
    line, within START_DROP_PX of an end; never refined - within START_CLEAR_PX, where the
    band's patch straddles the plate's end). The start (the SWP) itself is in neither."""
    tracked = np.zeros(len(pts), dtype=bool)
    never = np.zeros(len(pts), dtype=bool)
    ends = ([pts[0]] if has_start else []) + [pts[-1]]
    for e in ends:
        d = np.linalg.norm(pts - e, axis=1)
        tracked |= d <= START_DROP_PX
        never |= d <= START_CLEAR_PX
    if has_start:
        tracked[0] = never[0] = False
    return tracked, never


def _track(grey32, out, ok, never, width0: float, passes: int) -> None:
    """Refine the remaining samples from their refined neighbours' prediction (in place)."""
    for _ in range(passes):
        fixed = 0
        for i in np.flatnonzero(~ok & ~never):
            guess = _predict(out, ok, int(i))
            r = None if guess is None else _refine_one(grey32, guess[0], guess[1], width0)
            if r is not None:
                out[i], ok[i] = r, True
                fixed += 1
        if not fixed:
            break


def refine_centreline(grey, seam_px, width_px: float = 2.0, start_px=None, passes: int = 20) -> CentreLine:
    """Sub-pixel band centres along the coarse seam line ``seam_px`` (M, 2) in ``grey``.

    First where the coarse line is already on the band (within COARSE_SHIFT_PX: near an end a
    polynomial fitted to the whole seam can stray onto the plate's end wall), then tracked
    from the refined neighbours (``passes`` times, growing by a sample a pass). ``start_px``
    (the SWP) becomes the first point as it is, joined by a straight lead-in to the first
    refined sample; at the far end the unrefined samples are dropped (the EWP is located
    coarsely: the line ends short of it)."""
    pts = np.asarray(seam_px, dtype=np.float64).reshape(-1, 2)
    if start_px is not None:
        pts = _from_start(pts, start_px)
    grey32 = np.asarray(grey, dtype=np.float32)
    tang = _tangents(pts)
    width0 = max(float(width_px), 1.0)
    tracked, never = _end_zones(pts, start_px is not None)
    out = pts.copy()
    ok = np.zeros(len(pts), dtype=bool)
    ok[0] = start_px is not None
    for i in np.flatnonzero(~tracked & ~ok):
        r = _refine_one(grey32, pts[i], tang[i], width0, COARSE_SHIFT_PX)
        if r is not None:
            out[i], ok[i] = r, True
    _track(grey32, out, ok, never, width0, passes)
    last = int(np.flatnonzero(ok)[-1]) if ok.any() else len(pts) - 1
    out, ok = out[:last + 1], ok[:last + 1]
    refined = np.flatnonzero(ok[1:]) + 1
    if start_px is not None and len(refined) and refined[0] > 1:
        k = int(refined[0])
        idx = np.arange(1, k)
        out[idx] = out[0] + (idx / k)[:, None] * (out[k] - out[0])
    return CentreLine(out, _tangents(out), ok)


def _normalised_lines(calib, left_px: np.ndarray) -> np.ndarray:
    """Epipolar lines (N, 3) in the right camera's normalised plane for raw left pixels."""
    nl = undistort_normalised(calib.K1, calib.D1, left_px)
    hl = np.column_stack([nl, np.ones(len(nl))])
    t = np.asarray(calib.T, dtype=float).reshape(3)
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    essential = tx @ np.asarray(calib.R, dtype=float)
    lines = hl @ essential.T
    return lines / np.hypot(lines[:, 0], lines[:, 1])[:, None]


def _cut(line: np.ndarray, poly: np.ndarray, near: np.ndarray | None = None) -> tuple[int, float] | None:
    """The segment of ``poly`` (normalised coords) the line crosses: (index, fraction). A curve
    can cross one line several times (an S-curve): the crossing nearest ``near`` (normalised)
    is taken, else the one where the line passes closest to a vertex."""
    d = poly @ line[:2] + line[2]
    j = np.flatnonzero(np.sign(d[:-1]) * np.sign(d[1:]) <= 0)
    if len(j) == 0:
        return None
    if near is not None and np.all(np.isfinite(near)):
        k = int(j[np.argmin(np.linalg.norm(poly[j] - near, axis=1))])
    else:
        k = int(j[np.argmin(np.abs(d[j]))])
    den = d[k] - d[k + 1]
    return k, (float(d[k] / den) if den != 0 else 0.0)


def match_epipolar(calib, left: CentreLine, right: CentreLine,
                   expected_right_px: np.ndarray | None = None) -> EpipolarMatch:
    """Cut the right seam line with each left sample's epipolar line and triangulate.

    ``expected_right_px`` (N, 2), where known (the plate surface's prediction), picks the
    crossing when the line cuts the right seam more than once."""
    lp = left.points
    rp_raw = right.points[right.ok] if right.ok.any() else right.points
    rn = undistort_normalised(calib.K2, calib.D2, rp_raw)
    lines = _normalised_lines(calib, lp)
    near = None
    if expected_right_px is not None:
        near = undistort_normalised(calib.K2, calib.D2, np.nan_to_num(expected_right_px, nan=-1e6))
    right_px = np.full_like(lp, np.nan)
    sine = np.zeros(len(lp))
    for i, line in enumerate(lines):
        hit = _cut(line, rn, None if near is None else near[i]) if len(rn) >= 2 else None
        if hit is None:
            continue
        k, f = hit
        right_px[i] = rp_raw[k] + f * (rp_raw[k + 1] - rp_raw[k])
        seg = rn[k + 1] - rn[k]
        seg_len = float(np.hypot(*seg))
        if seg_len > 0:
            # |sin| of the angle between the seam segment and the line (whose normal is line[:2])
            sine[i] = abs(float(seg @ line[:2])) / seg_len
    good = np.all(np.isfinite(right_px), axis=1)
    point = np.full((len(lp), 3), np.nan)
    gap = np.full(len(lp), np.nan)
    if good.any():
        tri = triangulate_many(calib, lp[good], right_px[good])
        point[good] = tri["point_mm"]
        gap[good] = tri["ray_gap_mm"]
    return EpipolarMatch(lp, right_px, sine, point, gap)


def left_rays(calib, left_px: np.ndarray) -> np.ndarray:
    """Unit directions (N, 3) of the left camera's rays through raw pixels."""
    nl = undistort_normalised(calib.K1, calib.D1, np.asarray(left_px, float).reshape(-1, 2))
    h = np.column_stack([nl, np.ones(len(nl))])
    return h / np.linalg.norm(h, axis=1, keepdims=True)


def crossing_angle_deg(sine: np.ndarray) -> np.ndarray:
    return np.degrees(np.arcsin(np.clip(sine, 0.0, 1.0)))


def epipolar_direction_px(calib, left_px) -> np.ndarray:
    """Unit direction of the left epipolar line through each raw left pixel (for reports)."""
    F = fundamental_matrix(calib)
    nl = undistort_normalised(calib.K1, calib.D1, np.asarray(left_px, float).reshape(-1, 2))
    ul = np.column_stack([nl, np.ones(len(nl))]) @ np.asarray(calib.K1).T
    # the left epipole e_l: F e_l = 0; the left line through p is e_l x p
    e = np.linalg.svd(F)[2][-1]
    lines = np.cross(np.broadcast_to(e, ul.shape), ul)
    d = np.column_stack([lines[:, 1], -lines[:, 0]])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def arc_length(points: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def _whole_steps(total: float, spacing_mm: float) -> tuple[int, bool]:
    """How many whole ``spacing_mm`` steps fit in ``total`` (mm), and whether a piece is left
    over (then the last point is one more)."""
    n = int(math.floor(total / spacing_mm))
    return n, total - n * spacing_mm > 1e-6


def resampled_count(points: np.ndarray, spacing_mm: float) -> int:
    """How many points :func:`resample` gives, without making them (a seam measured far off
    would be millions)."""
    total = float(arc_length(points)[-1])
    if total <= 0 or not math.isfinite(total):
        return 1
    n, tail = _whole_steps(total, spacing_mm)
    return n + 1 + int(tail)


def resample(points: np.ndarray, spacing_mm: float, flags: np.ndarray | None = None):
    """Points (N, 3) re-spaced every ``spacing_mm`` along the polyline from its first point.

    Returns (points (M, 3), flags (M,) — a resampled point is flagged when either polyline
    vertex it lies between is), the last point always included.
    """
    s = arc_length(points)
    total = float(s[-1])
    if total <= 0 or not math.isfinite(total):
        return points[:1].copy(), (np.zeros(1, bool) if flags is None else flags[:1].copy())
    n, tail = _whole_steps(total, spacing_mm)
    targets = np.arange(n + 1) * spacing_mm
    if tail:
        targets = np.append(targets, total)
    out = np.column_stack([np.interp(targets, s, points[:, k]) for k in range(3)])
    if flags is None:
        return out, np.zeros(len(out), bool)
    j = np.clip(np.searchsorted(s, targets, side="right") - 1, 0, len(s) - 2)
    out_flags = flags[j] | flags[j + 1]
    return out, out_flags




def tangent_at_start(points: np.ndarray, reach_mm: float) -> np.ndarray | None:
    """Unit tangent at the first point, pointing along the polyline: the derivative at 0 of a
    quadratic in arc length fitted to the points within ``reach_mm`` (a chord's direction
    would be off by half the turn over it on an arc); None for fewer than 5 usable points."""
    good = np.all(np.isfinite(points), axis=1)
    p = points[good]
    if len(p) < 5:
        return None
    s = arc_length(p)
    # (the first 1.5 mm left out: the band's fit there straddles the plate's end)
    near = (s >= TANGENT_SKIP_MM) & (s <= reach_mm)
    if near.sum() < 5:
        near = np.arange(len(p)) < 5
    coeffs = np.polyfit(s[near], p[near], 2)  # (3, 3): rows s^2, s, 1
    d = coeffs[1]
    n = float(np.linalg.norm(d))
    return d / n if n > 0 else None


def image_tangent_at_start(line: CentreLine, reach_px: float = TANGENT_REACH_PX) -> np.ndarray | None:
    """Unit tangent (2,) of the refined image line at its first sample, towards the rest: the
    derivative at the start of a quadratic (in arc length) through the refined samples
    within ``reach_px`` beyond the first one (the start itself, the detector's SWP, is not
    used: its own error, up to ~0.5 px, would tilt the tangent by degrees)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line.points, axis=0), axis=1))])
    use = line.ok & (s > 0) & (s <= reach_px)
    use[0] = False
    if use.sum() < 4:
        return None
    coeffs = np.polyfit(s[use], line.points[use], 2)
    d = coeffs[1]
    n = float(np.linalg.norm(d))
    return d / n if n > 0 else None
