"""Midpoint triangulation against synthetic ground truth (the paper's calibration)."""

from __future__ import annotations


import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from swpd.config import StereoSettings
from swpd.geometry import Pose, make_transform, rpy_to_matrix
from swpd.stereo import calibration, handeye, triangulate as tr
from exact_views import EXAMPLE, project



@pytest.fixture(scope="module")
def calib():
    return calibration.load(EXAMPLE)



def rig_points(n, seed=0):
    """Points 550-750 mm away that both cameras of the paper's rig see."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(550, 750, n)
    # The optical axes cross ~660 mm ahead, the right camera looks back towards -x.
    x = rng.uniform(-0.2, 0.2, n) * z
    y = rng.uniform(-0.2, 0.2, n) * z
    return np.column_stack([x, y, z])


def test_exact_pixels_give_the_point_back(calib):
    pts = rig_points(200)
    ul, ur = project(calib, pts)
    w, h = calib.image_size
    assert np.all((ul >= 0) & (ul < [w, h])) and np.all((ur >= 0) & (ur < [w, h]))
    for P, a, b in zip(pts[:20], ul[:20], ur[:20], strict=True):
        t = tr.triangulate(calib, a, b)
        assert np.linalg.norm(t.point_mm - P) < 1e-6
        assert t.ray_gap_mm < 1e-6 and t.epipolar_px < 1e-6
        assert tr.check(t, StereoSettings()) is None
    many = tr.triangulate_many(calib, ul, ur)
    assert np.abs(many["point_mm"] - pts).max() < 1e-6
    # The foot on the left ray is at distance |P| along it (depth_left is a range, not z).
    assert np.allclose(many["depth_left_mm"], np.linalg.norm(pts, axis=1), atol=1e-6)


def test_point_is_in_the_left_camera_frame(calib):
    # A point on the left optical axis projects to the left principal point.
    P = np.array([0.0, 0.0, 660.0])
    ul, ur = project(calib, P)
    assert np.allclose(ul[0], [calib.K1[0, 2], calib.K1[1, 2]], atol=1e-9)
    t = tr.triangulate(calib, ul[0], ur[0])
    assert np.allclose(t.point_mm, P, atol=1e-6)


def test_epipolar_distance_is_right_image_pixels_off_the_line(calib):
    P = np.array([20.0, -30.0, 640.0])
    ul, ur = project(calib, P)
    # Move the undistorted right point by d px perpendicular to its epipolar line, then
    # re-distort it: the reported epipolar distance must be d.
    F = tr.fundamental_matrix(calib)
    nl = tr.undistort_normalised(calib.K1, calib.D1, ul)
    pl = calib.K1 @ np.array([*nl[0], 1.0])
    line = F @ pl
    normal = line[:2] / np.hypot(*line[:2])
    nr = tr.undistort_normalised(calib.K2, calib.D2, ur)
    pr = (calib.K2 @ np.array([*nr[0], 1.0]))[:2]
    for d in (0.5, 1.0, 3.0):
        moved = pr + d * normal
        xn = np.linalg.solve(calib.K2, np.array([*moved, 1.0]))
        raw, _ = cv2.projectPoints(xn.reshape(1, 3), np.zeros(3), np.zeros(3), calib.K2, calib.D2)
        t = tr.triangulate(calib, ul[0], raw.reshape(2))
        assert t.epipolar_px == pytest.approx(d, abs=1e-6)
    # Moving along the line changes depth but keeps the point on the epipolar line.
    along = pr + 3.0 * np.array([-normal[1], normal[0]])
    xn = np.linalg.solve(calib.K2, np.array([*along, 1.0]))
    raw, _ = cv2.projectPoints(xn.reshape(1, 3), np.zeros(3), np.zeros(3), calib.K2, calib.D2)
    t = tr.triangulate(calib, ul[0], raw.reshape(2))
    assert t.epipolar_px < 1e-6 and t.ray_gap_mm < 1e-6
    assert abs(t.point_mm[2] - P[2]) > 1.0


def test_ray_gap_is_the_common_perpendicular(calib):
    # Independent construction: pick two skew rays by hand, project points on them.
    P = np.array([10.0, 5.0, 650.0])
    ul, _ = project(calib, P)
    d1 = P / np.linalg.norm(P)
    c2 = -calib.R.T @ calib.T
    # Q is 0.8 mm off the left ray, sideways (out of the epipolar plane); the right ray
    # passes through Q from c2, so the rays are skew.
    Q = P + 0.8 * np.cross(d1, P - c2) / np.linalg.norm(np.cross(d1, P - c2))
    _, ur = project(calib, Q)
    t = tr.triangulate(calib, ul[0], ur[0])
    d2 = (Q - c2) / np.linalg.norm(Q - c2)
    cross = np.cross(d1, d2)
    expected_gap = abs(np.dot(c2, cross)) / np.linalg.norm(cross)
    assert t.ray_gap_mm == pytest.approx(expected_gap, rel=1e-6)
    # The midpoint lies between the two feet: within gap/2 of each ray.
    def dist_to_ray(X, o, d):
        v = X - o
        return np.linalg.norm(v - np.dot(v, d) * d)
    assert dist_to_ray(t.point_mm, np.zeros(3), d1) == pytest.approx(expected_gap / 2, rel=1e-6)
    assert dist_to_ray(t.point_mm, c2, d2) == pytest.approx(expected_gap / 2, rel=1e-6)


def test_pixel_noise_grows_the_gap_and_the_error(calib):
    pts = rig_points(400, seed=1)
    ul, ur = project(calib, pts)
    rng = np.random.default_rng(2)
    med = []
    for sigma in (0.1, 0.5, 2.0):
        r = tr.triangulate_many(
            calib, ul + rng.normal(0, sigma, ul.shape), ur + rng.normal(0, sigma, ur.shape)
        )
        err = np.linalg.norm(r["point_mm"] - pts, axis=1)
        med.append((np.median(r["ray_gap_mm"]), np.median(err), np.median(r["epipolar_px"])))
    gaps, errs, epis = zip(*med, strict=True)
    assert gaps[0] < gaps[1] < gaps[2] and errs[0] < errs[1] < errs[2]
    # Linear in the noise for small noise: 5x noise -> ~5x (loosely).
    assert 3 < gaps[1] / gaps[0] < 7 and 3 < errs[1] / errs[0] < 7
    # The epipolar distance is noise projected on one direction: median ~ 0.67 * sigma * sqrt(2)
    # (the left noise also moves the line). Bound it loosely.
    assert 0.3 * 0.5 < epis[1] < 2.0 * 0.5
    # At 0.1 px the paper's rig puts the point within ~1 mm.
    assert errs[0] < 0.6


def test_check_refuses_and_explains(calib):
    st = StereoSettings(max_ray_gap_mm=1.5, max_epipolar_px=2.0)
    P = np.array([0.0, 0.0, 660.0])
    ul, ur = project(calib, P)
    off = tr.triangulate(calib, ul[0], ur[0] + [0.0, 6.0])  # vertical shift ~ across the lines
    why = tr.check(off, st)
    assert why is not None and "epipolar" in why
    loose = StereoSettings(max_ray_gap_mm=1.5, max_epipolar_px=50.0)
    why = tr.check(off, loose)
    assert why is not None and "miss each other" in why
    assert tr.check(off, StereoSettings(max_ray_gap_mm=100, max_epipolar_px=50)) is None
    # A point behind the cameras: project a point at negative depth (mirror the rays).
    behind = tr.triangulate(calib, ul[0], [calib.K2[0, 2] + 300, calib.K2[1, 2]])
    why = tr.check(behind, StereoSettings(max_ray_gap_mm=100, max_epipolar_px=100))
    assert behind.depth_left_mm < 0 or behind.depth_right_mm < 0
    assert why is not None and "behind" in why


def test_parallel_rays_give_no_point():
    K = np.array([[600.0, 0, 384], [0, 600, 288], [0, 0, 1]])
    cal = calibration.StereoCalibration(
        K, np.zeros(5), K, np.zeros(5), np.eye(3), np.array([-100.0, 0, 0]), (768, 576)
    )
    t = tr.triangulate(cal, [384, 288], [384, 288])
    assert not np.any(np.isfinite(t.point_mm))
    assert t.ray_gap_mm == pytest.approx(100.0)
    assert "parallel" in tr.check(t, StereoSettings())


@pytest.mark.parametrize("bad", [[1.0], [np.nan, 2.0], "ab", [[1, 2, 3]], None])
def test_bad_pixels_are_value_errors(calib, bad):
    with pytest.raises(ValueError):
        tr.triangulate(calib, bad, [1.0, 2.0])


def test_camera_to_base_is_pose_times_handeye(calib):
    pose = Pose(812.5, -143.0, 455.0, 178.0, -3.5, 92.0)
    X_c = np.array([12.0, -8.0, 660.0])
    got = handeye.camera_to_base(calib, pose, X_c)
    # Independent: rotate/translate by hand, step by step.
    X_t = calib.R_cam2tool @ X_c + calib.t_cam2tool
    X_b = rpy_to_matrix(178.0, -3.5, 92.0) @ X_t + np.array([812.5, -143.0, 455.0])
    assert np.allclose(got, X_b, atol=1e-9)
    assert np.allclose(
        handeye.base_from_camera(calib, pose), pose.matrix() @ make_transform(calib.R_cam2tool, calib.t_cam2tool)
    )
    with pytest.raises(ValueError):
        handeye.camera_to_base(calib, pose, [1.0, 2.0])
    with pytest.raises(ValueError):
        handeye.camera_to_base(calib, pose, "abc")
    # A refused (parallel-ray) point stays NaN instead of raising in the caller's path.
    assert np.all(np.isnan(handeye.camera_to_base(calib, pose, [np.nan] * 3)))
    bare = calibration.StereoCalibration(calib.K1, calib.D1, calib.K2, calib.D2, calib.R, calib.T, calib.image_size)
    with pytest.raises(calibration.CalibrationError):
        handeye.camera_to_base(bare, pose, X_c)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-0.25, 0.25), y=st.floats(-0.25, 0.25), z=st.floats(300.0, 1500.0),
    du=st.floats(-3.0, 3.0), dv=st.floats(-3.0, 3.0),
)
def test_property_exact_and_bounded(x, y, z, du, dv):
    calib = calibration.load(EXAMPLE)
    P = np.array([x * z, y * z, z])
    ul, ur = project(calib, P)
    t = tr.triangulate(calib, ul[0], ur[0])
    assert np.linalg.norm(t.point_mm - P) < 1e-7 * z
    # Disturb the right pixel: the gap and the epipolar distance stay consistent with each
    # other (both zero only on the epipolar line) and the midpoint stays between the rays.
    t2 = tr.triangulate(calib, ul[0], ur[0] + [du, dv])
    assert t2.ray_gap_mm >= 0 and t2.epipolar_px >= 0
    assert t2.epipolar_px <= np.hypot(du, dv) * 1.5 + 1e-9  # distortion stretches pixels a little
    if t2.epipolar_px < 1e-9:
        assert t2.ray_gap_mm < 1e-6
