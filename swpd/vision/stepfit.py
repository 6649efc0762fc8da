"""Compiled Levenberg-Marquardt fits of the blurred-step intensity models in :mod:`fit`.

Every sub-pixel model of the detector is a sum of blurred steps across the seam or the
boundary: I = level_0 + sum_k (level_k - level_{k-1}) Phi((x - e_k) / sigma_k), with the
edges e_k linear or quadratic along the curve. A detection solves ~12 such fits of 150-300
pixels each. Written with numpy, each residual and Jacobian is 20-40 array operations on a
few hundred elements, and numpy's ~1 us of dispatch per operation made these fits ~40 % of a
detection. numba compiles the per-pixel loops and the solver to machine code (cached on disk,
see :func:`warm_up`), which makes them a few per cent of it.

The models (``MODEL_*``; p = the parameter vector, s / t the pixel's frame coordinates, v its
grey value, ``aux`` a model's constants) and their parameters:

- MODEL_BAND2 (fit_seam_profile, V-groove): A, B, G1, G2, sigma, c0, c1, c2, w; aux = [curvature]
- MODEL_BAND (I-gap): A, B, G, sigma, c0, c1, c2, w; aux = [curvature]
- MODEL_STEP (fit_step_edge): P, T, sigma, c0, c1, gP, gT (levels ramp in s on each side)
- MODEL_STEP2 (double step, its own blur and a far ramp): P, W, T, sigma, c0, c1, h, sigma2, gT
- MODEL_STEP2_ONE_BLUR (double step, one blur, flat far level): P, W, T, sigma, c0, c1, h
- MODEL_SHOULDER (fit_shoulder_profile): A, B, G, F, sigma, c0, c1, c2, wc, wf; aux = [curvature]
- MODEL_EDGE_BLURS (band_edge_blurs): A, B, G, sigma1, sigma2, c0, c1, w; aux = [c2]

Phi is the Abramowitz-Stegun 7.1.26 erf (|error| < 1.5e-7), the same formula as
fit.normal_cdf. All arithmetic is IEEE double without fast-math reordering.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MODEL_BAND2, MODEL_BAND, MODEL_STEP, MODEL_STEP2, MODEL_STEP2_ONE_BLUR, MODEL_SHOULDER, MODEL_EDGE_BLURS = range(7)
#: parameters per model
N_PARAMS = (9, 8, 7, 9, 7, 10, 8)

#: Stop when a step lowers the cost by less than this fraction (1e-4 -> 1e-3 saved ~1 ms per
#: image in the numpy version; bench: final errors unchanged to 0.01 px).
LM_REL_TOL = 1e-3

_SQRT2 = math.sqrt(2.0)
_INV_SQRT2PI = 1.0 / math.sqrt(2.0 * math.pi)
_AS_K = 0.3275911 / _SQRT2  # A-S's p for erf(x), x = z / sqrt(2)

_JIT = dict(nogil=True, fastmath=False, error_model="numpy")


def _compiled(fn):
    """njit with numba's on-disk cache (beside this file, or in NUMBA_CACHE_DIR); without one
    when no cache folder is writable (numba refuses ``cache=True`` then), which only makes every
    start compile again (:data:`CACHE_MISSING` lists those functions)."""
    try:
        return njit(cache=True, **_JIT)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        CACHE_MISSING.append(fn.__name__)
        return njit(cache=False, **_JIT)(fn)


#: functions compiled without an on-disk cache (no writable cache folder)
CACHE_MISSING: list[str] = []


@_compiled
def _phi_pdf(z):
    """(Phi(z), pdf(z)) sharing one exp."""
    e = math.exp(-0.5 * z * z)
    t = 1.0 / (1.0 + _AS_K * abs(z))
    y = 1.0 - (((((1.061405429 * t - 1.453152027) * t) + 1.421413741) * t - 0.284496736) * t + 0.254829592) * t * e
    return 0.5 + 0.5 * math.copysign(y, z), _INV_SQRT2PI * e


@_compiled
def _band2(p, s, t, v, aux, r, J):
    A, B, G1, G2, sig, c0, c1, c2, w = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]
    curv = aux[0] != 0.0
    h = w / (2.0 * sig)
    for i in range(v.shape[0]):
        si = s[i]
        zc = (t[i] - (c0 + c1 * si + c2 * si * si)) / sig
        zl = zc + h
        zr = zc - h
        Fl, fl = _phi_pdf(zl)
        Fc, fc = _phi_pdf(zc)
        Fr, fr = _phi_pdf(zr)
        r[i] = A + (G1 - A) * Fl + (G2 - G1) * Fc + (B - G2) * Fr - v[i]
        al, ac, ar = (G1 - A) * fl, (G2 - G1) * fc, (B - G2) * fr
        dc = -(al + ac + ar) / sig
        J[i, 0] = 1.0 - Fl
        J[i, 1] = Fr
        J[i, 2] = Fl - Fc
        J[i, 3] = Fc - Fr
        J[i, 4] = -(al * zl + ac * zc + ar * zr) / sig
        J[i, 5] = dc
        J[i, 6] = dc * si
        J[i, 7] = dc * si * si if curv else 0.0
        J[i, 8] = (al - ar) / (2.0 * sig)


@_compiled
def _band(p, s, t, v, aux, r, J):
    A, B, G, sig, c0, c1, c2, w = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    curv = aux[0] != 0.0
    hw = w / 2.0
    for i in range(v.shape[0]):
        si = s[i]
        tc = t[i] - (c0 + c1 * si + c2 * si * si)
        zl = (tc + hw) / sig
        zr = (tc - hw) / sig
        Fl, fl = _phi_pdf(zl)
        Fr, fr = _phi_pdf(zr)
        r[i] = A + (G - A) * Fl + (B - G) * Fr - v[i]
        al, ar = (G - A) * fl, (B - G) * fr
        dc = -(al + ar) / sig
        J[i, 0] = 1.0 - Fl
        J[i, 1] = Fr
        J[i, 2] = Fl - Fr
        J[i, 3] = -(al * zl + ar * zr) / sig
        J[i, 4] = dc
        J[i, 5] = dc * si
        J[i, 6] = dc * si * si if curv else 0.0
        J[i, 7] = (al - ar) / (2.0 * sig)


@_compiled
def _step(p, s, t, v, aux, r, J):
    # levels are linear ramps in s on each side (a contact shadow on the table, shading
    # towards the edge): constant levels would pull the step towards the ramp
    P, T, sig, c0, c1, gP, gT = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    for i in range(v.shape[0]):
        ti = t[i]
        d = s[i] - (c0 + c1 * ti)
        z = d / sig
        F, f = _phi_pdf(z)
        inner = P + gP * d
        outer = T + gT * d
        r[i] = inner + (outer - inner) * F - v[i]
        omF = 1.0 - F
        q = -(outer - inner) * f
        J[i, 0] = omF
        J[i, 1] = F
        J[i, 2] = q * z / sig
        de = q / sig - gP * omF - gT * F
        J[i, 3] = de
        J[i, 4] = de * ti
        J[i, 5] = d * omF
        J[i, 6] = d * F


@_compiled
def _step2(p, s, t, v, aux, r, J, one_blur):
    P, W, T, sig, c0, c1, hgt = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    if one_blur:  # the second step shares the first's blur, the far level is flat
        sig2, gT = sig, 0.0
    else:
        sig2, gT = p[7], p[8]
    for i in range(v.shape[0]):
        ti = t[i]
        d1 = s[i] - (c0 + c1 * ti)
        d2 = d1 - hgt
        z1 = d1 / sig
        z2 = d2 / sig2
        F1, f1 = _phi_pdf(z1)
        F2, f2 = _phi_pdf(z2)
        far = T + gT * d2
        r[i] = P + (W - P) * F1 + (far - W) * F2 - v[i]
        q1 = -(W - P) * f1
        q2 = -(far - W) * f2
        de2 = q2 / sig2 - gT * F2  # d r / d e2
        J[i, 0] = 1.0 - F1
        J[i, 1] = F1 - F2
        J[i, 2] = F2
        J[i, 4] = q1 / sig + de2
        J[i, 5] = J[i, 4] * ti
        J[i, 6] = de2
        if one_blur:
            J[i, 3] = q1 * z1 / sig + q2 * z2 / sig2
        else:
            J[i, 3] = q1 * z1 / sig
            J[i, 7] = q2 * z2 / sig2
            J[i, 8] = d2 * F2


@_compiled
def _shoulder(p, s, t, v, aux, r, J):
    A, B, G, F, sig, c0, c1, c2, wc, wf = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9]
    curv = aux[0] != 0.0
    h = wc / (2.0 * sig)
    hf = wf / sig
    for i in range(v.shape[0]):
        si = s[i]
        zm = (t[i] - (c0 + c1 * si + c2 * si * si)) / sig
        z1 = zm + h
        z2 = zm - h
        z3 = z2 - hf
        F1, f1 = _phi_pdf(z1)
        F2, f2 = _phi_pdf(z2)
        F3, f3 = _phi_pdf(z3)
        r[i] = A + (G - A) * F1 + (F - G) * F2 + (B - F) * F3 - v[i]
        a1, a2, a3 = (G - A) * f1 / sig, (F - G) * f2 / sig, (B - F) * f3 / sig
        dc = -(a1 + a2 + a3)
        J[i, 0] = 1.0 - F1
        J[i, 1] = F3
        J[i, 2] = F1 - F2
        J[i, 3] = F2 - F3
        J[i, 4] = -(a1 * z1 + a2 * z2 + a3 * z3)
        J[i, 5] = dc
        J[i, 6] = dc * si
        J[i, 7] = dc * si * si if curv else 0.0
        J[i, 8] = (a1 - a2 - a3) / 2.0
        J[i, 9] = -a3


@_compiled
def _edge_blurs(p, s, t, v, aux, r, J):
    A, B, G, s1, s2, c0, c1, w = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    c2 = aux[0]
    hw = w / 2.0
    for i in range(v.shape[0]):
        si = s[i]
        tc = t[i] - (c0 + c1 * si + c2 * si * si)
        zl = (tc + hw) / s1
        zr = (tc - hw) / s2
        Fl, fl = _phi_pdf(zl)
        Fr, fr = _phi_pdf(zr)
        r[i] = A + (G - A) * Fl + (B - G) * Fr - v[i]
        al, ar = (G - A) * fl / s1, (B - G) * fr / s2
        J[i, 0] = 1.0 - Fl
        J[i, 1] = Fr
        J[i, 2] = Fl - Fr
        J[i, 3] = -al * zl
        J[i, 4] = -ar * zr
        dc = -(al + ar)
        J[i, 5] = dc
        J[i, 6] = dc * si
        J[i, 7] = (al - ar) / 2.0


@_compiled
def _evaluate(model, p, s, t, v, aux, r, J):
    """Residuals r = model(p) - v and their Jacobian J (m x n) into the given buffers."""
    if model == MODEL_BAND2:
        _band2(p, s, t, v, aux, r, J)
    elif model == MODEL_BAND:
        _band(p, s, t, v, aux, r, J)
    elif model == MODEL_STEP:
        _step(p, s, t, v, aux, r, J)
    elif model == MODEL_STEP2:
        _step2(p, s, t, v, aux, r, J, False)
    elif model == MODEL_STEP2_ONE_BLUR:
        _step2(p, s, t, v, aux, r, J, True)
    elif model == MODEL_SHOULDER:
        _shoulder(p, s, t, v, aux, r, J)
    else:
        _edge_blurs(p, s, t, v, aux, r, J)


@_compiled
def _solve(M, g, x):
    """x = M^-1 g by Gaussian elimination with partial pivoting (M, g overwritten); False when
    M is singular (a zero pivot) or the result is not finite."""
    n = g.shape[0]
    for k in range(n):
        piv = k
        big = abs(M[k, k])
        for i in range(k + 1, n):
            if abs(M[i, k]) > big:
                big = abs(M[i, k])
                piv = i
        if big == 0.0:
            return False
        if piv != k:
            for j in range(n):
                M[k, j], M[piv, j] = M[piv, j], M[k, j]
            g[k], g[piv] = g[piv], g[k]
        for i in range(k + 1, n):
            f = M[i, k] / M[k, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    M[i, j] -= f * M[k, j]
                g[i] -= f * g[k]
    for k in range(n - 1, -1, -1):
        acc = g[k]
        for j in range(k + 1, n):
            acc -= M[k, j] * x[j]
        x[k] = acc / M[k, k]
        if not math.isfinite(x[k]):
            return False
    return True


@_compiled
def _clip_into(p, step, lo, hi, out):
    for j in range(p.shape[0]):
        x = p[j] + step[j]
        out[j] = lo[j] if x < lo[j] else (hi[j] if x > hi[j] else x)


@_compiled
def levenberg_marquardt(model, p0, lo, hi, s, t, v, aux, iterations, lam):
    """Minimise ||model(p) - v||^2 with box bounds (by clipping) from ``p0``: (p, cost).

    Up to ``iterations`` Jacobian updates; each tries up to six damping factors
    (JtJ + lam diag(JtJ)) and keeps the first step that lowers the cost; stops early when no
    step does or the last one lowered the cost by less than LM_REL_TOL. A parameter with
    lo == hi stays fixed.
    """
    n = p0.shape[0]
    m = v.shape[0]
    p = np.empty(n)
    for j in range(n):
        p[j] = min(max(p0[j], lo[j]), hi[j])
    r = np.empty(m)
    J = np.empty((m, n))
    rn = np.empty(m)
    Jn = np.empty((m, n))
    pn = np.empty(n)
    _evaluate(model, p, s, t, v, aux, r, J)
    cost = 0.0
    for i in range(m):
        cost += r[i] * r[i]
    JtJ = np.empty((n, n))
    g = np.empty(n)
    diag = np.empty(n)
    M = np.empty((n, n))
    rhs = np.empty(n)
    step = np.empty(n)
    for _ in range(iterations):
        for a in range(n):
            for b in range(a, n):
                acc = 0.0
                for i in range(m):
                    acc += J[i, a] * J[i, b]
                JtJ[a, b] = acc
                JtJ[b, a] = acc
            acc = 0.0
            for i in range(m):
                acc += J[i, a] * r[i]
            g[a] = -acc
            diag[a] = JtJ[a, a] if JtJ[a, a] > 0.0 else 1e-9
        improved = False
        rel = 0.0
        for _trial in range(6):
            for a in range(n):
                for b in range(n):
                    M[a, b] = JtJ[a, b]
                M[a, a] += lam * diag[a]
                rhs[a] = g[a]
            if not _solve(M, rhs, step):
                lam *= 10.0
                continue
            _clip_into(p, step, lo, hi, pn)
            _evaluate(model, pn, s, t, v, aux, rn, Jn)
            cn = 0.0
            for i in range(m):
                cn += rn[i] * rn[i]
            if cn < cost:
                rel = (cost - cn) / max(cost, 1e-12)
                p, pn = pn, p
                r, rn = rn, r
                J, Jn = Jn, J
                cost = cn
                lam = max(lam / 3.0, 1e-7)
                improved = True
                break
            lam *= 8.0
        if not improved or rel < LM_REL_TOL:
            break
    return p, cost


def fit(model: int, p0, lo, hi, s: np.ndarray, t: np.ndarray, v: np.ndarray, aux=(0.0,), iterations: int = 12,
        lam: float = 1e-2) -> tuple[np.ndarray, float]:
    """:func:`levenberg_marquardt` on the inputs as contiguous float64 arrays (converted only when
    they are not): (p, cost)."""
    f8 = np.float64
    return levenberg_marquardt(model, np.asarray(p0, f8), np.asarray(lo, f8), np.asarray(hi, f8),
                               np.ascontiguousarray(s, f8), np.ascontiguousarray(t, f8), np.ascontiguousarray(v, f8),
                               np.asarray(aux, f8), int(iterations), float(lam))


def model_residuals(model: int, p, s, t, v, aux=(0.0,)) -> tuple[np.ndarray, np.ndarray]:
    """(r, J) of one model at p (for tests and diagnostics)."""
    f8 = np.float64
    s, t, v = (np.ascontiguousarray(x, f8) for x in (s, t, v))
    r = np.empty(len(v))
    J = np.zeros((len(v), N_PARAMS[model]))
    _evaluate(model, np.asarray(p, f8), s, t, v, np.asarray(aux, f8), r, J)
    return r, J


def warm_up() -> None:
    """Load (or, the first time, compile and cache) every model's kernel, so that the first
    detection does not wait for it: ~0.3 s from numba's on-disk cache, ~10 s without it (2.0 GHz
    Xeon). The daemon calls this before it reports ready."""
    s = np.linspace(-3.0, 3.0, 16)
    t = np.linspace(-2.0, 2.0, 16)
    v = np.linspace(0.0, 100.0, 16)
    for model, n in enumerate(N_PARAMS):
        p0 = np.ones(n)
        fit(model, p0, p0 - 1.0, p0 + 1.0, s, t, v, iterations=1)
