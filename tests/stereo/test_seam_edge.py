"""The seam frame from the plates' end edge (swpd.stereo.seam_edge) against exact projections
(OpenCV's ``projectPoints``) of a synthetic cylinder cut square across its axis and of a flat
plate, and its refusals where its assumptions do not hold."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from swpd.stereo import calibration, seam as sm, seam_edge as se
from swpd.torch import angle_between_deg
from exact_views import EXAMPLE, project

SWP = np.array([0.0, 0.0, 660.0])
TILT = math.radians(12.0)
# the part's axes in the left camera frame (x right, y down, z ahead), turned by the view tilt:
# ALONG the seam at the top (image right), AXIS the cylinder's axis (the end edge), UP out of it
_rot = np.array([[1, 0, 0], [0, math.cos(TILT), -math.sin(TILT)], [0, math.sin(TILT), math.cos(TILT)]])
ALONG, AXIS, UP = _rot @ [1.0, 0, 0], _rot @ [0, 1.0, 0], _rot @ [0, 0, -1.0]


@pytest.fixture(scope="module")
def calib():
    return calibration.load(EXAMPLE)



def seam_and_frame(radius: float | None, swp_angle_deg: float = 30.0):
    """The seam from the SWP (s = 0) towards the EWP (s < 0 along ALONG), the true travel
    direction and normal at the SWP: on a cylinder of ``radius`` about AXIS, or flat (None)."""
    s = np.linspace(0.0, -200.0, 2001)
    if radius is None:
        return SWP + s[:, None] * ALONG, -ALONG, UP
    p1 = math.radians(swp_angle_deg)
    centre = SWP - radius * (math.sin(p1) * ALONG + math.cos(p1) * UP)
    phi = p1 + s / radius
    pts = centre + radius * (np.sin(phi)[:, None] * ALONG + np.cos(phi)[:, None] * UP)
    travel = -(math.cos(p1) * ALONG - math.sin(p1) * UP)
    normal = math.sin(p1) * ALONG + math.cos(p1) * UP
    return pts, travel, normal


def centre_lines(calib, seam_pts):
    left_px, right_px = project(calib, seam_pts)
    out = []
    for px in (left_px, right_px):
        px = _every_2px(px)
        out.append(sm.CentreLine(px, sm._tangents(px), np.ones(len(px), bool)))
    return out


def _every_2px(px):
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(px, axis=0), axis=1))])
    targets = np.arange(0.0, s[-1], 2.0)
    return np.column_stack([np.interp(targets, s, px[:, k]) for k in range(2)])


def image_edge(px) -> se.ImageEdge:
    vx, vy, x0, y0 = cv2.fitLine(np.asarray(px, np.float32), cv2.DIST_L2, 0, 0.01, 0.01).reshape(-1)
    return se.ImageEdge(np.array([x0, y0], float), np.array([vx, vy], float), 0.0, len(px))


def plate_edges(calib, direction_plus, direction_minus=None):
    """Both plates' end edges from the SWP (1 to 60 mm either side) in both views."""
    direction_minus = direction_plus if direction_minus is None else direction_minus
    y = np.linspace(1.0, 60.0, 40)[:, None]
    views = [project(calib, SWP + y * direction_plus), project(calib, SWP - y * direction_minus)]
    return [image_edge(v[0]) for v in views], [image_edge(v[1]) for v in views]


@pytest.mark.parametrize("radius, tol_deg", [(600.0, 0.2), (320.0, 0.2), (None, 0.2),
                                             # the quadratic image tangent over 45 px is off
                                             # on this tighter bend: 0.46 deg here
                                             (150.0, 0.8)])
def test_frame_from_the_end_edge_is_the_true_frame(calib, radius, tol_deg):
    seam_pts, travel, normal = seam_and_frame(radius)
    left, right = centre_lines(calib, seam_pts)
    edges_l, edges_r = plate_edges(calib, AXIS)
    f = se.frame_from_edges(calib, edges_l, edges_r, left, right)
    assert f.ok, f.reason
    assert angle_between_deg(f.edge, AXIS) < 0.05 or angle_between_deg(-f.edge, AXIS) < 0.05
    assert angle_between_deg(f.travel, travel) < tol_deg
    assert angle_between_deg(f.normal, normal) < tol_deg
    assert f.crossing_deg > 60


def test_plates_whose_edges_disagree_are_refused(calib):
    """One plate's end cut 4 deg off square (turned about the normal): not one square-cut end."""
    seam_pts, _, normal = seam_and_frame(320.0)
    left, right = centre_lines(calib, seam_pts)
    a = math.radians(4.0)
    turned = math.cos(a) * AXIS + math.sin(a) * np.cross(normal, AXIS)
    edges_l, edges_r = plate_edges(calib, AXIS, turned)
    f = se.frame_from_edges(calib, edges_l, edges_r, left, right)
    assert not f.ok and "disagree" in f.reason


def test_an_edge_along_the_epipolar_lines_is_refused(calib):
    """An end edge running along the baseline (x) is as poorly triangulated as the seam."""
    seam_pts, _, _ = seam_and_frame(None)
    left, right = centre_lines(calib, seam_pts)
    baseline = -calib.R.T @ np.asarray(calib.T, float).reshape(3)
    edges_l, edges_r = plate_edges(calib, baseline / np.linalg.norm(baseline))
    f = se.frame_from_edges(calib, edges_l, edges_r, left, right)
    assert not f.ok and "epipolar" in f.reason


def test_no_edge_found_is_refused(calib):
    seam_pts, _, _ = seam_and_frame(320.0)
    left, right = centre_lines(calib, seam_pts)
    edges_l, edges_r = plate_edges(calib, AXIS)
    f = se.frame_from_edges(calib, [edges_l[0], None], edges_r, left, right)
    assert not f.ok and f.travel is None and "not found" in f.reason


def test_plate_edge_found_in_an_image_of_a_square_plate_end():
    """A bright plate ending on a dark table along a known line, seen obliquely with a darker
    end face beyond the top edge: the top edge is found, not the end face's far edge."""
    h, w = 240, 320
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    slope = 0.12  # the edge: x = 200 + slope * (y - 120)
    x_edge = 200 + slope * (yy - 120)
    img = np.where(xx < x_edge, 180.0, np.where(xx < x_edge + 2.5, 20.0, 70.0))
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 0.8)
    seam_tangent = np.array([-1.0, 0.0])  # the seam runs from the edge into the plate (left)
    corner = np.array([200.0, 120.0])
    for side in (1, -1):
        e = se.plate_edge(img, corner, seam_tangent, side)
        assert e is not None and e.rms_px < 0.3  # the unsmoothed image's pixel steps
        # on the true line, along its direction
        assert abs(e.point_px[0] - (200 + slope * (e.point_px[1] - 120))) < 0.15
        true_dir = np.array([slope, 1.0]) / math.hypot(slope, 1.0)
        assert math.degrees(math.acos(min(1.0, abs(e.direction_px @ true_dir)))) < 0.3


def test_plate_edge_walk_ends_where_the_edge_fades_out():
    # outside case_003 hung SEAM here: after a found sample, a missing one made the walk
    # restart from the same point for ever. An edge that stops half way along the reach.
    import threading

    grey = np.full((300, 300), 60, np.uint8)
    grey[:, 150:] = 180                  # the plate's end edge: x = 150, plate to the right
    grey[262:, 100:200] = 120            # ... fading out below y = 262 (no step there)
    result = {}

    def walk():
        result["edge"] = se.plate_edge(grey, (150.0, 200.0), np.array([1.0, 0.0]), 1)

    th = threading.Thread(target=walk, daemon=True)
    th.start()
    th.join(timeout=20)
    assert not th.is_alive(), "the edge walk did not end"
    edge = result["edge"]
    assert edge is not None
    assert abs(edge.point_px[0] - 150.0) < 1.0 and abs(edge.direction_px[0]) < 0.05
