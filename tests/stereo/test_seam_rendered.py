"""The seam in 3D and the seam frame on rendered scenes, against the scenes' own geometry
(``swpd.sim.seam_truth``): a line seam on plates tilted by 20 deg, a curved plate (its frame
from the plates' end edge), and a V-groove not told as one, refused rather than given a wrong
frame."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from swpd.config import SeamSettings, VisionSettings
from swpd.geometry import Pose
from swpd import seampath
from swpd.sim import render, scene as scenes, seam_truth
from swpd.stereo import calibration, seam_measure
from swpd.torch import SeamFrame, angle_between_deg, rotation_angle_deg, torch_rotation
from swpd.vision import swp

EXAMPLE = Path(__file__).resolve().parents[2] / "config" / "calibration.example.yaml"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def calib():
    return calibration.load(EXAMPLE)


def measured(calib, sc, seed=0):
    pose = sc.default_capture_pose(calib)
    r = render.render_pair(sc, calib, pose, seed=seed)
    dl, dr = swp.detect_pair(r.left, r.right, VisionSettings(), calib)
    assert dl.ok and dr.ok
    return pose, r, seam_measure.measure_seam(calib, r.left, r.right, dl, dr, joint=sc.workpiece.joint)


@pytest.fixture(scope="module")
def tilted(calib):
    sc = scenes.load_scene("line-steel")
    p = sc.pose_base
    sc = dataclasses.replace(sc, pose_base=Pose(p.x, p.y, p.z, 20.0, 0.0, p.rz))
    return sc, *measured(calib, sc, seed=1)


def test_tilted_plates_frame_and_points(calib, tilted):
    sc, pose, r, m = tilted
    assert m.ok, m.reason
    truth = seam_truth.seam_truth(sc, calib, pose)
    assert angle_between_deg(m.travel, truth.travel_cam) < 1.5
    assert angle_between_deg(m.normal, truth.normal_cam) < 1.0
    d = seam_truth.distance_to_line(m.points_mm, truth.points_cam)
    inner = (np.linalg.norm(m.points_mm - truth.points_cam[0], axis=1) > 10) & (
        np.linalg.norm(m.points_mm - truth.points_cam[-1], axis=1) > 10)
    assert np.median(d[inner]) < 0.5
    # this rig's baseline runs along the seam: the epipolar crossings are shallow and the
    # points are marked (their position is the plates' surface's)
    assert np.median(m.crossing_deg) < 8
    assert m.poorly_determined.mean() > 0.5


def test_tilted_plates_torch_pose_in_the_base_frame(calib, tilted):
    sc, pose, r, m = tilted
    settings = SeamSettings(spacing_mm=10.0, work_angle_deg=0.0, travel_angle_deg=10.0)
    T_bc = pose.matrix() @ calib.tool_from_camera
    path = seampath.build(m, settings, T_bc)
    assert path.frame_name == "base"
    assert np.linalg.norm(path.swp.origin - np.asarray(r.truth["swp_base_mm"])) < 1.5
    truth = seam_truth.seam_truth(sc, calib, pose)
    R = T_bc[:3, :3]
    true_frame = SeamFrame.build(np.zeros(3), R @ truth.travel_cam, R @ truth.normal_cam)
    want = torch_rotation(true_frame, 0.0, 10.0)
    assert rotation_angle_deg(path.torch.rotation, want) < 2.0
    gaps = np.linalg.norm(np.diff([p.frame.origin for p in path.points], axis=0), axis=1)
    assert np.allclose(gaps[:-1], 10.0, atol=0.05)
    js = path.to_json()
    assert js["count"] == len(path.points) and js["poorly_determined"] > 0
    assert len(js["swp"]["torch"]) == 6


def test_too_many_points_refused(calib, tilted):
    _, pose, _, m = tilted
    with pytest.raises(seampath.SeamPathError, match="spacing_mm"):
        seampath.build(m, SeamSettings(spacing_mm=0.5, max_points=50))


def test_curved_plate_frame_from_the_end_edge_and_the_swp_only(calib):
    """A cylinder's plates are not one plane along the seam: the frame at the SWP comes from the
    plates' square-cut end edge (swpd.stereo.seam_edge), the points are the SWP alone."""
    sc = scenes.load_scene("spatial-arc-aluminium")
    pose, r, m = measured(calib, sc, seed=2)
    assert m.ok, m.reason
    assert m.frame_from == "end edge"
    truth = seam_truth.seam_truth(sc, calib, pose)
    assert angle_between_deg(m.travel, truth.travel_cam) < 2.0
    assert angle_between_deg(m.normal, truth.normal_cam) < 2.0
    assert len(m.points_mm) == 1
    assert np.linalg.norm(m.points_mm[0] - truth.points_cam[0]) < 1.0
    path = seampath.build(m, SeamSettings())
    assert len(path.points) == 1


def test_v_groove_frame_from_the_top_plates_and_points_on_the_groove_centre(calib):
    """A V-groove told as such (vision.joint): the top plates' plane, the points on the groove's
    centre line on the top plane (where the scene's truth and the detector's SWP are)."""
    sc = scenes.load_scene("v-groove-steel")
    pose, r, m = measured(calib, sc, seed=2)
    assert m.ok, m.reason
    truth = seam_truth.seam_truth(sc, calib, pose)
    assert angle_between_deg(m.travel, truth.travel_cam) < 1.5
    assert angle_between_deg(m.normal, truth.normal_cam) < 1.0
    d = seam_truth.distance_to_line(m.points_mm, truth.points_cam)
    inner = (np.linalg.norm(m.points_mm - truth.points_cam[0], axis=1) > 10) & (
        np.linalg.norm(m.points_mm - truth.points_cam[-1], axis=1) > 10)
    assert np.median(d[inner]) < 0.5


def test_v_groove_not_told_is_refused_not_answered(calib):
    """Without the joint the V-groove's plates are held to a butt joint's flatness: refused."""
    sc = scenes.load_scene("v-groove-steel")
    pose = sc.default_capture_pose(calib)
    r = render.render_pair(sc, calib, pose, seed=2)
    dl, dr = swp.detect_pair(r.left, r.right, VisionSettings(), calib)
    m = seam_measure.measure_seam(calib, r.left, r.right, dl, dr)
    assert not m.ok and "not flat" in m.reason
    # nor from the end edge: its end is 2 deg off square to the seam (7 deg off in the frame)
    assert "not square" in m.reason
