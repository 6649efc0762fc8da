"""The seam path (measure_seam -> seampath.build) under inputs it was not made for: each found by
sweeping it over the outside rendered set, the nine scenes and the dev random cells with their
detections perturbed. Each ends in a result or a refusal that says why, never an exception."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from swpd.stereo import calibration, surface as sf
from exact_views import EXAMPLE


@pytest.fixture(scope="module")
def calib():
    return calibration.load(EXAMPLE)


def _textured_pair(h: int, w: int, disparity: float) -> tuple[np.ndarray, np.ndarray]:
    """A random texture on the left; the right is it shifted by a constant ``disparity``
    (left(x, y) = right(x - d, y))."""
    rng = np.random.default_rng(5)
    tex = cv2.GaussianBlur(rng.uniform(0, 255, (h, w)).astype(np.float32), (0, 0), 2.0) * 3 - 200
    tex = np.clip(tex, 0, 255).astype(np.float32)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    right = cv2.remap(tex, xs + disparity, ys, cv2.INTER_LINEAR)
    return tex, right


def test_alignment_of_a_strip_longer_than_opencv_remap_takes_in_one_row():
    # a seam across the whole image gives a plate strip of more than 32767 pixels: cv2.remap
    # raised (its maps must have fewer than SHRT_MAX columns), out of measure_seam
    h, w = 160, 560
    left, right = _textured_pair(h, w, 30.0)
    ys, xs = np.mgrid[40:120, 60:500]
    strip = np.column_stack([xs.ravel(), ys.ravel()]).astype(float)
    assert len(strip) > 32767
    centre = np.array([280.0, 80.0])
    f = sf.align_disparity(left, right, strip, centre, np.array([1.0, 0.0]), [(centre, 29.0)])
    assert f is not None and f.converged
    assert np.allclose(f.coeffs, [30.0, 0.0, 0.0], atol=0.02), f.coeffs


def _seam(points, travel=(1.0, 0.0, 0.0), normal=(0.0, 0.0, -1.0)):
    from swpd.stereo.seam_measure import Seam3D

    pts = np.asarray(points, float)
    n = len(pts)
    return Seam3D(pts, np.zeros(n, bool), np.zeros(n), pts, np.asarray(travel, float),
                  np.asarray(normal, float), np.asarray(normal, float), False)


@pytest.mark.parametrize("points, travel, match", [
    # a seam doubling back: no travel direction where it turns (SeamFrame's ValueError escaped)
    ([[0, 0, 600], [5, 0, 600], [10, 0, 600], [5, 0, 600], [0, 0, 600]], (1, 0, 0), "turns back"),
    # the travel along the normal: no seam frame at the SWP
    ([[0, 0, 600], [10, 0, 600]], (0, 0, -1), "travel direction at the SWP"),
    ([[0, 0, 600], [10, 0, 600]], (0, 0, 0), "travel direction at the SWP"),
    # a point far off (rays nearly parallel): resampled first, it asked for TiBs (MemoryError)
    ([[0, 0, 600], [1e12, 0, 600]], (1, 0, 0), "raise seam.spacing_mm"),
    # a non-finite point made a one-point path silently
    ([[0, 0, 600], [np.nan, 0, 600], [10, 0, 600]], (1, 0, 0), "non-finite"),
])
def test_seam_path_refuses_a_seam_it_cannot_give_a_frame_along(points, travel, match):
    from swpd import seampath
    from swpd.config import SeamSettings

    with pytest.raises(seampath.SeamPathError, match=match):
        seampath.build(_seam(points, travel), SeamSettings())


def test_resampled_count_is_resamples():
    from swpd.stereo.seam import resample, resampled_count

    rng = np.random.default_rng(2)
    for _ in range(300):
        pts = np.cumsum(rng.uniform(-3, 3, (int(rng.integers(1, 30)), 3)), axis=0)
        spacing = float(rng.choice([0.5, 1.0, 2.5, 5.0, 7.3]))
        assert resampled_count(pts, spacing) == len(resample(pts, spacing)[0])


@pytest.fixture(scope="module")
def line_pair(calib):
    """The line-steel scene rendered and detected: (left, right, left detection, right detection)."""
    from swpd.config import VisionSettings
    from swpd.sim import render, scene as scenes
    from swpd.vision import swp

    sc = scenes.load_scene("line-steel")
    r = render.render_pair(sc, calib, sc.default_capture_pose(calib), seed=0)
    dl, dr = swp.detect_pair(r.left, r.right, VisionSettings(), calib)
    assert dl.ok and dr.ok
    return r.left, r.right, dl, dr


def _shifted(det, dx):
    return dataclasses.replace(det, swp_px=(det.swp_px[0] + dx, det.swp_px[1]))


@pytest.mark.slow
@pytest.mark.parametrize("change, match", [
    # cv2.remap raised: the lead-in from an SWP far outside made a strip of > 32767 pixels
    (lambda left, right, dl, dr: (left, right, _shifted(dl, 5000), _shifted(dr, 5000)), "outside the image"),
    # numpy's lstsq raised (SVD did not converge) on the NaN anchor
    (lambda left, right, dl, dr: (left, right, dataclasses.replace(dl, ewp_px=(float("nan"), 1.0)), dr),
     "not finite"),
    # an EWP far outside: its anchor pinned the plates' surface to nonsense (outside case_008,
    # 009, 020 gave a path)
    (lambda left, right, dl, dr: (left, right, dataclasses.replace(dl, ewp_px=(1e7, 1e7)), dr),
     "EWP (10000000.0, 10000000.0) is outside the image"),
    # a seam line from the EWP: measured doubled back (a path of twice the seam's points)
    (lambda left, right, dl, dr: (left, right, dataclasses.replace(dl, seam_px=dl.seam_px[::-1]), dr),
     "seam line starts"),
    # measured as it was: a calibration's rectification for another image size (half-size
    # images were refused only by chance, padded ones measured)
    (lambda left, right, dl, dr: (np.pad(left, 100), np.pad(right, 100), dl, dr),
     "but the calibration is for 768x576"),
])
def test_measure_seam_refuses_detections_it_cannot_measure(calib, line_pair, change, match):
    from swpd.stereo import seam_measure

    left, right, dl, dr = change(*line_pair)
    m = seam_measure.measure_seam(calib, left, right, dl, dr)
    assert not m.ok and match in m.reason
    assert len(m.points_mm) == 0 and m.travel is None


@pytest.mark.slow
def test_measure_seam_still_measures_the_unchanged_pair(calib, line_pair):
    # the refusals above are of the changes, not of the pair
    from swpd.stereo import seam_measure

    m = seam_measure.measure_seam(calib, *line_pair)
    assert m.ok, m.reason


@pytest.mark.slow
def test_measure_seam_refuses_a_seam_line_reaching_far_outside_the_image(calib, line_pair):
    # the lead-in from the SWP to the seam line's next point beyond START_DROP_PX was a point
    # every 2 px: to one at (1e7, 1e7) millions of samples, each refined (at 1e9, 1e9 GBs)
    import threading

    from swpd.stereo import seam_measure

    left, right, dl, dr = line_pair
    far = dataclasses.replace(dl, seam_px=[dl.seam_px[0], (1e7, 1e7)])
    result = {}

    def measure():
        result["seam"] = seam_measure.measure_seam(calib, left, right, far, dr)

    th = threading.Thread(target=measure, daemon=True)
    th.start()
    th.join(timeout=30)
    assert not th.is_alive(), "measure_seam did not end"
    assert "outside the image" in result["seam"].reason
