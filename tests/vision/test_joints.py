"""Lap and tee joints (paper Figure 2) against the renderer's truth: never a confident wrong answer.

The detector's band model finds the centre of the whole dark band; in a lap joint that is the
crevice *plus* the upper plate's face, ~0.5-1 px off the crevice's centre, which is the
renderer's (and the welder's) seam line: read as a butt joint lap views are refused. As a lap
(vision.joint lap, or auto mode when the images show the step) the crevice | face | plate
profile locates the crevice; a tee's web face is wide, the band's edges are the crevice's own:
as a tee the SWP is located. A hint that does not match the workpiece is refused.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import detect_pair, detect_swp

render = pytest.importorskip("swpd.sim.render")
from swpd.sim import scene as sc  # noqa: E402
from swpd.stereo import calibration  # noqa: E402

CALIB = calibration.load(Path(__file__).resolve().parents[2] / "config" / "calibration.example.yaml")
S = VisionSettings()


@pytest.fixture(scope="module")
def lap_pair():
    scene = sc.load_scene("lap-steel")
    return render.render_pair(scene, CALIB, sc.default_capture_pose(scene, CALIB), seed=0)


def test_lap_in_auto_mode_is_refused_or_right(lap_pair):
    for side, img in (("left", lap_pair.left), ("right", lap_pair.right)):
        det = detect_swp(img, S)
        if det.ok:
            assert np.linalg.norm(np.subtract(det.swp_px, lap_pair.truth["swp_px"][side])) < 1.0, side
        else:
            assert det.reason


def test_lap_step_between_the_plate_edges_is_refused_as_a_butt_joint(lap_pair):
    # from the default pose the right camera sees the upper plate's top edge ~1.7 px along the
    # seam from the lower plate's: read as a butt joint (vision.joint butt) the symmetric band
    # result there was 0.97 px off, and it is refused
    det = detect_swp(lap_pair.right, replace(S, joint="butt"))
    assert not det.ok
    assert "step" in det.reason


def test_auto_mode_finds_a_lap_by_its_step(lap_pair):
    det = detect_swp(lap_pair.right, S)
    assert det.ok, det.reason
    assert det.joint == "lap" and "lap joint" in det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, lap_pair.truth["swp_px"]["right"])) < 0.3


def test_lap_hint_locates_the_crevice_not_the_band(lap_pair):
    # vision.joint lap: the crevice | face | upper plate profile gives the crevice's centre line,
    # which meets the lower plate's top edge at the SWP; the symmetric band's centre is ~0.5 px
    # towards the face, and the 3D point from the pair is within half a millimetre of the truth
    from swpd.stereo import triangulate
    from swpd.vision import detect_pair

    dl, dr = detect_pair(lap_pair.left, lap_pair.right, replace(S, joint="lap"), CALIB)
    for side, det in (("left", dl), ("right", dr)):
        assert det.ok, (side, det.reason)
        assert np.linalg.norm(np.subtract(det.swp_px, lap_pair.truth["swp_px"][side])) < 0.3, side
    tri = triangulate.triangulate(CALIB, dl.swp_px, dr.swp_px)
    assert np.linalg.norm(tri.point_mm - np.asarray(lap_pair.truth["swp_camera_mm"])) < 0.5


@pytest.mark.parametrize("scene_name", ["line-steel", "v-groove-steel"])
@pytest.mark.parametrize("joint", ["lap", "tee"])
def test_a_lap_or_tee_hint_on_another_joint_is_refused(scene_name, joint):
    # a wrong vision.joint (the job changed, the config did not) must not move the torch: the
    # lap model needs a step between the plates' edges, the tee model a wide web face
    scene = sc.load_scene(scene_name)
    r = render.render_pair(scene, CALIB, sc.default_capture_pose(scene, CALIB), seed=2)
    for side, img in (("left", r.left), ("right", r.right)):
        det = detect_swp(img, replace(S, joint=joint))
        assert not det.ok, (side, det.swp_px, r.truth["swp_px"][side])
        assert det.reason


def test_tee_hint_on_a_lap_and_lap_hint_on_a_tee_are_refused(lap_pair, tee_pair):
    for pair, joint in ((lap_pair, "tee"), (tee_pair, "lap")):
        for img in (pair.left, pair.right):
            det = detect_swp(img, replace(S, joint=joint))
            assert not det.ok and det.reason, joint


@pytest.fixture(scope="module")
def tee_pair():
    scene = sc.load_scene("tee-steel")
    return render.render_pair(scene, CALIB, sc.default_capture_pose(scene, CALIB), seed=0)


def test_tee_hint_locates_the_crevice_on_the_flange_edge(tee_pair):
    # vision.joint tee: the thin crevice beside the (darker) web face is found at full
    # resolution, and the SWP is where its centre line meets the flange's top edge
    from swpd.vision import detect_pair

    dl, dr = detect_pair(tee_pair.left, tee_pair.right, replace(S, joint="tee"), CALIB)
    for side, det in (("left", dl), ("right", dr)):
        assert det.ok, (side, det.reason)
        assert np.linalg.norm(np.subtract(det.swp_px, tee_pair.truth["swp_px"][side])) < 0.3, side


def test_tee_without_the_hint_is_right_or_refused(tee_pair):
    # auto mode: the right view's first (half-resolution) pass takes the web's face for the seam
    # and finds no boundary; whatever comes out is either right or refused with a reason
    for side, img in (("left", tee_pair.left), ("right", tee_pair.right)):
        det = detect_swp(img, S)
        if det.ok:
            assert np.linalg.norm(np.subtract(det.swp_px, tee_pair.truth["swp_px"][side])) < 1.0, side
        else:
            assert det.reason


def test_thin_line_pass_finds_the_tee_crevice_the_first_pass_misses(tee_pair):
    from swpd.vision import swp as vswp

    seam, _ = vswp._find_thin_seam(tee_pair.right, S)
    assert seam is not None
    t = np.asarray(tee_pair.truth["swp_px"]["right"])
    e = np.asarray(tee_pair.truth["ewp_px"]["right"])
    # the found line runs along the crevice: both true ends lie on it (within 2 px)
    for p in (t, e):
        s_, t_ = seam.curve.to_frame(p[None])
        assert abs(float(t_[0] - seam.curve.t_at(s_)[0])) < 2.0


def test_butt_hint_keeps_butt_results():
    scene = sc.load_scene("line-steel")
    r = render.render_pair(scene, CALIB, sc.default_capture_pose(scene, CALIB), seed=1)
    det = detect_swp(r.left, replace(S, joint="butt"))
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, r.truth["swp_px"]["left"])) < 0.4


def test_max_seam_width_setting_is_used():
    # a 1 px limit: the ridge map cannot hold a 2 mm gap's band any more -> no result, a reason
    scene = sc.load_scene("v-groove-steel")
    r = render.render_pair(scene, CALIB, sc.default_capture_pose(scene, CALIB), seed=1)
    det = detect_swp(r.left, replace(S, max_seam_width_px=1.0))
    assert not det.ok or np.linalg.norm(np.subtract(det.swp_px, r.truth["swp_px"]["left"])) < 1.0
    if not det.ok:
        assert det.reason


def test_step_at_the_other_end_tells_a_lap_where_the_swp_step_does_not_show():
    # a jittered view (bench case 3): at the SWP the left image shows no step from its angle
    # and its band centre is ~0.5 px off the crevice; the seam's other end (EWP) shows the step:
    # as a butt joint it is refused, in auto mode it is analysed as the lap it is
    from swpd.geometry import Pose

    scene = sc.load_scene("lap-steel")
    pose = Pose(1015.0584885988807, -114.03678750067547, 317.6633653372552, -173.58959857867424,
                -19.174242325423158, 92.13248665818425)
    r = render.render_pair(scene, CALIB, pose, seed=3, knobs={"noise_sigma": 3.0, "blur_sigma": 0.867106841747944})
    det = detect_swp(r.left, replace(S, joint="butt"))
    assert not det.ok
    assert "other end" in det.reason
    det = detect_swp(r.left, S)
    assert det.ok and det.joint == "lap", det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, r.truth["swp_px"]["left"])) < 0.4


def test_pair_vetoes_the_other_image_of_a_stepped_seam(monkeypatch):
    from swpd.vision import swp as vswp

    good = vswp.ImageDetection(swp_px=(100.0, 100.0), ok=True, confidence=0.9, factors={"fit": 1.0, "band": 1.0})
    stepped = vswp.ImageDetection(swp_px=(90.0, 100.0), ok=False, confidence=0.05, reason="the plate edges step",
                                  factors={"fit": 1.0, "band": 0.05})
    noisy = vswp.ImageDetection(swp_px=(90.0, 100.0), ok=False, confidence=0.01, reason="saturated",
                                factors={"saturation": 0.1, "band": 0.05})
    for other, vetoed in ((stepped, True), (noisy, False)):
        queue = [vswp.Analysis(vswp.ImageDetection(**vars(good))), vswp.Analysis(vswp.ImageDetection(**vars(other)))]
        monkeypatch.setattr(vswp, "analyse", lambda img, settings, ref=None: queue.pop(0))
        dl, dr = vswp.detect_pair(None, None, S)
        assert dl.ok is not vetoed
        if vetoed:
            assert "right image" in dl.reason


def test_lap_default_pair_in_auto_mode_is_found_as_a_lap(lap_pair):
    from swpd.vision import detect_pair

    dl, dr = detect_pair(lap_pair.left, lap_pair.right, S, CALIB)
    for side, det in (("left", dl), ("right", dr)):
        assert det.ok and det.joint == "lap", (side, det.reason)
        assert np.linalg.norm(np.subtract(det.swp_px, lap_pair.truth["swp_px"][side])) < 0.3


def test_pair_analyses_both_images_as_the_joint_one_of_them_shows(monkeypatch):
    # auto mode: the left image found as a lap, the right as a butt joint (its view hides the
    # step): the right one is analysed again as a lap
    from swpd.vision import swp as vswp

    calls = []
    real = vswp.analyse

    def fake(img, settings, ref=None, line_maps=None):
        calls.append(settings.joint)
        if settings.joint == "lap":
            return vswp.Analysis(vswp.ImageDetection(swp_px=(1.0, 2.0), ok=True, confidence=0.9, joint="lap"))
        if img == "left":
            return vswp.Analysis(vswp.ImageDetection(swp_px=(1.0, 2.0), ok=True, confidence=0.9, joint="lap"))
        return vswp.Analysis(vswp.ImageDetection(swp_px=(5.0, 2.0), ok=True, confidence=0.9))

    monkeypatch.setattr(vswp, "analyse", fake)
    dl, dr = vswp.detect_pair("left", "right", S)
    assert calls == ["auto", "auto", "lap"]
    assert dr.joint == "lap" and dr.swp_px == (1.0, 2.0)
    assert real is not fake


def test_pair_veto_leaves_butt_pairs_alone():
    from swpd.vision import detect_pair

    scene = sc.load_scene("s-curve-steel")
    r = render.render_pair(scene, CALIB, sc.default_capture_pose(scene, CALIB), seed=3)
    dl, dr = detect_pair(r.left, r.right, S, CALIB)
    for side, det in (("left", dl), ("right", dr)):
        assert det.ok, (side, det.reason)
        assert np.linalg.norm(np.subtract(det.swp_px, r.truth["swp_px"][side])) < 0.4


def test_tee_flange_side_is_the_crisp_top_edge_not_the_webs_end():
    # a guide-bench view (workpiece moved 20 mm, turned 4 deg) in which the web's side was once
    # taken for the flange's: the SWP landed 3 px along the seam with confidence 0.88
    from swpd.geometry import Pose
    from swpd.assembly import capture_pose_of

    scene0 = sc.load_scene("tee-steel")
    p = scene0.pose_base
    rng = np.random.default_rng(1)
    for _ in range(19):  # the bench's 19th workpiece jitter (bench/bench_guide.py, seed 1)
        d = rng.uniform(-25.0, 25.0, 2)
        yaw = rng.uniform(-8.0, 8.0)
    scene = replace(scene0, pose_base=Pose(p.x + d[0], p.y + d[1], p.z, p.rx, p.ry, p.rz + yaw))
    r = render.render_pair(scene, CALIB, capture_pose_of(scene0, CALIB), seed=20)
    det = detect_swp(r.right, S)
    assert det.ok and det.joint == "tee", det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, r.truth["swp_px"]["right"])) < 0.5


def _view(name, distance, tilt, roll, seed):
    """A bench_stereo case: the scene seen from another distance, tilt and roll."""
    scene = sc.load_scene(name)
    view = replace(scene.view, distance_mm=distance, tilt_deg=scene.view.tilt_deg + tilt, roll_deg=scene.view.roll_deg + roll)
    return render.render_pair(scene, CALIB, sc.default_capture_pose(scene, CALIB, view), seed=seed)


def test_seam_leaving_the_image_has_no_ewp_and_does_not_look_like_a_lap():
    # 585 mm away the S-curve's far end lies 3 px outside the left image: the "boundary" there is
    # partly the frame's edge. It gave an EWP at x = -0.45 whose 8.5 px jog refused the clean SWP
    # as a butt joint (auto mode then analysed the butt seam as a lap, 0.54 px off).
    r = _view("s-curve-steel", 585.131, 3.632, 0.415, seed=5)
    assert r.truth["ewp_px"]["left"][0] < 0  # the premise: the EWP is outside the image
    det = detect_swp(r.left, S)
    assert det.ok and det.joint == "", det.reason
    assert det.ewp_px is None
    assert np.linalg.norm(np.subtract(det.swp_px, r.truth["swp_px"]["left"])) < 0.3


def test_occluded_butt_view_is_not_passed_off_as_a_lap():
    # Refused as a butt joint for its fit and occlusion as well as its band: auto mode must not
    # try it as a lap (which passed it at confidence 0.70, 7 px off the true SWP).
    r = _view("occluded-s-curve-steel", 721.481, -4.664, 2.297, seed=4)
    det = detect_swp(r.left, S)
    if det.ok:
        assert np.linalg.norm(np.subtract(det.swp_px, r.truth["swp_px"]["left"])) < 1.0
    else:
        assert det.joint == "" and det.reason


def _moved(scene_name, run, seed, frame):
    """Guide bench SCENE --vary workpiece, run ``run`` (jitter seed 1): the workpiece moved on
    the table, seen from the default capture pose; ``seed`` / ``frame`` of the render."""
    rng = np.random.default_rng(1)
    for _ in range(run):
        d, yaw = rng.uniform(-25, 25, 2), rng.uniform(-8, 8)
    scene = sc.load_scene(scene_name)
    p = scene.pose_base
    moved = replace(scene, pose_base=type(p)(p.x + d[0], p.y + d[1], p.z, p.rx, p.ry, p.rz + yaw))
    return render.render_pair(moved, CALIB, sc.default_capture_pose(scene, CALIB), seed=seed, frame=frame)


def _tee_moved(frame):
    """Guide bench tee-steel --vary workpiece, run 12: the tee moved on the table."""
    return _moved("tee-steel", 12, 0, frame)


@pytest.mark.parametrize("frame", [0, 15])
def test_tee_whose_flange_side_is_unclear_is_not_guided_off_the_seam(frame):
    # Both top edges beside the crevice crisp: the fits took the web's end edge for the flange's
    # in the right image, the SWP 0.36-0.39 px along the seam, 1.6-1.8 mm off in 3D (the guide
    # run moved 2.57 mm off at confidence 0.77). Now the brighter side (the flange) is taken,
    # doubtful by how far the two sides' lines meet the crevice apart: refused, or right.
    from swpd.stereo import triangulate

    r = _tee_moved(frame)
    dl, dr = detect_pair(r.left, r.right, S, CALIB)
    if dl.ok and dr.ok:
        tri = triangulate.triangulate(CALIB, dl.swp_px, dr.swp_px)
        assert np.linalg.norm(tri.point_mm - np.asarray(r.truth["swp_camera_mm"])) < 1.1
    else:
        assert (dl.reason or dr.reason)


def test_tee_second_pass_does_not_replace_a_located_swp_with_another_line():
    # vision.joint tee, the right view of the run above: the thin-line pass locates the SWP but
    # doubts it; the other pass's line (the web's top edge) ended 100 px away and was taken at
    # confidence 0.68. A second pass may only confirm the same SWP.
    r = _tee_moved(0)
    det = detect_swp(r.right, replace(S, joint="tee"))
    if det.ok:
        assert np.linalg.norm(np.subtract(det.swp_px, r.truth["swp_px"]["right"])) < 1.0


def test_lap_swp_on_the_lower_plates_edge_alone_is_not_biased_in_depth():
    # Guide bench lap-steel --vary workpiece, run 5 (the lap moved -8.5 / +14.4 mm, yaw -3.1
    # deg): the SWP rests on the lower plate's top edge alone, extrapolated to the crevice. Fitted
    # over 12 px beside the crevice its slope put the right image's SWP 0.26 px short along the
    # seam, the left's 0.15 px beyond: 1.30 mm off in depth (0.77-1.30 mm over 24 noise frames,
    # confidence ~0.72). Fitted over 24 px: 0.65 mm here (0.5-0.7 mm over the 24 frames).
    from swpd.stereo import triangulate

    r = _moved("lap-steel", 5, 1, 0)
    dl, dr = detect_pair(r.left, r.right, S, CALIB)
    assert dl.ok and dr.ok, (dl.reason, dr.reason)
    tri = triangulate.triangulate(CALIB, dl.swp_px, dr.swp_px)
    assert np.linalg.norm(tri.point_mm - np.asarray(r.truth["swp_camera_mm"])) < 0.8
