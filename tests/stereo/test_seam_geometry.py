"""The seam matched between the views, its conditioning, resampling and the surface alignment,
against synthetic ground truth: exact projections of known 3D curves (OpenCV's own
``projectPoints``) and a texture warped by a known disparity plane."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from swpd.stereo import calibration, seam as sm, surface as sf
from exact_views import EXAMPLE, project



@pytest.fixture(scope="module")
def calib():
    return calibration.load(EXAMPLE)



def line(px):
    px = np.asarray(px, float)
    return sm.CentreLine(px, sm._tangents(px), np.ones(len(px), bool))


def curve_3d(kind: str, n: int = 200) -> np.ndarray:
    s = np.linspace(-60, 60, n)
    if kind == "steep":  # runs down the image: crosses the (near-horizontal) epipolar lines
        return np.column_stack([0.15 * s, s, 660 + 0.2 * s])
    if kind == "s-curve":
        return np.column_stack([s, -20 + 15 * np.sin(s / 20.0), 660 + 0.3 * s])
    return np.column_stack([s, 0.05 * s, 660 + 0.25 * s])  # "flat": nearly along the epipolar lines


def distance_to_polyline(points, poly):
    a, b = poly[:-1], poly[1:]
    ab = b - a
    out = []
    for p in points:
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        out.append(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))
    return np.array(out)


@pytest.mark.parametrize("kind", ["steep", "s-curve", "flat"])
def test_matched_seam_lies_on_the_true_curve(calib, kind):
    truth = curve_3d(kind, 2000)
    left_px, _ = project(calib, curve_3d(kind, 60)[5:-5])
    _, right_px = project(calib, truth[::7])  # the right line sampled elsewhere than the left
    m = sm.match_epipolar(calib, line(left_px), line(right_px))
    good = np.all(np.isfinite(m.point_mm), axis=1)
    assert good.mean() > 0.9
    d = distance_to_polyline(m.point_mm[good], truth)
    # exact projections: only the right polyline's chords between samples are off the curve
    assert np.median(d) < 0.05, np.median(d)
    assert np.all(m.ray_gap_mm[good] < 0.05)


def test_poorly_determined_where_the_seam_runs_along_the_epipolar_lines(calib):
    angles = {}
    for kind in ("steep", "flat"):
        lp, _ = project(calib, curve_3d(kind, 60)[5:-5])
        _, rp = project(calib, curve_3d(kind, 400))
        m = sm.match_epipolar(calib, line(lp), line(rp))
        angles[kind] = float(np.median(sm.crossing_angle_deg(m.crossing_sine)))
    assert angles["steep"] > 45
    assert angles["flat"] < 8  # below seam.min_crossing_deg: marked poorly determined
    # the angle agrees with the image: the right seam's direction against the epipolar line
    lp, _ = project(calib, curve_3d("steep", 60)[5:-5])
    _, rp = project(calib, curve_3d("steep", 400))
    seam_dir = rp[-1] - rp[0]
    epi_dir = sm.epipolar_direction_px(calib, lp[:1])[0]  # left image, same rig: ~ the right's
    direct = math.degrees(math.acos(abs(seam_dir @ epi_dir) / np.linalg.norm(seam_dir)))
    assert abs(direct - angles["steep"]) < 15


def test_s_curve_crossing_picked_near_the_expected_point(calib):
    """An S-curve crosses one epipolar line up to three times: the expected point decides."""
    truth = curve_3d("s-curve", 2000)
    lp, _ = project(calib, curve_3d("s-curve", 60)[5:-5])
    _, rp = project(calib, truth[::5])
    _, expected = project(calib, curve_3d("s-curve", 60)[5:-5] + [0.0, 0.0, 3.0])  # 3 mm off in depth
    m = sm.match_epipolar(calib, line(lp), line(rp), expected)
    d = distance_to_polyline(m.point_mm[np.all(np.isfinite(m.point_mm), 1)], truth)
    assert np.percentile(d, 95) < 0.1


def test_resample_spacing_and_flags():
    t = np.linspace(0, math.pi / 2, 500)
    arc = np.column_stack([100 * np.cos(t), 100 * np.sin(t), np.zeros_like(t)])
    flags = np.zeros(len(arc), bool)
    flags[250:260] = True
    out, out_flags = sm.resample(arc, 5.0, flags)
    gaps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert np.allclose(gaps[:-1], 5.0, atol=0.01)  # chords of 5 mm arcs on R 100: 4.9995 mm
    assert gaps[-1] <= 5.0 + 1e-9
    assert np.allclose(np.linalg.norm(out[:, :2], axis=1), 100, atol=0.01)
    assert np.allclose(out[-1], arc[-1])
    flagged_s = np.flatnonzero(out_flags) * 5.0
    assert len(flagged_s) >= 1 and np.all((flagged_s > 50 * math.pi / 2 * 0.98 - 5) & (flagged_s < 83.5))


def test_tangent_at_start_of_an_arc():
    t = np.linspace(0, 1.0, 300)
    arc = np.column_stack([200 * np.sin(t), 200 * (1 - np.cos(t)), np.zeros_like(t)])
    d = sm.tangent_at_start(arc, 40.0)
    assert math.degrees(math.acos(d @ [1.0, 0.0, 0.0])) < 0.1


def test_alignment_recovers_a_known_disparity_plane(calib):
    """A random texture on the left; the right is it warped by d = c + a s + b t: the fit
    returns that plane, the SWP anchor pinned or not."""
    rng = np.random.default_rng(3)
    h, w = 300, 500
    tex = cv2.GaussianBlur(rng.uniform(0, 255, (h, w)).astype(np.float32), (0, 0), 2.0) * 3 - 200
    tex = np.clip(tex, 0, 255).astype(np.float32)
    centre, along = np.array([250.0, 150.0]), np.array([1.0, 0.0])
    true = np.array([40.0, 3.0, -2.0])  # per 100 px along / across
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    # the model: left(x, y) = right(x - d(x, y), y); so right(x_r, y) = left(x, y) with x solving
    # x - d(x, y) = x_r (d is linear in x)
    a, b = 3.0 / 100, -2.0 / 100
    x_of = (xs + 40.0 - a * 250 + b * (ys - 150)) / (1 - a)
    right = cv2.remap(tex, x_of.astype(np.float32), ys, cv2.INTER_LINEAR)
    strip = np.column_stack([xs[100:200, 150:350].ravel(), ys[100:200, 150:350].ravel()]).astype(float)
    for pinned in (False, True):
        anchors = [(centre, 40.0)]
        f = sf.align_disparity(tex, right, strip, centre, along, anchors, pinned=pinned)
        assert f.converged
        # the start is 40 px of disparity with no slope: the fit must find the slopes
        assert np.allclose(f.coeffs, true, atol=0.02), f.coeffs


def test_fit_plane_trims_outliers():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-50, 50, (500, 2))
    n_true = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    z = 600 - (n_true[0] * xy[:, 0] + n_true[1] * xy[:, 1]) / n_true[2]
    pts = np.column_stack([xy, z + rng.normal(0, 0.05, 500)])
    pts[:40, 2] += 30  # a tack or the web
    plane = sf.fit_plane(pts)
    assert math.degrees(math.acos(abs(plane.normal @ n_true))) < 0.2
    assert plane.normal @ plane.centroid < 0  # towards the camera


def test_centreline_of_a_band_that_cannot_be_followed_is_the_start_alone():
    # a featureless image: no band sample refines, the line is the SWP alone, no exception
    grey = np.full((200, 300), 120, np.uint8)
    coarse = np.column_stack([np.linspace(150, 60, 12), np.full(12, 100.0)])
    line = sm.refine_centreline(grey, coarse, 2.0, start_px=(150.0, 100.0))
    assert len(line.points) == 1
    assert np.allclose(line.points[0], (150.0, 100.0))
    assert np.all(line.tangents == 0)


def test_measure_seam_refuses_a_seam_it_cannot_follow_from_the_swp(calib):
    # dev random cell 1051's small plate made measure_seam raise (np.gradient of one point)
    from types import SimpleNamespace

    from swpd.stereo import seam_measure

    grey = np.full((576, 768), 120, np.uint8)
    coarse = [(float(x), 300.0) for x in np.linspace(400, 300, 12)]
    det = SimpleNamespace(seam_px=coarse, swp_px=(400.0, 300.0), ewp_px=(300.0, 300.0),
                          corners_px=None, joint="butt")
    m = seam_measure.measure_seam(calib, grey, grey, det, det)
    assert "could not be followed from the SWP" in m.reason
    assert len(m.points_mm) == 0
