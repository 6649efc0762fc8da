"""``swpd detect --seam``: the seam output in the base frame for a rendered pair, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from swpd.cli import main
from swpd.sim import render, scene as scenes
from swpd.stereo import calibration

ROOT = Path(__file__).resolve().parents[2]
CALIB = ROOT / "config" / "calibration.example.yaml"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    d = tmp_path_factory.mktemp("seam_cli")
    calib = calibration.load(CALIB)
    sc = scenes.load_scene("line-steel")
    pose = sc.default_capture_pose(calib)
    r = render.render_pair(sc, calib, pose, seed=2)
    cv2.imwrite(str(d / "left.png"), r.left)
    cv2.imwrite(str(d / "right.png"), r.right)
    return d, pose, r.truth, sc


@pytest.mark.slow
def test_seam_in_the_base_frame(rendered, capsys):
    d, pose, truth, sc = rendered
    code = main(["detect", str(d / "left.png"), str(d / "right.png"), "--calib", str(CALIB),
                 "--pose", ",".join(map(str, pose.as_list())), "--seam", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    seam = json.loads(out)["seam"]
    assert seam["frame"] == "base" and "Rz(rz) Ry(ry) Rx(rx)" in seam["convention"]
    assert np.linalg.norm(np.subtract(seam["swp"]["xyz_mm"], truth["swp_base_mm"])) < 1.0
    # the seam runs along the workpiece's -x (rotated by rz 20 deg), the plates face +Z
    rz = np.radians(sc.pose_base.rz)
    want = -np.array([np.cos(rz), np.sin(rz), 0.0])
    assert np.degrees(np.arccos(np.dot(seam["swp"]["travel"], want))) < 1.5
    assert np.degrees(np.arccos(seam["swp"]["normal"][2])) < 1.0
    pts = np.array([p["pose"][:3] for p in seam["points"]])
    assert seam["count"] == len(pts) and np.allclose(np.linalg.norm(np.diff(pts, axis=0), axis=1)[:-1], 5.0, atol=0.05)
    assert all(isinstance(p["poor"], bool) for p in seam["points"])


def test_seam_needs_the_pair_and_calibration(rendered, capsys):
    d, *_ = rendered
    code = main(["detect", str(d / "left.png"), "--seam"])
    _, err = capsys.readouterr()
    assert code == 2 and "--seam needs" in err


@pytest.mark.slow
def test_a_v_groove_is_measured_only_when_the_config_names_the_joint(tmp_path, capsys):
    calib = calibration.load(CALIB)
    sc = scenes.load_scene("v-groove-steel")
    pose = sc.default_capture_pose(calib)
    r = render.render_pair(sc, calib, pose, seed=2)
    cv2.imwrite(str(tmp_path / "left.png"), r.left)
    cv2.imwrite(str(tmp_path / "right.png"), r.right)
    (tmp_path / "groove.yaml").write_text(f"calibration:\n  path: {CALIB}\nvision:\n  joint: v-groove\n")
    args = ["detect", str(tmp_path / "left.png"), str(tmp_path / "right.png"), "--calib", str(CALIB),
            "--pose", ",".join(map(str, pose.as_list())), "--seam", "--json"]
    code = main(args)
    out, _ = capsys.readouterr()
    refused = json.loads(out)
    assert code == 3 and refused["seam"] is None and "not flat" in refused["error"]
    code = main(args + ["--config", str(tmp_path / "groove.yaml")])
    out, err = capsys.readouterr()
    assert code == 0, err
    seam = json.loads(out)["seam"]
    assert np.linalg.norm(np.subtract(seam["swp"]["xyz_mm"], r.truth["swp_base_mm"])) < 1.0
    assert np.degrees(np.arccos(seam["swp"]["normal"][2])) < 1.0       # the table's plates face +Z
