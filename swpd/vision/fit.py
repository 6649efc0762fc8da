"""Curve fitting for the coarse step, and the sub-pixel edge models of the refinement.

Paper: Chen et al., Industrial Robot 37/1 (2010), section 3.1, equation (1): least-squares
polynomial f(x) = a0 + a1 x + ... + an x^n through an edge's point set, A = (B^T B)^-1 B^T Y,
and the intersection of the seam-edge and boundary functions as the initial SWP.

Two departures, both to keep eq. (1) usable on real edge sets: the polynomial is fitted in a
frame aligned with the point set (its principal axis), so near-vertical curves are functions
too; and the fit is iterated with outlier rejection (points further than ``reject`` robust
standard deviations are dropped), so a stray edge pixel does not bend the curve.

The sub-pixel models (:func:`fit_seam_profile`, :func:`fit_step_edge`) are least-squares fits
(Levenberg-Marquardt) of blurred step models to the grey values of the pixels themselves, so
no interpolation bias enters; the blur is a free parameter. The models' residuals, Jacobians
and the solver are compiled (:mod:`swpd.vision.stepfit`); this module chooses their start
values, bounds and which fit to keep.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np

from . import stepfit

__all__ = [
    "Curve",
    "fit_curve",
    "intersect_curves",
    "fit_line",
    "line_intersection",
    "SeamProfile",
    "fit_seam_profile",
    "StepEdge",
    "fit_step_edge",
    "normal_cdf",
]


@dataclass(frozen=True)
class Curve:
    """A fitted curve t = f(s) in an aligned frame: ``origin`` + s*``direction`` + t*``normal``.

    ``coeffs`` are numpy.polyval coefficients (highest power first) of f in the scaled
    abscissa x = (s - s_mean) / s_scale; ``s_range`` the span
    of the inlier points; ``rms`` the inliers' RMS residual (px); ``n_inliers`` their count.
    """

    origin: np.ndarray
    direction: np.ndarray
    coeffs: np.ndarray
    s_range: tuple[float, float]
    rms: float
    n_inliers: int
    inliers: np.ndarray  # bool mask over the input points
    s_mean: float = 0.0  # the polynomial is in x = (s - s_mean) / s_scale (conditioning)
    s_scale: float = 1.0

    @property
    def normal(self) -> np.ndarray:
        return np.array([-self.direction[1], self.direction[0]])

    @functools.cached_property
    def _nrm(self) -> np.ndarray:  # ``normal``, built once (internal use: never modified)
        return np.array([-self.direction[1], self.direction[0]])

    def to_frame(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = np.asarray(xy, dtype=np.float64).reshape(-1, 2) - self.origin
        return d @ self.direction, d @ self._nrm

    def t_at(self, s: np.ndarray | float) -> np.ndarray:
        return horner(self.coeffs, (np.asarray(s, dtype=np.float64) - self.s_mean) / self.s_scale)

    def point_at(self, s: np.ndarray | float) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        t = self.t_at(s)
        return self.origin + s[..., None] * self.direction + np.asarray(t)[..., None] * self._nrm

    def tangent_at(self, s: float) -> np.ndarray:
        x = (s - self.s_mean) / self.s_scale
        # np.polyval(np.polyder(coeffs), x) and np.linalg.norm, the same operations without wrappers
        n = len(self.coeffs) - 1
        slope = float(horner(self.coeffs[:-1] * np.arange(n, 0, -1), x)) / self.s_scale if n > 0 else 0.0
        v = self.direction + slope * self._nrm
        return v / math.sqrt(v.dot(v))

    def residuals(self, xy: np.ndarray) -> np.ndarray:
        s, t = self.to_frame(xy)
        return t - self.t_at(s)

    def sample(self, s0: float, s1: float, step: float = 0.5) -> np.ndarray:
        n = max(2, int(np.ceil(abs(s1 - s0) / step)) + 1)
        return self.point_at(linspace(s0, s1, n))


def horner(coeffs: np.ndarray, x):
    """np.polyval(coeffs, x): the same operations in the same order (Horner's rule from a zero
    start), without its wrapper's conversions and zeros_like, which cost more than the sum on
    the short curves here."""
    y = x * 0.0 + coeffs[0]
    for c in coeffs[1:]:
        y = y * x + c
    return y


def vander(x: np.ndarray, n: int) -> np.ndarray:
    """np.vander(x, n) of a float64 1-D array: the same powers, by the same multiply.accumulate
    (its wrapper's checks and dtype promotion cost more than the powers on the short fits here)."""
    v = np.empty((x.shape[0], n))
    tmp = v[:, ::-1]
    if n > 0:
        tmp[:, 0] = 1
    if n > 1:
        tmp[:, 1:] = x[:, None]
        np.multiply.accumulate(tmp[:, 1:], out=tmp[:, 1:], axis=1)
    return v


def line_polyfit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(slope, intercept) = np.polyfit(x, y, 1) of two float64 1-D arrays: its operations in its
    order (the scaled Vandermonde matrix, np.linalg.lstsq with its rcond), without its checks."""
    x, y = x + 0.0, y + 0.0  # (as np.polyfit: -0.0 -> 0.0, which LAPACK's reflections tell apart)
    lhs = vander(x, 2)
    scale = np.sqrt((lhs * lhs).sum(axis=0))
    lhs /= scale
    c, _, rank, _ = np.linalg.lstsq(lhs, y, len(x) * _EPS)
    if rank != 2:
        warnings.warn("Polyfit may be poorly conditioned", np.exceptions.RankWarning, stacklevel=2)
    c = c / scale
    return c[0], c[1]


_EPS = float(np.finfo(np.float64).eps)


def linspace(start: float, stop: float, num: int) -> np.ndarray:
    """np.linspace(start, stop, num) of two real scalars and num >= 2: its operations in its
    order (arange times the step, plus the start, the last sample set to ``stop``), without its
    wrapper's conversions."""
    start, stop = float(start), float(stop)
    delta = stop - start
    div = num - 1
    y = np.arange(0, num, dtype=np.float64)
    step = delta / div
    if step == 0:  # (denormal steps: numpy's gh-5437 branch)
        y /= div
        y *= delta
    else:
        y *= step
    y += start
    y[-1] = stop
    return y


def fast_median(x: np.ndarray) -> float:
    """Median of a 1-D array via one np.partition (np.median's overhead dominates on small arrays)."""
    # a private copy partitioned in place (np.partition's wrapper and its second copy cost more
    # than the partition on the small arrays here); the order statistics are the same
    a = np.array(x, dtype=np.float64).reshape(-1)
    n = a.shape[0]
    if n == 0:
        return float("nan")
    k = n // 2
    if n >= 2048:
        h = _halves_histogram(a)
        if h is not None:  # the same order statistics, from a histogram
            cum, lo = h
            v1 = (lo + int(np.searchsorted(cum, k, side="right"))) / 2
            if n % 2:
                return float(v1)
            v0 = (lo + int(np.searchsorted(cum, k - 1, side="right"))) / 2
            return float(0.5 * (v0 + v1))
    if n % 2:
        a.partition(k)
        return float(a[k])
    a.partition((k - 1, k))
    return float(0.5 * (a[k - 1] + a[k]))


def axis_medians(vals: np.ndarray, axis: int) -> np.ndarray:
    """np.median(vals, axis=axis) of a 2-D array, the same values from one np.partition
    (np.median's wrapper costs ~7x the partition on the small arrays here)."""
    v = vals if axis == 0 else vals.T
    n = v.shape[0]
    k = n // 2
    if n == 0:  # (no samples: NaN, as np.median gives)
        return np.full(v.shape[1:], np.nan)
    if n % 2:
        return np.partition(v, k, axis=0)[k]
    part = np.partition(v, (k - 1, k), axis=0)
    return (part[k - 1] + part[k]) / 2


def _halves_histogram(a: np.ndarray):
    """For a float64 array of multiples of 0.5 spanning < 4096 halves (the ridge map's grey
    levels, their deviations from a median) with no -0.0: (cumulative counts of 2 a - lo, lo);
    else None. np.partition is slow on such arrays (many equal keys); the histogram gives the
    same order statistics exactly (the values are exact in float64)."""
    b = a * 2.0
    lo, hi = float(b.min()), float(b.max())
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo >= 4096:
        return None
    bi = b.astype(np.int64)
    if not np.all(bi == b):
        return None
    if lo <= 0 and np.any(np.signbit(b) & (b == 0)):  # -0.0 would come back as +0.0
        return None
    lo = int(lo)
    return np.cumsum(np.bincount(bi - lo)), lo


def fast_quantile(x: np.ndarray, q: float) -> float:
    """The ``q``-th percentile (0..100, nearest rank) via one np.partition."""
    a = np.array(x, dtype=np.float64).reshape(-1)
    if a.shape[0] == 0:
        return float("nan")
    k = int(round(q / 100.0 * (a.shape[0] - 1)))
    a.partition(k)
    return float(a[k])


def _principal_frame(p: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sw = _ADD(w)  # (= w.sum() and .sum(axis=0), without the method's wrapper)
    mu = _ADD(p * w[:, None], axis=0) / sw
    d = p - mu
    cov = (d * w[:, None]).T @ d / sw
    evals, evecs = np.linalg.eigh(cov)
    u = evecs[:, 1]
    if u[0] < 0 or (u[0] == 0 and u[1] < 0):
        u = -u
    return mu, u


def fit_curve(
    points: np.ndarray,
    degree: int = 3,
    weights: np.ndarray | None = None,
    direction: np.ndarray | None = None,
    origin: np.ndarray | None = None,
    iterations: int = 3,
    reject: float = 3.0,
    min_tol_px: float = 0.75,
) -> Curve | None:
    """Robust least-squares polynomial t = f(s) (paper eq. 1) in an aligned frame.

    The frame's axis is ``direction`` if given, else the weighted principal axis of the points.
    The degree is lowered when the points cannot support it (fewer than 4 points per
    coefficient). Returns None for fewer than 3 usable points.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    fin = np.isfinite(p)
    good = fin[:, 0] & fin[:, 1] & np.isfinite(w) & (w > 0)
    n_good = np.count_nonzero(good)  # (= good.sum(), cheaper)
    if n_good < 3:
        return None
    if direction is None or origin is None:
        mu, u = _principal_frame(p, w) if n_good == len(p) else _principal_frame(p[good], w[good])
        origin = mu if origin is None else np.asarray(origin, dtype=np.float64)
        direction = u if direction is None else direction
    u = np.asarray(direction, dtype=np.float64)
    u = u / math.sqrt(u.dot(u))  # = np.linalg.norm(u) (the same dot and sqrt)
    o = np.asarray(origin, dtype=np.float64)
    nrm = np.array([-u[1], u[0]])
    d = p - o
    s, t = d @ u, d @ nrm
    inl = good.copy()
    coeffs = np.array([0.0])
    s_mean, s_scale = 0.0, 1.0
    for _ in range(max(1, iterations)):
        m = np.count_nonzero(inl)
        if m < 3:
            return None
        si = s[inl]
        span = _MAX(si) - _MIN(si)  # = np.ptp (the reductions without ndarray.max's wrapper)
        deg = int(min(degree, max(0, m // 4 - 1), 1 if span < 6 else degree))
        deg = max(deg, 0)
        # centred, scaled abscissa keeps the normal equations well conditioned
        sc = max(span / 2, 1.0)
        sm = _ADD(si) / m  # = si.mean() (its sum, divided by the count)
        x = (si - sm) / sc
        ww = np.sqrt(w[inl])
        V = vander(x, deg + 1)
        Vw = V * ww[:, None]
        # normal equations A = (B^T B)^-1 B^T Y (eq. 1), well conditioned on the scaled abscissa;
        # a singular system (too few distinct abscissae) -> least squares
        tw = t[inl] * ww
        try:
            a = np.linalg.solve(Vw.T @ Vw, Vw.T @ tw)
        except np.linalg.LinAlgError:
            a, *_ = np.linalg.lstsq(Vw, tw, rcond=None)
        coeffs, s_mean, s_scale = a, sm, sc
        r = t - horner(coeffs, (s - sm) / sc)
        ri = r[inl]
        sigma = 1.4826 * fast_median(np.abs(ri - fast_median(ri))) if m > 3 else float(np.std(ri))
        tol = max(reject * sigma, min_tol_px)
        new = good & (np.abs(r) <= tol)
        if (new == inl).all():  # = np.array_equal (the same shapes)
            break
        inl = new
    n_in = int(np.count_nonzero(inl))
    if n_in < 3:
        return None
    ri = r[inl]  # r is the last fit's residual: (t - f((s - s_mean) / s_scale))
    rms = math.sqrt(_ADD(ri**2) / n_in)  # = np.sqrt(np.mean(ri**2)) (both correctly rounded)
    si = s[inl]
    return Curve(o, u, coeffs, (float(_MIN(si)), float(_MAX(si))), rms, n_in, inl, float(s_mean), float(s_scale))


#: 1-D reductions as ufunc methods: the same reductions as ndarray.max / min / sum without
#: their Python wrappers (a few of each per fit iteration)
_MAX, _MIN, _ADD = np.maximum.reduce, np.minimum.reduce, np.add.reduce


def intersect_curves(c1: Curve, c2: Curve, s1_lo: float, s1_hi: float, step: float = 0.5) -> np.ndarray | None:
    """Intersection of curve ``c1`` (searched for s1 in [s1_lo, s1_hi]) with curve ``c2``.

    Samples c1, evaluates the signed distance (in c2's frame) to c2, takes the sign change
    nearest the middle of the interval and refines it by a few secant steps. None if the
    curves do not cross in the interval.
    """
    if not (np.isfinite(s1_lo) and np.isfinite(s1_hi)) or s1_hi <= s1_lo:
        return None

    def g(s: np.ndarray) -> np.ndarray:
        xy = c1.point_at(s)
        return c2.residuals(xy.reshape(-1, 2))

    n = max(3, int(np.ceil((s1_hi - s1_lo) / step)) + 1)
    ss = linspace(s1_lo, s1_hi, n)
    gv = g(ss)
    sc = (np.sign(gv[:-1]) * np.sign(gv[1:]) <= 0).nonzero()[0]  # (= np.flatnonzero)
    if len(sc) == 0:
        return None
    mid = 0.5 * (s1_lo + s1_hi)
    i = sc[np.argmin(np.abs(ss[sc] - mid))]
    a, b, ga, gb = ss[i], ss[i + 1], gv[i], gv[i + 1]
    # g at one s for the secant steps: the element-wise operations of point_at, to_frame and
    # t_at on Python floats (the same IEEE operations in the same order), numpy's matmul (as in
    # to_frame, on the same (1, 2) array) for the two projections
    k1, k2 = c1.coeffs.tolist(), c2.coeffs.tolist()
    o1x, o1y = c1.origin.tolist()
    u1x, u1y = c1.direction.tolist()
    n1x, n1y = c1._nrm.tolist()
    o2x, o2y = c2.origin.tolist()
    u2, n2 = c2.direction, c2._nrm
    m1, sc1, m2, sc2 = c1.s_mean, c1.s_scale, c2.s_mean, c2.s_scale

    def g1(sv: float) -> float:
        x = (sv - m1) / sc1
        t1 = x * 0.0 + k1[0]
        for c in k1[1:]:
            t1 = t1 * x + c
        d = np.array([[o1x + sv * u1x + t1 * n1x - o2x, o1y + sv * u1y + t1 * n1y - o2y]])
        s2 = float((d @ u2)[0])
        x = (s2 - m2) / sc2
        t2 = x * 0.0 + k2[0]
        for c in k2[1:]:
            t2 = t2 * x + c
        return float((d @ n2)[0]) - t2

    for _ in range(6):
        if gb == ga:
            break
        m = b - gb * (b - a) / (gb - ga)
        gm = g1(float(m))
        a, ga, b, gb = b, gb, m, gm
        if abs(gm) < 1e-6:
            break
    return c1.point_at(np.array([b]))[0]


def fit_line(points: np.ndarray, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """Total-least-squares line through points: (point on line, unit direction), None if < 2 points."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) < 2:
        return None
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=np.float64)
    mu, u = _principal_frame(p, w)
    return mu, u


def line_intersection(p1, d1, p2, d2) -> np.ndarray | None:
    """Intersection of the lines p1 + a d1 and p2 + b d2; None when (nearly) parallel."""
    A = np.array([[d1[0], -d2[0]], [d1[1], -d2[1]]], dtype=np.float64)
    if abs(np.linalg.det(A)) < 1e-9:
        return None
    a, _ = np.linalg.solve(A, np.asarray(p2, float) - np.asarray(p1, float))
    return np.asarray(p1, float) + a * np.asarray(d1, float)


# ----------------------------------------------------------------------------------------
# Sub-pixel models

_SQRT2 = np.sqrt(2.0)


def normal_cdf(z: np.ndarray) -> np.ndarray:
    """Standard normal CDF (Abramowitz-Stegun 7.1.26 erf, |error| < 1.5e-7); no scipy needed."""
    x = np.asarray(z, dtype=np.float64) / _SQRT2
    ax = np.abs(x)
    t = 1.0 / (1.0 + 0.3275911 * ax)
    y = 1.0 - (((((1.061405429 * t - 1.453152027) * t) + 1.421413741) * t - 0.284496736) * t + 0.254829592) * t * np.exp(-ax * ax)
    return 0.5 * (1.0 + np.sign(x) * y)


@dataclass(frozen=True)
class SeamProfile:
    """Sub-pixel seam across-profile fitted in a local (s, t) frame.

    The seam centre is t = c0 + c1 s + c2 s^2; its edges are at centre -/+ width/2. ``level_neg``
    / ``level_pos`` are the plate levels on the t < 0 / t > 0 sides, ``level_gap`` the band's
    (the mean of its two halves' levels for a V-groove),
    ``blur`` the Gaussian sigma (px); ``rms`` the residual RMS (grey levels), ``n`` pixels used.
    """

    c: np.ndarray
    width: float
    level_neg: float
    level_pos: float
    level_gap: float
    blur: float
    rms: float
    n: int
    converged: bool

    def centre(self, s):
        if isinstance(s, (float, np.floating)):  # one point: the same operations on Python floats
            c0, c1, c2 = self.c.tolist()
            return np.float64(c0 + c1 * s + c2 * (s * s))
        return self.c[0] + self.c[1] * s + self.c[2] * np.asarray(s) ** 2

    @property
    def contrast(self) -> float:
        """Depth of the gap below the darker plate (grey levels); after blur a narrow gap shows less."""
        return float(min(self.level_neg, self.level_pos) - self.level_gap)


def fit_seam_profile(s: np.ndarray, t: np.ndarray, values: np.ndarray, width0: float, centre0: float = 0.0, curvature: bool = True) -> SeamProfile | None:
    """Fit a blurred dark band (two opposite blurred step edges) to pixel samples.

    I(s, t) = A + (G1 - A) Phi(z_l) + (G2 - G1) Phi(z_c) + (B - G2) Phi(z_r),
    z_l = (t - c(s) + w/2) / sigma, z_c = (t - c(s)) / sigma, z_r = (t - c(s) - w/2) / sigma

    with c(s) = c0 + c1 s (+ c2 s^2 when ``curvature``). The band's two halves have their own
    levels G1, G2: the two walls of a V-groove are lit differently, an I-gap has G1 = G2. The
    edges' midpoint is the seam centre: unbiased when the plates differ in brightness (A != B),
    unlike the darkness centroid. When the gap is narrower than the blur, w and the G's trade
    off but c stays well determined. Returns None when there are too few samples.
    """
    if width0 < 3.5:  # narrow I-gaps: one band level (two would be degenerate and slow)
        return _fit_band(s, t, values, width0, centre0, curvature)
    start = _band_start(s, t, values, width0, centre0)
    if start is None:
        return None
    s, t, v, A0, B0, G0, sspan = start
    p0 = np.array([A0, B0, G0, G0, 0.8, centre0, 0.0, 0.0, max(width0, 0.5)])
    lo = np.array([-50, -50, -50, -50, 0.3, centre0 - 6, -1.0, -2.0 / sspan, 0.0])
    hi = np.array([320, 320, 320, 320, 4.0, centre0 + 6, 1.0, 2.0 / sspan, 40.0])
    if not curvature:
        lo[7] = hi[7] = 0.0

    p, cost = stepfit.fit(stepfit.MODEL_BAND2, p0, lo, hi, s, t, v, (float(curvature),), iterations=12)
    A, B, G1, G2, sig, c0, c1, c2, w = p
    conv = bool(np.all(np.isfinite(p)) and lo[5] < c0 < hi[5])
    return SeamProfile(np.array([c0, c1, c2]), float(w), float(A), float(B), float(0.5 * (G1 + G2)), float(sig),
                       float(np.sqrt(cost / len(v))), len(v), conv)


def _band_start(s, t, values, width0: float, centre0: float):
    """Flattened samples and the start levels of a band fit: plate levels A0, B0 either side
    (medians beyond the band), band level G0 (a low quantile), the span along the seam; None
    when there are too few samples."""
    s = np.asarray(s, np.float64).ravel()
    t = np.asarray(t, np.float64).ravel()
    v = np.asarray(values, np.float64).ravel()
    if len(v) < 12:
        return None
    neg = v[t < centre0 - width0 / 2 - 1]
    pos = v[t > centre0 + width0 / 2 + 1]
    A0 = float(fast_median(neg)) if len(neg) else float(v.max())
    B0 = float(fast_median(pos)) if len(pos) else float(v.max())
    G0 = float(fast_quantile(v, 3))
    return s, t, v, A0, B0, G0, max(np.ptp(s), 1.0)


def _fit_band(s: np.ndarray, t: np.ndarray, values: np.ndarray, width0: float, centre0: float = 0.0, curvature: bool = True) -> SeamProfile | None:
    """Single-level band (I-gaps): the 8-parameter version of :func:`fit_seam_profile`."""
    start = _band_start(s, t, values, width0, centre0)
    if start is None:
        return None
    s, t, v, A0, B0, G0, sspan = start
    p0 = np.array([A0, B0, G0, 0.8, centre0, 0.0, 0.0, max(width0, 0.5)])
    lo = np.array([-50, -50, -50, 0.3, centre0 - 6, -1.0, -2.0 / sspan, 0.0])
    hi = np.array([320, 320, 320, 4.0, centre0 + 6, 1.0, 2.0 / sspan, 40.0])
    if not curvature:
        lo[6] = hi[6] = 0.0

    p, cost = stepfit.fit(stepfit.MODEL_BAND, p0, lo, hi, s, t, v, (float(curvature),), iterations=9)
    A, B, G, sig, c0, c1, c2, w = p
    conv = bool(np.all(np.isfinite(p)) and lo[4] < c0 < hi[4])
    return SeamProfile(np.array([c0, c1, c2]), float(w), float(A), float(B), float(G), float(sig), float(np.sqrt(cost / len(v))), len(v), conv)


#: ``strip`` double steps (fit_step_edge): kept when they lower the cost by this factor, with the
#: second step within STRIP_MAX_PX of the first; where the second step's fit starts (px beyond the first)
STRIP_GAIN = 0.9
STRIP_MAX_PX = 5.0
STRIP_STARTS = (1.5, 2.5, 6.0)


@dataclass(frozen=True)
class StepEdge:
    """Sub-pixel (possibly double) step edge along s in a local (s, t) frame.

    The first edge (nearest the plate interior) is s = b0 + b1 t; an optional second edge at
    ``height`` px beyond it (a visible side wall) with level ``level_mid`` between them.
    """

    b: np.ndarray
    height: float
    level_in: float
    level_mid: float
    level_out: float
    blur: float
    rms: float
    n: int
    double: bool

    def position(self, t):
        return self.b[0] + self.b[1] * np.asarray(t)

    @property
    def contrast(self) -> float:
        return float(abs(self.level_in - self.level_mid))


def fit_step_edge(s: np.ndarray, t: np.ndarray, values: np.ndarray, b0: float = 0.0, double: bool = True, noise: float = 0.0,
                  strip: bool = False, slope: float | None = None) -> StepEdge | None:
    """Fit a blurred step along s (levels level_in for s < b(t), level_out beyond) to pixel samples.

    With ``double`` a second step (a side wall below the top edge) ``height`` px further is fitted
    as well and kept when it lowers the residual clearly; the first step is the top edge. The
    double step is only tried when the single step leaves a residual RMS above 1.5 x ``noise``
    + 0.5 (``noise`` = the expected RMS of a good fit; 0 always tries). ``strip``: always try it
    and keep it when it lowers the cost by 10 % with a second step within STRIP_MAX_PX (a narrow
    strip beyond the edge - the visible side wall, the cast shadow on the table - that the
    texture noise hides from the RMS test). ``slope``: the edge's slope b1 held at that value
    (:mod:`.edge_slope`). Returns None when there are too few samples.
    """
    s = np.asarray(s, np.float64).ravel()
    t = np.asarray(t, np.float64).ravel()
    v = np.asarray(values, np.float64).ravel()
    if len(v) < 10:
        return None
    inn = v[s < b0 - 1.5]
    out = v[s > b0 + 1.5]
    P0 = float(fast_median(inn)) if len(inn) else float(v.mean())
    T0 = float(fast_median(out)) if len(out) else float(v.mean())

    lo1 = np.array([-50, -50, 0.3, b0 - 5, -3.0, -20.0, -20.0])
    hi1 = np.array([320, 320, 4.0, b0 + 5, 3.0, 20.0, 20.0])
    if slope is not None:
        lo1[4] = hi1[4] = slope  # (lo == hi: held)
    p1, cost1 = stepfit.fit(stepfit.MODEL_STEP, [P0, T0, 0.8, b0, 0.0 if slope is None else slope, 0.0, 0.0], lo1, hi1, s, t, v)
    best = StepEdge(np.array([p1[3], p1[4]]), 0.0, float(p1[0]), float(p1[1]), float(p1[1]), float(p1[2]), float(np.sqrt(cost1 / len(v))), len(v), False)
    if not double or (not strip and best.rms <= 1.5 * noise + 0.5):
        return best
    found = _double_step_fit(s, t, v, b0, p1, T0, strip)
    if found is None:
        return best
    return _kept_double_step(found[0], found[1], cost1, strip, len(v)) or best


def _double_step_fit(s, t, v, b0: float, p1: np.ndarray, T0: float, strip: bool):
    """:func:`fit_step_edge`'s double step from its single step ``p1``: (parameters, cost) of the
    best start, None when none fits in the samples.

    Residual structure beyond the first edge suggests a second level: a side wall, or (strip)
    the shadowed strip of table next to the plate. A strip's second step has its own blur (a
    cast shadow's penumbra, the wall's shading) and its far level a ramp (the contact shadow's
    recovery): with the first step's blur and a flat far level the fit trades the first edge's
    position against the misfit beyond it. Without ``strip``: one blur, a flat far level."""
    smax = float(s.max())
    best_d = None
    for h0 in STRIP_STARTS if strip else (2.5, 6.0):
        if p1[3] + h0 > smax - 1:
            continue
        g_hi = 20.0 if strip else 0.0
        lo2 = np.array([-50, -50, -50, 0.3, b0 - 5, -3.0, _double_min_height(strip), 0.3, -g_hi])
        hi2 = np.array([320, 320, 320, 4.0, b0 + 5, 3.0, 30.0, 4.0, g_hi])
        mid = float(fast_median(v[(s > p1[3] + 0.5) & (s < p1[3] + h0)])) if np.any((s > p1[3] + 0.5) & (s < p1[3] + h0)) else T0
        if strip:
            p2, cost2 = stepfit.fit(stepfit.MODEL_STEP2, [p1[0], mid, p1[1], p1[2], p1[3], p1[4], h0, p1[2], 0.0], lo2, hi2, s, t, v)
        else:  # one blur for both steps, a flat far level
            q2, cost2 = stepfit.fit(stepfit.MODEL_STEP2_ONE_BLUR, [p1[0], mid, p1[1], p1[2], p1[3], p1[4], h0], lo2[:7], hi2[:7], s, t, v)
            p2 = np.concatenate([q2, [q2[3], 0.0]])
        if best_d is None or cost2 < best_d[1]:
            best_d = (p2, cost2)
    return best_d


def _double_min_height(strip: bool) -> float:
    """The double step's least height (px): a strip's may be narrower than a side wall's."""
    return 0.8 if strip else 1.0


def _kept_double_step(p2: np.ndarray, cost2: float, cost1: float, strip: bool, n: int) -> StepEdge | None:
    """The double step ``p2`` as a StepEdge when it explains clearly more than the single step
    (cost ``cost1``) and both its steps are real, else None."""
    P, W, T, sig, c0, c1, hgt, sig2, gT = p2
    gain_ok = cost2 < STRIP_GAIN * cost1 and hgt <= STRIP_MAX_PX if strip else cost2 < 0.6 * cost1
    if gain_ok and abs(W - P) > 6 and abs(T - W) > 6 and hgt >= _double_min_height(strip):
        return StepEdge(np.array([c0, c1]), float(hgt), float(P), float(W), float(T), float(sig), float(np.sqrt(cost2 / n)), n, True)
    return None


@dataclass(frozen=True)
class ShoulderProfile:
    """A crevice with a shoulder on one side: the across-profile of a lap or tee seam.

    Seen from the open side, a lap joint's dark crevice (on the lower plate, at the foot of the
    step) has the upper plate's edge face beside it, a tee's has the web's face: the profile
    across the seam is lower plate (``level_plate``) | crevice (``level_gap``, ``crevice_width``)
    | face (``level_face``, ``face_width``) | upper plate or beyond (``level_far``). ``face_side``
    (+1 / -1) is the side of t the face is on. The crevice's centre line is ``centre(s)`` -
    where the renderer (and a welder) puts a lap / tee seam - not the centre of the whole dark
    band, which a symmetric band model would return (biased towards the face).
    """

    c: np.ndarray
    crevice_width: float
    face_width: float
    face_side: int
    level_plate: float
    level_gap: float
    level_face: float
    level_far: float
    blur: float
    rms: float
    n: int
    converged: bool

    def centre(self, s):
        return self.c[0] + self.c[1] * s + self.c[2] * np.asarray(s) ** 2


def fit_shoulder_profile(s: np.ndarray, t: np.ndarray, values: np.ndarray, band: SeamProfile, face_side: int,
                         max_face_px: float = 12.0, curvature: bool = False) -> ShoulderProfile | None:
    """Fit :class:`ShoulderProfile` (face on ``face_side``) to pixel samples across a lap seam.

    I(t') = A + (G - A) Phi(z1) + (F - G) Phi(z2) + (B - F) Phi(z3) with t' = face_side * t and
    the edges at c - wc/2, c + wc/2 (crevice | face) and c + wc/2 + wf (face | upper plate),
    one blur sigma for all three, c = c0 + c1 s (+ c2 s^2 with ``curvature``).

    The crevice and the face are each 1-2 px wide: the fit has shallow valleys in which the
    two widths trade off, so it starts from six (wc, wf) pairs and keeps the least cost, and
    bounds what is physical - the levels are non-negative grey values and the face is not
    brighter than the brighter plate (it is the step's side, lit at a grazing angle or in
    shadow). On 48 rendered lap views with a known seam frame: |c| median 0.08 px. ``band``
    (the symmetric band fit of the same samples) gives the start levels and centre.
    """
    sgn = 1.0 if face_side > 0 else -1.0
    s = np.asarray(s, np.float64).ravel()
    t = sgn * np.asarray(t, np.float64).ravel()
    v = np.asarray(values, np.float64).ravel()
    if len(v) < 40:
        return None
    c_band = sgn * float(band.c[0])
    A0 = band.level_neg if sgn > 0 else band.level_pos  # the lower plate, on the t' < 0 side
    B0 = band.level_pos if sgn > 0 else band.level_neg
    G0 = max(band.level_gap, 0.0)
    sspan = max(np.ptp(s), 1.0)
    bright = max(A0, B0) + 5.0

    best = None
    for wc0 in SHOULDER_CREVICE_STARTS:
        for wf0 in SHOULDER_FACE_STARTS:
            # the crevice's lower-plate edge where the band's is: c0 = band edge + wc0 / 2
            c00 = c_band - max(band.width, 1.0) / 2 + wc0 / 2
            p0 = np.array([A0, B0, G0, 0.5 * (G0 + B0), max(band.blur, 0.4), c00, sgn * band.c[1], 0.0, wc0, wf0])
            lo = np.array([0.0, 0.0, 0.0, 0.0, 0.3, c_band - 4, -1.0, -2.0 / sspan, 0.2, 0.0])
            hi = np.array([320, 320, 320, bright, 3.0, c_band + 4, 1.0, 2.0 / sspan, 12.0, max_face_px])
            if not curvature:
                lo[7] = hi[7] = 0.0
            p, cost = stepfit.fit(stepfit.MODEL_SHOULDER, p0, lo, hi, s, t, v, (float(curvature),), iterations=40)
            if best is None or cost < best[1]:
                best = (p, cost, lo, hi)
    p, cost, lo, hi = best
    A, B, G, F, sig, c0, c1, c2, wc, wf = p
    conv = bool(np.all(np.isfinite(p)) and lo[5] < c0 < hi[5])
    c = np.array([c0, c1, c2]) * sgn
    return ShoulderProfile(c, float(wc), float(wf), int(sgn), float(A), float(G), float(F), float(B), float(sig),
                           float(np.sqrt(cost / len(v))), len(v), conv)


#: Start widths (px) of the crevice and of the face for fit_shoulder_profile's six starts
SHOULDER_CREVICE_STARTS = (0.8, 1.6)
SHOULDER_FACE_STARTS = (0.7, 1.5, 3.0)


def band_edge_blurs(s: np.ndarray, t: np.ndarray, values: np.ndarray, band: SeamProfile) -> tuple[float, float] | None:
    """The blur (sigma, px) of a fitted band's two edges, each on its own: (t < 0 edge, t > 0 edge).

    A gap between two plates has two like edges (one blur). A crevice with a step face beside
    it (lap, tee) has one clean edge and, on the face's side, two steps close together (crevice
    | face | upper plate) that look like one softer edge: the two blurs differ.
    """
    s = np.asarray(s, np.float64).ravel()
    t = np.asarray(t, np.float64).ravel()
    v = np.asarray(values, np.float64).ravel()
    m = np.abs(t - band.centre(s)) <= band.width / 2 + 4
    s, t, v = s[m], t[m], v[m]
    if len(v) < 20:
        return None
    c = band.c
    p0 = np.array([band.level_neg, band.level_pos, band.level_gap, band.blur, band.blur, c[0], c[1], band.width])
    lo = np.array([-50, -50, -50, 0.3, 0.3, c[0] - 3, -1.0, 0.0])
    hi = np.array([320, 320, 320, 4.0, 4.0, c[0] + 3, 1.0, 40.0])
    p0 = np.clip(p0, lo, hi)

    p, _ = stepfit.fit(stepfit.MODEL_EDGE_BLURS, p0, lo, hi, s, t, v, (float(c[2]),), iterations=12)
    if not np.all(np.isfinite(p)):
        return None
    return float(p[3]), float(p[4])
