"""The plates either side of the seam, measured by dense stereo (OpenCV semi-global matching).

The seam line alone cannot give the workpiece's surface normal (a straight seam lies in
every plane through it), and where it runs nearly along the epipolar lines its own depth is
poorly determined. The plates' texture is matched in both directions, so their disparity is
well determined: the pair is rectified (``cv2.stereoRectify``), ``cv2.StereoSGBM`` matches a
band around the seam, and the pixels a few px beyond the band's edges on either side become
3D points (left-camera frame, mm), split by side. :func:`fit_plane` fits a plane robustly
(SVD, trimmed at 3 MADs).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: Plate pixels taken from this far from the seam centre line (rectified px): inside, the
#: band's edges bias the matcher; outside, the plate may end.
PLATE_NEAR_PX = 7.0
PLATE_FAR_PX = 45.0
#: How far the right image's box reaches beyond the left strip's, (px).
ECC_MARGIN_PX = 10
END_REACH_PX = 8.0
RECTIFIED_SCALE = 1.5
#: Coarse-to-fine alignment: (Gaussian sigma px, Gauss-Newton iterations).
ALIGN_PYRAMID = ((4.0, 10), (2.0, 15), (1.0, 15))
#: cv2.remap takes maps of fewer than 32767 (SHRT_MAX) columns and rows: a strip's pixels are
#: sampled in rows of at most this many (a long seam's strip has more pixels than that)
REMAP_ROW = 32766


@dataclass(frozen=True)
class Rectification:
    R1: np.ndarray
    P1: np.ndarray
    R2: np.ndarray
    P2: np.ndarray
    Q: np.ndarray
    size: tuple[int, int]


@dataclass(frozen=True)
class Plane:
    normal: np.ndarray  # unit, pointing towards the camera (n . centroid < 0)
    centroid: np.ndarray
    rms_mm: float
    n: int


def rectify(calib) -> Rectification:
    """Rectification of the rig; the rectified images are RECTIFIED_SCALE times the raw size
    (the cameras converge, so with one image size the right view's far side falls outside it).
    The principal points may differ (no CALIB_ZERO_DISPARITY): Q accounts for it."""
    size = tuple(int(v) for v in calib.image_size)
    big = tuple(int(round(v * RECTIFIED_SCALE)) for v in size)
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
        np.asarray(calib.K1, float), np.asarray(calib.D1, float), np.asarray(calib.K2, float),
        np.asarray(calib.D2, float), size, np.asarray(calib.R, float), np.asarray(calib.T, float).reshape(3, 1),
        flags=0, alpha=1, newImageSize=big)
    return Rectification(R1, P1, R2, P2, Q, big)


def to_rectified(calib, rect: Rectification, uv: np.ndarray, right: bool = False) -> np.ndarray:
    K, D, R, P = ((calib.K2, calib.D2, rect.R2, rect.P2) if right else (calib.K1, calib.D1, rect.R1, rect.P1))
    pts = np.asarray(uv, np.float64).reshape(-1, 1, 2)
    return cv2.undistortPoints(pts, np.asarray(K, float), np.asarray(D, float), R=R, P=P).reshape(-1, 2)


def rectified_pair(calib, rect: Rectification, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    out = []
    views = ((left, (calib.K1, calib.D1, rect.R1, rect.P1)), (right, (calib.K2, calib.D2, rect.R2, rect.P2)))
    for img, (K, D, R, P) in views:
        mx, my = cv2.initUndistortRectifyMap(np.asarray(K, float), np.asarray(D, float), R, P, rect.size, cv2.CV_32FC1)
        out.append(cv2.remap(_grey(img), mx, my, cv2.INTER_LINEAR).astype(np.float32))
    return out[0], out[1]


@dataclass(frozen=True)
class SideWindow:
    """A strip of plate beside the seam in the rectified left image: its mask, its pixels."""

    mask: np.ndarray   # uint8, rect.size
    pixels: np.ndarray  # (N, 2) rectified left pixel coordinates


def side_window(rect: Rectification, seam_rect: np.ndarray, lo: int, hi: int, side: int,
                band_width_px: float = 2.0) -> SideWindow:
    """Pixels from PLATE_NEAR_PX beyond the band's edge (a V-groove's walls are not the plate)
    to PLATE_FAR_PX from the seam samples lo..hi on ``side`` (+1 / -1 along the seam's left
    normal (-t_y, t_x))."""
    w, h = rect.size
    seg = seam_rect[lo:hi + 1].copy()
    tang = np.gradient(seam_rect, axis=0)[lo:hi + 1]
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-9)
    # beyond the seam's ends by END_REACH_PX: the plates' end edges cross the epipolar lines
    # and fix the disparity along the seam, which the plates' faint texture barely does
    seg[0] -= END_REACH_PX * tang[0]
    seg[-1] += END_REACH_PX * tang[-1]
    nrm = np.column_stack([-tang[:, 1], tang[:, 0]]) * side
    near = PLATE_NEAR_PX + max(band_width_px - 2.0, 0.0) / 2
    far = max(PLATE_FAR_PX, near + 20.0)
    poly = np.concatenate([seg + near * nrm, (seg + far * nrm)[::-1]])
    mask = np.zeros((h, w), np.uint8)
    cv2.fillPoly(mask, [np.round(poly).astype(np.int32)], 1)
    ys, xs = np.nonzero(mask)
    return SideWindow(mask, np.column_stack([xs, ys]).astype(np.float64))


@dataclass(frozen=True)
class DisparitySurface:
    """Disparity over a plate strip, d(x, y) = sum coeffs * basis (centred rectified px)."""

    coeffs: np.ndarray   # c, a (along), b (across), then along^2 when quadratic
    centre: np.ndarray   # (2,) rectified left px the basis is centred on
    along: np.ndarray    # (2,) unit direction of the seam there (the basis' first axis)
    rms: float           # photometric residual (grey levels)
    n: int
    converged: bool

    def disparity(self, xy: np.ndarray) -> np.ndarray:
        return _basis(np.asarray(xy, float) - self.centre, self.along, len(self.coeffs)) @ self.coeffs


def _basis(dxy: np.ndarray, along: np.ndarray, k: int) -> np.ndarray:
    # seam-aligned and scaled (a well-conditioned normal matrix); a plate curved along the seam
    # (a cylinder's) needs the along^2 term, one flat across it none
    s = (dxy @ along) / 100.0
    t = (dxy @ np.array([-along[1], along[0]])) / 100.0
    return np.column_stack([np.ones_like(s), s, t, s * s][:k])


@dataclass(frozen=True)
class _Parametrisation:
    """coeffs = base + free_basis @ z: all coefficients free, or pinned to pass through the
    anchors exactly (``free_basis`` spans the null space of the anchors' basis rows)."""

    base: np.ndarray
    free_basis: np.ndarray


def _parametrise(axy: np.ndarray, ad: np.ndarray, centre, along, k: int, pinned: bool) -> _Parametrisation:
    m = min(2, len(ad))
    base = np.zeros(k)
    if m:
        # start: the anchors fix the mean disparity and (two of them) the slope along the seam
        base[:m] = np.linalg.lstsq(_basis(axy - centre, along, m), ad, rcond=None)[0]
    if not pinned or not len(ad):
        return _Parametrisation(base, np.eye(k))
    A = _basis(axy - centre, along, k)
    base = np.linalg.lstsq(A, ad, rcond=None)[0]
    _, sv, vt = np.linalg.svd(A)
    rank = int(np.sum(sv > 1e-9 * sv[0]))
    return _Parametrisation(base, vt[rank:].T)


@dataclass(frozen=True)
class AlignLevel:
    """One level of the coarse-to-fine alignment: the blurred rectified pair and the blurred
    right image's x gradient (the whole image: one pair's strips share them)."""

    sigma: float
    iterations: int
    left: np.ndarray
    right: np.ndarray
    right_dx: np.ndarray


def align_pyramid(left_r: np.ndarray, right_r: np.ndarray) -> list[AlignLevel]:
    """The ALIGN_PYRAMID levels of a rectified pair."""
    out = []
    for sigma, iters in ALIGN_PYRAMID:
        lb = cv2.GaussianBlur(left_r, (0, 0), sigma)
        rb = cv2.GaussianBlur(right_r, (0, 0), sigma)
        out.append(AlignLevel(sigma, iters, lb, rb, cv2.Sobel(rb, cv2.CV_32F, 1, 0, ksize=3) / 8.0))
    return out


def align_disparity(left_r: np.ndarray, right_r: np.ndarray, pixels: np.ndarray, centre, along,
                    anchors: list[tuple[np.ndarray, float]], quadratic: bool = False,
                    pinned: bool = False) -> DisparitySurface | None:
    """The disparity field over ``pixels`` that best maps the right rectified image onto the left.

    Gauss-Newton on L(x, y) - (g R(x - d(x, y), y) + o + ramp) over all the strip's pixels, d
    affine (a plane) or quadratic along the seam (a curved plate), with a gain g, an offset o and
    a linear brightness ramp for the two cameras' exposure and shading; coarse to fine
    (ALIGN_PYRAMID) to widen the basin. Only horizontal disparity is modelled: after
    rectification a surface point has the same row in both images. ``anchors`` (rectified
    left px, disparity) start the fit; ``pinned`` makes the surface pass through them (the
    SWP's and the EWP's disparities, matched by the detector at the plate ends, are more
    precise than what the plates' faint texture gives along the seam). None for fewer than 200
    pixels.
    """
    return align_on_pyramid(align_pyramid(left_r, right_r), pixels, centre, along, anchors, quadratic, pinned)


def align_on_pyramid(pyramid: list[AlignLevel], pixels: np.ndarray, centre, along,
                     anchors: list[tuple[np.ndarray, float]], quadratic: bool = False,
                     pinned: bool = False) -> DisparitySurface | None:
    """:func:`align_disparity` on a pair's :func:`align_pyramid` (several strips of one pair
    share it)."""
    if len(pixels) < 200:
        return None
    centre = np.asarray(centre, float)
    along = np.asarray(along, float) / np.linalg.norm(along)
    k = 4 if quadratic else 3
    B = _basis(pixels - centre, along, k)
    axy = np.array([a[0] for a in anchors], float).reshape(-1, 2)
    ad = np.array([a[1] for a in anchors], float)
    par = _parametrise(axy, ad, centre, along, k, pinned)
    z = np.zeros(par.free_basis.shape[1])
    coeffs, rms, ok = par.base.copy(), float("inf"), False
    if not len(z):
        return DisparitySurface(coeffs, centre, along, rms, len(pixels), False)
    x = pixels[:, 0].astype(np.float32)
    y = pixels[:, 1].astype(np.float32)
    Bz = B @ par.free_basis
    for level in pyramid:
        lv = _sample(level.left, x, y)
        for _ in range(level.iterations):
            coeffs = par.base + par.free_basis @ z
            step, rms = _gauss_newton_step(lv, level.right, level.right_dx, x, y, B, Bz, coeffs)
            z = z + step
            ok = bool(np.all(np.abs(step) < 1e-3))
            if ok:
                break
    coeffs = par.base + par.free_basis @ z
    return DisparitySurface(coeffs, centre, along, rms, len(pixels), ok and bool(np.all(np.isfinite(coeffs))))


def _sample(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples (N,) of ``img`` at float32 points ``x``, ``y`` (N,), 0 outside it."""
    n = len(x)
    if n <= REMAP_ROW:
        return cv2.remap(img, x[None], y[None], cv2.INTER_LINEAR)[0].astype(np.float64)
    rows = -(-n // REMAP_ROW)
    grid = [np.pad(v, (0, rows * REMAP_ROW - n)).reshape(rows, REMAP_ROW) for v in (x, y)]
    return cv2.remap(img, grid[0], grid[1], cv2.INTER_LINEAR).reshape(-1)[:n].astype(np.float64)


def _gauss_newton_step(lv, rb, gx, x, y, B, Bz, coeffs) -> tuple[np.ndarray, float]:
    xr = (x - (B @ coeffs)).astype(np.float32)
    rv = _sample(rb, xr, y)
    rg = _sample(gx, xr, y)
    # gain, offset and a brightness ramp along and across the strip: the two views see a
    # curved or glossy plate's shading differently
    A = np.column_stack([rv, np.ones_like(rv), B[:, 1], B[:, 2]])
    go, *_ = np.linalg.lstsq(A, lv, rcond=None)
    res = lv - A @ go
    # d(res)/d(coeffs) = + g * R_x * basis (x_r = x - d)
    J = (go[0] * rg)[:, None] * Bz
    step, *_ = np.linalg.lstsq(J, -res, rcond=None)
    return step, float(np.sqrt(np.mean(res * res)))


def reproject(rect: Rectification, xy: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Rectified left pixels and disparities -> 3D points in the left camera frame (mm)."""
    pts4 = np.column_stack([xy[:, 0], xy[:, 1], d, np.ones(len(d))]) @ rect.Q.T
    return (pts4[:, :3] / pts4[:, 3:4]) @ rect.R1  # rows: R1^T X (rectified -> left camera)


def surface_normal_at(rect: Rectification, surf: DisparitySurface, xy, h: float = 3.0) -> np.ndarray:
    """Unit normal (towards the camera) of the measured surface at rectified left pixel ``xy``."""
    xy = np.asarray(xy, float)
    probe = np.array([xy, xy + [h, 0], xy - [h, 0], xy + [0, h], xy - [0, h]])
    P = reproject(rect, probe, surf.disparity(probe))
    n = np.cross(P[1] - P[2], P[3] - P[4])
    n /= np.linalg.norm(n)
    return -n if n @ P[0] > 0 else n


def _grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img


def fit_plane(points: np.ndarray, iterations: int = 3) -> Plane | None:
    """Least-squares plane through (N, 3) points, trimmed at 3 MADs; None for < 20 points."""
    p = np.asarray(points, float)
    p = p[np.all(np.isfinite(p), axis=1)]
    keep = np.ones(len(p), bool)
    if len(p) < 20:
        return None
    for _ in range(iterations):
        c = p[keep].mean(0)
        n = np.linalg.svd(p[keep] - c, full_matrices=False)[2][-1]
        r = (p - c) @ n
        mad = float(np.median(np.abs(r[keep] - np.median(r[keep])))) * 1.4826 + 1e-6
        keep = np.abs(r) <= 3 * mad
        if keep.sum() < 20:
            return None
    c = p[keep].mean(0)
    n = np.linalg.svd(p[keep] - c, full_matrices=False)[2][-1]
    if n @ c > 0:
        n = -n
    return Plane(n, c, float(np.sqrt(np.mean(((p[keep] - c) @ n) ** 2))), int(keep.sum()))
