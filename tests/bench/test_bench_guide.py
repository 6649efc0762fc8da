"""`python -m bench guide`: the paper's guiding experiment through the daemon's PLC GUIDE path.

Two short runs (fast robot speeds so the test stays quick); the full 25-run sets are in
bench/README.md. The error is measured against the scene's true SWP, not the daemon's.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

FAST_CONFIG = """
motion:
  fast_speed_mm_s: 800.0
  slow_speed_mm_s: 200.0
  max_speed_mm_s: 1000.0
calibration:
  path: {calib}
"""


@pytest.mark.slow
@pytest.mark.parametrize("vary", ["pose", "workpiece"])
def test_bench_guide_json_reports_errors_against_the_true_swp(tmp_path, repo_root, vary):
    cfg = tmp_path / "fast.yaml"
    cfg.write_text(FAST_CONFIG.format(calib=repo_root / "config" / "calibration.example.yaml"))
    r = subprocess.run(
        [sys.executable, "-m", "bench", "guide", "--scene", "line-steel", "--repeats", "2",
         "--vary", vary, "--json", "--config", str(cfg)],
        capture_output=True, text=True, timeout=240, cwd=repo_root,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads(r.stdout.strip().splitlines()[-1])
    assert result["vary"] == vary and len(result["runs"]) == 2
    for run in result["runs"]:
        assert run["moved"], run["reason"]
        assert len(run["error_mm"]) == 3 and run["total_mm"] < 1.1
        assert run["total_mm"] == pytest.approx(sum(v * v for v in run["error_mm"]) ** 0.5, abs=1e-3)
    s = result["summary"]
    assert s["moved"] == 2 and s["refused"] == 0 and s["over_bound"] == 0
    assert s["max_total_mm"] < 1.1


@pytest.mark.slow
def test_bench_guide_orient_prints_the_orientation_error_on_a_tilted_part(tmp_path, repo_root):
    """--orient --tilt 20: GUIDE ends in the seam frame; the bench's orientation error is taken
    against the scene's true seam frame; the reply's torch pose is where the robot ended."""
    cfg = tmp_path / "fast.yaml"
    cfg.write_text(FAST_CONFIG.format(calib=repo_root / "config" / "calibration.example.yaml"))
    r = subprocess.run(
        [sys.executable, "-m", "bench", "guide", "--scene", "line-steel", "--repeats", "1", "--orient",
         "--tilt", "20", "--travel-angle", "10", "--json", "--config", str(cfg)],
        capture_output=True, text=True, timeout=240, cwd=repo_root,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads(r.stdout.strip().splitlines()[-1])
    run = result["runs"][0]
    assert result["orient"] and result["tilt"] == 20 and run["moved"], run["reason"]
    assert run["total_mm"] < 1.1 and run["axis_deg"] < 2.0 and run["rotation_deg"] < 2.0
    assert result["summary"]["median_axis_deg"] == pytest.approx(run["axis_deg"], abs=1e-3)
    fields = dict(w.split("=", 1) for w in run["reply"].split()[2:])
    assert len(fields["torch"].split(",")) == 6 and len(fields["travel"].split(",")) == 3
    from swpd.geometry import rpy_to_matrix
    from swpd.torch import rotation_angle_deg

    target = rpy_to_matrix(*(float(v) for v in fields["torch"].split(",")[3:]))
    reached = rpy_to_matrix(*(float(v) for v in fields["rxyz"].split(",")))
    assert rotation_angle_deg(target, reached) < 0.1        # the reply's target is where it ended


def test_bench_guide_rejects_bad_repeats(repo_root):
    r = subprocess.run([sys.executable, "-m", "bench", "guide", "--repeats", "0"],
                       capture_output=True, text=True, timeout=60, cwd=repo_root)
    assert r.returncode == 2 and "--repeats" in r.stderr


@pytest.mark.slow
def test_guide_recaptures_past_a_reflection_and_lands_on_the_true_swp(tmp_path, repo_root):
    """glare-spatial-arc-aluminium: a highlight washes out the SWP from the capture pose
    (the paper's Figure 14 failure). GUIDE must not move on the first capture, find other
    poses itself, and land within the paper's bound of the true SWP."""
    cfg = tmp_path / "fast.yaml"
    cfg.write_text(FAST_CONFIG.format(calib=repo_root / "config" / "calibration.example.yaml"))
    r = subprocess.run(
        [sys.executable, "-m", "bench", "guide", "--scene", "glare-spatial-arc-aluminium",
         "--repeats", "1", "--vary", "pose", "--json", "--config", str(cfg)],
        capture_output=True, text=True, timeout=300, cwd=repo_root,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    run = json.loads(r.stdout.strip().splitlines()[-1])["runs"][0]
    assert run["moved"], run["reason"]
    assert run["recaptures"] >= 2          # the first capture failed; a second pose confirmed
    assert run["total_mm"] < 1.1
