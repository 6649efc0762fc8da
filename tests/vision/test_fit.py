"""Eq. 1 polynomial fits in an aligned frame, intersections, and the sub-pixel edge models."""

import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from swpd.vision import fit
from vision_synth import butt_joint


def test_near_vertical_line_with_outliers():
    rng = np.random.default_rng(1)
    y = np.arange(0, 100, 1.0)
    x = 50 + 0.01 * y + rng.normal(0, 0.2, len(y))
    pts = np.stack([x, y], 1)
    pts[::17, 0] += 15  # outliers
    c = fit.fit_curve(pts, degree=3)
    assert c is not None
    res = c.residuals(np.stack([50 + 0.01 * y, y], 1))
    assert np.abs(res).max() < 0.2
    assert not c.inliers[::17].any()


def test_intersection_of_a_parabola_and_a_line():
    xs = np.linspace(0, 40, 81)
    parab = fit.fit_curve(np.stack([xs, 0.02 * (xs - 20) ** 2 + 10], 1), degree=2)
    line = fit.fit_curve(np.stack([np.full(50, 30.0), np.linspace(0, 49, 50)], 1), degree=1)
    p = fit.intersect_curves(parab, line, *parab.s_range)
    assert np.allclose(p, [30.0, 0.02 * 100 + 10], atol=1e-3)


def test_line_intersection():
    p = fit.line_intersection([0, 0], [1, 0], [5, -3], [0, 1])
    assert np.allclose(p, [5, 0])
    assert fit.line_intersection([0, 0], [1, 0], [0, 1], [2, 0]) is None


def test_normal_cdf():
    z = np.array([-3.0, -1.0, 0.0, 0.5, 2.0])
    ref = np.array([0.0013498980, 0.1586552539, 0.5, 0.6914624613, 0.9772498681])
    assert np.allclose(fit.normal_cdf(z), ref, atol=2e-7)


def _frame_samples(img, o, u):
    n = np.array([-u[1], u[0]])
    yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    d = np.stack([xx.ravel() - o[0], yy.ravel() - o[1]], 1)
    return d @ u, d @ n, img.ravel().astype(float)


def test_seam_profile_centre_is_unbiased_by_unequal_plates():
    # plates 190 vs 150 (a 20 % difference): the band centre must still be the gap centre
    for gap in (1.4, 2.5, 5.0):
        img, tr = butt_joint(size=(120, 100), swp=(100.3, 50.37), gap=gap, plate_a=190, plate_b=150, blur=0.8)
        s, t, v = _frame_samples(img, tr["swp"], tr["seam_dir"])
        m = (s > 5) & (s < 30) & (np.abs(t) < gap / 2 + 6)
        prof = fit.fit_seam_profile(s[m], t[m], v[m], width0=gap)
        assert prof is not None and prof.converged
        assert abs(prof.c[0]) < (0.1 if gap < 2 else 0.05), (gap, prof.c)
        if gap >= 5:  # narrower gaps trade width against darkness after blur
            assert abs(prof.width - gap) < 0.3


def test_step_edge_position_and_side_wall():
    for wall in (0.0, 5.0):
        img, tr = butt_joint(size=(120, 100), swp=(60.6, 50.0), seam_angle_deg=90, gap=2, wall=wall, wall_level=115, blur=0.7)
        # boundary is horizontal at y = 50 (plates below, y > 50); sample beside the seam
        u = np.array([0.0, -1.0])  # outward from the plates
        s, t, v = _frame_samples(img, tr["swp"], u)
        m = (np.abs(t) > 4) & (np.abs(t) < 16) & (s > -7) & (s < 9)
        st_ = fit.fit_step_edge(s[m], t[m], v[m], b0=0.0, double=True)
        assert abs(st_.b[0]) < 0.05
        assert st_.double == (wall > 0)
        if wall:
            assert abs(st_.height - wall) < 0.3


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 30), st.just(2)), elements=st.floats(-1e3, 1e3)),
       st.integers(1, 6))
def test_fit_curve_never_raises(pts, deg):
    c = fit.fit_curve(pts, degree=deg)
    if c is not None:
        assert np.isfinite(c.rms)


@settings(max_examples=30, deadline=None)
@given(arrays(np.float64, st.integers(0, 60), elements=st.floats(0, 255)))
def test_profile_fits_never_raise(v):
    n = len(v)
    s = np.linspace(-10, 10, n)
    t = np.cos(np.arange(n)) * 6
    fit.fit_seam_profile(s, t, v, width0=2.0)
    fit.fit_step_edge(s, t, v, double=True)


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 20), st.just(2)), elements=st.floats(-500, 500)),
       arrays(np.float64, st.tuples(st.integers(0, 20), st.just(2)), elements=st.floats(-500, 500)),
       st.floats(-100, 100), st.floats(-100, 100))
def test_line_and_intersection_helpers_never_raise(a, b, lo, span):
    fa, fb = fit.fit_curve(a, degree=2), fit.fit_curve(b, degree=1)
    if fa is not None and fb is not None:
        p = fit.intersect_curves(fa, fb, lo, lo + abs(span))
        assert p is None or np.all(np.isfinite(p))
    la, lb = fit.fit_line(a), fit.fit_line(b)
    if la is not None and lb is not None and np.all(np.isfinite(la[1])) and np.all(np.isfinite(lb[1])):
        fit.line_intersection(la[0], la[1], lb[0], lb[1])


def test_the_medians_are_numpys():
    rng = np.random.default_rng(11)
    for n in list(range(1, 12)) + [40, 41]:
        vals = rng.integers(0, 255, (n, 29)).astype(np.float64) * -0.5
        assert np.array_equal(fit.axis_medians(vals, 0), np.median(vals, axis=0))
        assert np.array_equal(fit.axis_medians(vals.T, 1), np.median(vals.T, axis=1))
        assert fit.fast_median(vals[:, 0]) == np.median(vals[:, 0])


def test_horner_is_numpys_polyval():
    rng = np.random.default_rng(3)
    for deg in range(0, 5):
        c = rng.normal(0.0, 10.0, deg + 1)
        x = rng.normal(0.0, 3.0, 50)
        assert np.array_equal(fit.horner(c, x), np.polyval(c, x))
        assert fit.horner(c, 0.7) == np.polyval(c, 0.7)
