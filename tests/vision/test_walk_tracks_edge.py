"""The occlusion test's walk along the boundary follows the plate's edge (:mod:`swpd.vision.edge_track`).

The walk extrapolates the top edge line fitted over ~12 px at the seam end for up to 320 px; a
direction error of a couple of degrees there (plate texture, a slightly curved plate edge) used to
move it off the edge 150 px on, which the walk read as the plate's corner with an edge still on the
line beyond: an occluder's silhouette, refusing a clear SWP (outside rendered pairs, clean plates).
"""

import cv2
import numpy as np

from swpd.config import VisionSettings
from swpd.vision import edge_track
from swpd.vision import swp as vswp

SS = 4


def _bent_edge_joint(bend_deg: float, occluder: bool = False, seed: int = 0):
    """A butt joint (seam along -x from the SWP, boundary along +y), whose lower plate's edge
    bends inwards by ``bend_deg`` 30 px below the seam and runs on 200 px to the plate's corner.
    ``occluder``: a dark bar over the table continuing the boundary past that corner."""
    w, h = 768, 576
    swp = np.array([430.3, 180.6])
    hw = 1.2
    table, plate_a, plate_b, gap = 70.0, 175.0, 160.0, 35.0
    canvas = np.full((h * SS, w * SS), table, np.float32)

    def poly(pts, level):
        p = (np.asarray(pts, float) + 0.5) * SS - 0.5
        cv2.fillPoly(canvas, [np.round(p * 16).astype(np.int32)], float(level), cv2.LINE_8, 4)

    x0 = swp[0]
    kink_y = swp[1] + 30.0
    end_y = swp[1] + 230.0
    x_end = x0 - (end_y - kink_y) * np.tan(np.radians(bend_deg))
    poly([(150, swp[1] - hw - 120), (x0, swp[1] - hw - 120), (x0, swp[1] - hw), (150, swp[1] - hw)], plate_a)
    poly([(150, swp[1] + hw), (x0, swp[1] + hw), (x0, kink_y), (x_end, end_y), (150, end_y)], plate_b)
    poly([(150, swp[1] - hw), (x0, swp[1] - hw), (x0, swp[1] + hw), (150, swp[1] + hw)], gap)
    if occluder:
        poly([(x_end - 1, end_y), (x_end + 60, end_y), (x_end + 60, h), (x_end - 1, h)], 25.0)
    img = cv2.resize(canvas, (w, h), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 0.8) + np.random.default_rng(seed).normal(0, 1.5, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8), swp


def test_a_plate_edge_off_the_fitted_line_by_degrees_is_not_an_occluder():
    # (the old straight walk: occlusion 0.05, refused)
    img, swp = _bent_edge_joint(1.5)
    det = vswp.detect_swp(img, VisionSettings())
    assert det.ok, det.reason
    assert det.factors["occlusion"] > 0.9
    assert np.linalg.norm(np.subtract(det.swp_px, swp)) < 0.3


def test_tracked_walk_moves_the_line_onto_the_edge_and_extrapolates_past_the_corner():
    img, swp = _bent_edge_joint(1.5)
    dist = np.arange(4.0, 320.0, 2.0)
    corner = swp + np.array([0.0, 1.2])
    line = corner[None, :] + dist[:, None] * np.array([0.0, 1.0])[None, :]
    u_out = np.array([1.0, 0.0])
    tracked = edge_track.track_edge(img.astype(np.float64), line, u_out, 160.0, 70.0)
    assert tracked.seen >= 80  # the edge is followed down to near the plate's corner (y ~ 410)
    # the edge's true x at each followed sample: straight, then bent by 1.5 deg
    y = tracked.points[: tracked.seen, 1]
    x_true = swp[0] - np.clip(y - (swp[1] + 30.0), 0, None) * np.tan(np.radians(1.5))
    assert np.max(np.abs(tracked.points[20 : tracked.seen, 0] - x_true[20:])) < 1.0


def test_an_edge_far_steeper_than_the_fitted_line_is_not_followed():
    # 4 deg off the fitted line: not that line's drift (a streak of the table beside it)
    img, swp = _bent_edge_joint(4.0)
    dist = np.arange(4.0, 320.0, 2.0)
    line = (swp + np.array([0.0, 1.2]))[None, :] + dist[:, None] * np.array([0.0, 1.0])[None, :]
    tracked = edge_track.track_edge(img.astype(np.float64), line, np.array([1.0, 0.0]), 160.0, 70.0)
    assert tracked.seen == 0 and np.array_equal(tracked.points, line)


def test_an_occluder_continuing_the_tracked_edge_is_still_one():
    # a dark bar over the table right on the (bent) edge's line past the plate's corner
    img, _ = _bent_edge_joint(1.5, occluder=True)
    det = vswp.detect_swp(img, VisionSettings())
    assert not det.ok or det.factors["occlusion"] < 0.5


def test_the_running_median_is_numpys_nanmedian_over_the_seen_samples():
    import warnings

    rng = np.random.default_rng(7)
    k = edge_track.TRACK_SMOOTH_SAMPLES // 2
    for _ in range(300):
        n = int(rng.integers(1, 120))
        offset = rng.normal(0.0, 3.0, n).round(int(rng.integers(0, 3)))
        good = rng.random(n) < rng.random()
        padded = np.concatenate([np.full(k, np.nan), np.where(good, offset, np.nan), np.full(k, np.nan)])
        windows = np.lib.stride_tricks.sliding_window_view(padded, edge_track.TRACK_SMOOTH_SAMPLES)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            expected = np.nan_to_num(np.nanmedian(windows, axis=1), nan=0.0)
        assert np.array_equal(edge_track._running_median(offset, good), expected)
