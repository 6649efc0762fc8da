"""Corner detectors of the paper's fine step: the triangle-angle detector on edge chains, and SUSAN.

Paper: Chen et al., Industrial Robot 37/1 (2010), section 3.2, equations (2) and (3) and Figure 3.
One function per algorithm, numpy in and out, no hidden state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


__all__ = ["ChainCorners", "triangle_corners", "susan_corners", "SusanCorners"]


@dataclass(frozen=True)
class ChainCorners:
    """Corners found on one chain: ``index`` into the chain, ``xy`` (N, 2), ``alpha_deg`` (the
    sharpest valid triangle angle, smaller = sharper), ``k`` (the triangle half-span in chain
    points), ``convex`` (the paper's cross-product test, True when ``b_x c_y - b_y c_x > 0``)."""

    index: np.ndarray
    xy: np.ndarray
    alpha_deg: np.ndarray
    k: np.ndarray
    convex: np.ndarray

    def __len__(self) -> int:
        return len(self.index)


def _empty_chain_corners() -> ChainCorners:
    z = np.zeros(0)
    return ChainCorners(z.astype(int), np.zeros((0, 2)), z, z.astype(int), z.astype(bool))


def triangle_corners(
    chain: np.ndarray,
    d_min: float = 3.0,
    d_max: float = 5.0,
    alpha_max_deg: float = 150.0,
    closed: bool = False,
) -> ChainCorners:
    """Triangle-angle corner detector on an ordered edge chain (paper eq. 2 and 3).

    For each point P_i of the ordered point set S and each k, the triangle P_{i-k} P_i P_{i+k}
    has sides a = |P_i P_{i+k}|, b = |P_i P_{i-k}|, c = |P_{i-k} P_{i+k}| and the angle at P_i

        alpha = arccos((a^2 + b^2 - c^2) / (2 a b))                                  (2)

    A triangle is admissible when d_min <= a <= d_max and d_min <= b <= d_max (3); P_i is a
    candidate when its sharpest admissible angle satisfies alpha <= alpha_max. Post-processing
    (the paper's Figure 3b): a candidate is discarded if it has a sharper valid neighbour, i.e.
    another candidate within d_max along the chain with a smaller alpha. The convexity test
    uses the vector product of b = P_i - P_{i-k} and c = P_{i+k} - P_{i-k}: convex when
    b_x c_y - b_y c_x > 0, else concave. Which turn that is depends on the walking order; with
    chains from :func:`swpd.vision.edges.orient_chain` (bright side on the right, y down) it is
    a convex corner of the bright region.

    Parameters: ``d_min`` = 3, ``d_max`` = 5 px and ``alpha_max_deg`` = 150 are the paper's
    values (it notes d_max = d_min + 2 in general). ``closed`` treats the chain as a loop.
    Returns a :class:`ChainCorners` (possibly empty); never raises for short chains.
    """
    p = np.asarray(chain, dtype=np.float64).reshape(-1, 2)
    n = len(p)
    if n < 3 or not np.all(np.isfinite(p)):
        return _empty_chain_corners()
    d_min = float(d_min)
    d_max = max(float(d_max), d_min)
    k_max = int(np.ceil(d_max)) + 1  # a chain step is 1..sqrt(2) px
    k_max = min(k_max, (n - 1) // 2 if not closed else n // 2)
    if k_max < 1:
        return _empty_chain_corners()
    best_alpha, best_k = _sharpest_angles(p, k_max, d_min, d_max, closed)
    cand = np.flatnonzero(best_alpha <= alpha_max_deg)
    if len(cand) == 0:
        return _empty_chain_corners()
    sel = _without_sharper_neighbours(p, best_alpha, cand, d_max, alpha_max_deg, closed)
    k = best_k[sel]
    if closed:
        im, ip = (sel - k) % n, (sel + k) % n
    else:
        im, ip = sel - k, sel + k
    bvec = p[sel] - p[im]
    cvec = p[ip] - p[im]
    cross = bvec[:, 0] * cvec[:, 1] - bvec[:, 1] * cvec[:, 0]
    return ChainCorners(sel, p[sel], best_alpha[sel], k, cross > 0)


def _sharpest_angles(p: np.ndarray, k_max: int, d_min: float, d_max: float, closed: bool):
    """Per chain point, the sharpest admissible triangle angle (deg; inf where none) and its k
    (0 where none): eq. (2) and (3) for every k at once, in (k_max, n) arrays (the same
    element-wise operations as one k at a time)."""
    n = len(p)
    idx = np.arange(n)
    ks = np.arange(1, k_max + 1)[:, None]
    if closed:
        ip, im = (idx + ks) % n, (idx - ks) % n
        valid = np.ones((k_max, n), dtype=bool)
    else:
        ip, im = np.minimum(idx + ks, n - 1), np.maximum(idx - ks, 0)
        valid = (idx - ks >= 0) & (idx + ks <= n - 1)
    px, py = p[:, 0], p[:, 1]
    ppx, ppy, pmx, pmy = px[ip], py[ip], px[im], py[im]
    a = np.hypot(ppx - px, ppy - py)
    b = np.hypot(pmx - px, pmy - py)
    c = np.hypot(ppx - pmx, ppy - pmy)
    valid &= (a >= d_min) & (a <= d_max) & (b >= d_min) & (b <= d_max)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosang = (a * a + b * b - c * c) / (2 * a * b)
    alpha = np.degrees(np.arccos(np.minimum(np.maximum(cosang, -1.0), 1.0)))  # (np.clip's values)
    # the sharpest valid angle over k, the first k on ties (a NaN angle is never the sharper)
    alpha_v = np.where(valid & ~np.isnan(alpha), alpha, np.inf)
    kbest = np.argmin(alpha_v, axis=0)
    best_alpha = alpha_v[kbest, idx]
    best_k = np.where(best_alpha < np.inf, kbest + 1, 0)
    return best_alpha, best_k


def _without_sharper_neighbours(p: np.ndarray, best_alpha: np.ndarray, cand: np.ndarray, d_max: float,
                                alpha_max_deg: float, closed: bool) -> np.ndarray:
    """The candidates (indices) kept by the sharper-valid-neighbour suppression: a candidate goes
    when a candidate within d_max (along the chain, where neighbours lie) has a smaller alpha;
    ties keep the first."""
    n = len(p)
    r = int(np.ceil(d_max))
    a_all = np.where(best_alpha <= alpha_max_deg, best_alpha, np.inf)
    if closed and n > 2 * r:
        pad = np.concatenate([a_all[-r:], a_all, a_all[:r]])
    else:
        edge = np.full(r, np.inf)
        pad = np.concatenate([edge, a_all, edge])
    ca = a_all[cand]
    wc = pad[cand[:, None] + np.arange(2 * r + 1)]  # the (2r+1)-windows centred on the candidates
    offs = np.arange(-r, r + 1)
    # (np.clip's values without its wrapper)
    at = cand[:, None] + offs[None, :]
    pos = np.minimum(np.maximum(at, 0), n - 1) if not closed else at % n
    dp = p[pos] - p[cand][:, None, :]
    close = np.sqrt(np.add.reduce(dp * dp, axis=2)) <= d_max  # = np.linalg.norm(dp, axis=2)
    sharper = close & (wc < ca[:, None])
    tie = close & (wc == ca[:, None]) & (offs[None, :] < 0)
    keep = ~(sharper | tie).any(axis=1)
    return cand[keep]


@dataclass(frozen=True)
class SusanCorners:
    """SUSAN corners: ``xy`` (N, 2) pixel positions and ``response`` (g - n, larger = stronger),
    ``usan`` the USAN area n in mask pixels, sorted by response (strongest first)."""

    xy: np.ndarray
    response: np.ndarray
    usan: np.ndarray

    def __len__(self) -> int:
        return len(self.xy)


def _susan_offsets(radius: float) -> np.ndarray:
    r = int(np.floor(radius))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    inside = xx**2 + yy**2 <= radius**2
    return np.stack([xx[inside], yy[inside]], axis=1)


def susan_corners(
    grey: np.ndarray,
    brightness_threshold: float = 20.0,
    radius: float = 3.4,
    geometric_ratio: float = 0.5,
    min_centroid_px: float = 1.0,
    nms_size: int = 5,
) -> SusanCorners:
    """SUSAN corner detector (Smith and Brady, IJCV 23(1), 1997), the paper's grey-image branch.

    For each nucleus r0, the USAN area is n(r0) = sum over the circular mask (``radius`` 3.4 px,
    37 pixels) of c(r, r0) = exp(-((I(r) - I(r0)) / t)^6) with t = ``brightness_threshold``.
    The corner response is R = g - n where n < g, g = ``geometric_ratio`` * n_max (the paper's
    g = n_max / 2 for corners). False positives are removed as Smith and Brady do: the USAN's
    centroid must lie at least ``min_centroid_px`` from the nucleus, and the pixel halfway
    towards the centroid must itself belong to the USAN. Local maxima of R in ``nms_size`` x
    ``nms_size`` neighbourhoods are the corners. Pixels closer than the radius to the border
    get no response. Returns :class:`SusanCorners` (possibly empty).
    """
    g = np.asarray(grey)
    if g.ndim != 2 or g.size == 0:
        raise ValueError(f"not a grey image: shape {g.shape}")
    img = g.astype(np.float32)
    h, w = img.shape
    offs = _susan_offsets(radius)
    r = int(np.floor(radius))
    if h <= 2 * r or w <= 2 * r:
        return SusanCorners(np.zeros((0, 2)), np.zeros(0), np.zeros(0))
    core = img[r : h - r, r : w - r]
    t = max(float(brightness_threshold), 1e-3)
    # all mask neighbours at once: (K, H', W') stack of shifted views
    ch, cw = core.shape
    yy0, xx0 = np.mgrid[r : h - r, r : w - r]
    nb = img[yy0[None] + offs[:, 1, None, None], xx0[None] + offs[:, 0, None, None]]
    d2 = ((nb - core[None]) * np.float32(1.0 / t)) ** 2
    c = np.exp(-(d2 * d2 * d2))  # exp(-(dI / t)^6), the paper's smooth similarity
    n = c.sum(0)
    sx = np.tensordot(offs[:, 0].astype(np.float32), c, axes=1)
    sy = np.tensordot(offs[:, 1].astype(np.float32), c, axes=1)
    n_max = float(len(offs))
    gthr = geometric_ratio * n_max
    resp = np.where(n < gthr, gthr - n, 0.0).astype(np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        cx = np.where(n > 0, sx / n, 0.0)
        cy = np.where(n > 0, sy / n, 0.0)
    dist = np.hypot(cx, cy)
    resp[dist < min_centroid_px] = 0
    # contiguity: the pixel halfway to the centroid must be similar to the nucleus
    hx = np.clip(np.round(xx0 + cx * 0.5), 0, w - 1).astype(int)
    hy = np.clip(np.round(yy0 + cy * 0.5), 0, h - 1).astype(int)
    similar = np.abs(img[hy, hx] - core) < t
    resp[~similar] = 0
    if not np.any(resp > 0):
        return SusanCorners(np.zeros((0, 2)), np.zeros(0), np.zeros(0))
    import cv2  # local import keeps the module import light

    k = max(3, int(nms_size) | 1)
    dil = cv2.dilate(resp, np.ones((k, k), np.uint8))
    peaks = (resp > 0) & (resp >= dil)
    ys, xs = np.nonzero(peaks)
    order = np.argsort(-resp[ys, xs])
    ys, xs = ys[order], xs[order]
    xy = np.stack([xs + r, ys + r], axis=1).astype(np.float64)
    return SusanCorners(xy, resp[ys, xs].astype(np.float64), n[ys, xs].astype(np.float64))
