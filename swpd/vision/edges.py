"""Edge detection, edge-chain linking and the dark-ridge (seam) map.

Paper: Chen et al., "The autonomous detection and guiding of start welding position for arc
welding robot", Industrial Robot 37/1 (2010), section 3.1 step (1): Canny edges of the seam and
the workpiece boundaries, then ordered point sets ("scanned clockwise or anti-clockwise") that
the corner detector of section 3.2 walks along.

Every function is pure: numpy arrays in, numpy arrays out. Pixel coordinates are OpenCV's
(x right, y down, pixel centres at integers); point arrays are ``(N, 2)`` as ``(x, y)``.
"""

from __future__ import annotations

import cv2
import numpy as np


__all__ = [
    "to_grey",
    "canny_edges",
    "link_chains",
    "orient_chain",
    "ridge_map",
    "coverage_gap",
]


def to_grey(image: np.ndarray) -> np.ndarray:
    """A uint8 grey image from a grey (H, W), (H, W, 1) or BGR(A) (H, W, 3|4) uint8 array.

    Raises ValueError for anything that is not an image (wrong type, dtype, rank, channel
    count, or smaller than 8x8 pixels).
    """
    if not isinstance(image, np.ndarray):
        raise ValueError(f"not an image: expected a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ValueError(f"not an image: expected dtype uint8, got {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        grey = image
    elif image.ndim == 3 and image.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if image.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        grey = cv2.cvtColor(np.ascontiguousarray(image), code)
    else:
        raise ValueError(f"not an image: expected (H, W) or (H, W, 3), got shape {image.shape}")
    if grey.shape[0] < 8 or grey.shape[1] < 8:
        raise ValueError(f"not an image: {grey.shape[1]}x{grey.shape[0]} is smaller than 8x8")
    return np.ascontiguousarray(grey)


def canny_edges(grey: np.ndarray, low: float, high: float, blur_sigma: float = 1.0) -> np.ndarray:
    """Canny edge map (uint8, 255 on edges) after a Gaussian pre-blur of ``blur_sigma`` px.

    ``low``/``high`` are the hysteresis thresholds on the L2 gradient magnitude of the
    3x3 Sobel operator (OpenCV ``cv2.Canny``). The pre-blur is the paper's "pre-processing".
    """
    g = to_grey(grey)
    if blur_sigma > 0:
        g = cv2.GaussianBlur(g, (0, 0), blur_sigma)
    return cv2.Canny(g, float(low), float(high), L2gradient=True)


def link_chains(edges: np.ndarray, min_points: int = 3) -> list[np.ndarray]:
    """Link an edge map into ordered chains of 8-connected pixels.

    Each chain is an ``(N, 2)`` int array of (x, y) in walking order, from one end to the
    other (a closed loop starts anywhere). Every edge pixel belongs to at most one chain; at a
    junction one branch runs through it and the others start next to it. Chains shorter than
    ``min_points`` are dropped.

    Implementation: OpenCV's border following (``cv2.findContours``) walks each 1-px-wide
    edge component around, visiting an open curve forwards and back. The walk is rolled to
    start at a turnaround (an end point), and the first visits of each pixel, split where the
    walk revisits pixels or jumps, are the chains - all with numpy, no per-pixel Python loop.
    """
    e = np.ascontiguousarray((np.asarray(edges) > 0).astype(np.uint8))
    if e.ndim != 2:
        raise ValueError(f"not an edge map: shape {e.shape}")
    contours, hierarchy = cv2.findContours(e, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return []
    width = e.shape[1]
    chains: list[np.ndarray] = []
    seen = np.zeros(e.shape, dtype=bool)
    parents = hierarchy[0][:, 3].tolist()
    for idx, cnt in enumerate(contours):
        if parents[idx] != -1:  # a hole's border: the same pixels as its outer border
            continue
        c = cnt[:, 0, :]
        n = len(c)
        if n < min_points:  # (its pieces would be shorter still: none kept, nothing marked seen)
            continue
        if n < 3:
            pieces = [c]
        else:
            # a contour walks a one-pixel-wide chain out and back: start it at a turning point
            # (c[i - 1] == c[i + 1]) and keep each pixel's first visit
            # (c[i - 1] and c[i + 1] as np.roll's two shifted copies, without its wrapper)
            same = np.concatenate((c[-1:], c[:-1])) == np.concatenate((c[1:], c[:1]))
            turn = (same[:, 0] & same[:, 1]).nonzero()[0]  # (= np.flatnonzero of 1-D masks, here and below)
            if len(turn):
                t0 = int(turn[0])
                c = np.concatenate((c[t0:], c[:t0]))
            ids = c[:, 1].astype(np.int64) * width + c[:, 0]
            # each pixel's first visit: the first of each run of equal ids in a stable sort
            # (np.unique's return_index, without its wrapper)
            order = ids.argsort(kind="stable")
            sid = ids[order]
            head = np.ones(len(c), dtype=bool)
            head[1:] = sid[1:] != sid[:-1]
            keep = np.zeros(len(c), dtype=bool)
            keep[order[head]] = True
            keep &= ~seen[c[:, 1], c[:, 0]]
            # split into runs of kept, mutually adjacent points
            # (np.diff and ndarray.max without their wrappers: the same integer steps)
            step = np.maximum.reduce(np.abs(c[1:] - c[:-1]), axis=1) if len(c) > 1 else np.zeros(0, int)
            brk = np.ones(len(c), dtype=bool)
            brk[1:] = (~keep[1:]) | (~keep[:-1]) | (step > 1)
            starts = (brk & keep).nonzero()[0]
            brk_idx = brk.nonzero()[0]
            pos = brk_idx.searchsorted(starts, side="right")
            ends = np.where(pos < len(brk_idx), brk_idx[np.minimum(pos, len(brk_idx) - 1)], len(c))
            pieces = [c[s:t] for s, t in zip(starts, ends)]
        for seg in pieces:
            if len(seg) >= min_points:
                seen[seg[:, 1], seg[:, 0]] = True
                chains.append(seg.astype(np.int32))
    return chains


def orient_chain(chain: np.ndarray, grey: np.ndarray, offset: float = 2.0) -> np.ndarray:
    """The chain walked so that the brighter side lies on its right (image display, y down).

    With this order a convex corner of a bright region (a plate corner) has a positive
    cross product in the paper's convexity test (see :func:`swpd.vision.corners.triangle_corners`).
    """
    p = np.asarray(chain, dtype=np.float64)
    if len(p) < 3:
        return np.asarray(chain)
    # np.gradient(p, axis=0) (central differences, one-sided at the ends) and np.linalg.norm
    # along axis 1: their operations, without their wrappers
    d = np.empty_like(p)
    d[1:-1] = (p[2:] - p[:-2]) / 2.0
    d[0] = (p[1] - p[0]) / 1.0
    d[-1] = (p[-1] - p[-2]) / 1.0
    nrm = np.sqrt(np.add.reduce(d * d, axis=1, keepdims=True))
    d = d / np.maximum(nrm, 1e-9)
    right = np.empty_like(d)  # display-right of the walking direction
    right[:, 0], right[:, 1] = -d[:, 1], d[:, 0]
    h, w = grey.shape[:2]
    lim = np.array([w - 1, h - 1])
    # (np.clip's pixels; np.rint = np.round on floats)
    a = np.minimum(np.maximum(np.rint(p + offset * right), 0), lim).astype(int)
    b = np.minimum(np.maximum(np.rint(p - offset * right), 0), lim).astype(int)
    diff = grey[a[:, 1], a[:, 0]].astype(float) - grey[b[:, 1], b[:, 0]].astype(float)
    return np.asarray(chain) if diff.sum() >= 0 else np.asarray(chain)[::-1].copy()


def ridge_map(grey: np.ndarray, max_width: int = 9, blur_sigma: float = 1.0) -> np.ndarray:
    """Dark-ridge strength (float32): morphological black-hat with a square of side 2*max_width+1.

    A thin dark line (an I-gap or V-groove seam, up to ``max_width`` px wide) scores its depth
    below the surrounding plates; a step edge (plate/table boundary) or a large dark area
    scores ~0. The square (separable) structuring element keeps it fast on full frames.
    """
    g = to_grey(grey)
    if blur_sigma > 0:
        g = cv2.GaussianBlur(g, (0, 0), blur_sigma)
    k = 2 * int(max_width) + 1
    se = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    # replicate padding: a strip of background between an object and the image border is
    # not a thin dark line
    pad = cv2.copyMakeBorder(g, k, k, k, k, cv2.BORDER_REPLICATE)
    return cv2.morphologyEx(pad, cv2.MORPH_BLACKHAT, se)[k:-k, k:-k].astype(np.float32)


def coverage_gap(edges: np.ndarray, points: np.ndarray, step_px: float, tol_px: float = 1.5, distance: bool = False) -> float:
    """Longest run (px) along a sampled curve ``points`` without an edge pixel within ``tol_px``.

    ``points`` are consecutive samples ``step_px`` apart. This is the paper's "the recognised
    edge is disconnected ... the disconnected distance" measured along the fitted curve.
    With ``distance`` the first argument is already the distance map to the nearest edge pixel
    (``cv2.distanceTransform`` of the non-edge mask), so callers can reuse it.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return 0.0
    if distance:
        dist = np.asarray(edges, dtype=np.float32)
    else:
        e = (np.asarray(edges) > 0).astype(np.uint8)
        dist = cv2.distanceTransform(1 - e, cv2.DIST_L2, 3)
    h, w = dist.shape
    xi = np.rint(pts[:, 0]).astype(int)  # (= np.round on floats, without its wrapper)
    yi = np.rint(pts[:, 1]).astype(int)
    inside = (xi >= 0) & (xi < w) & (yi >= 0) & (yi < h)
    covered = np.zeros(len(pts), dtype=bool)
    covered[inside] = dist[yi[inside], xi[inside]] <= tol_px
    missing = ~covered
    if not missing.any():
        return 0.0
    # longest run of consecutive missing samples
    idx = np.flatnonzero(np.diff(np.concatenate([[0], missing.astype(np.int8), [0]])))
    runs = idx[1::2] - idx[0::2]
    return float(runs.max() * step_px)
