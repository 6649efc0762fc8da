"""bench/end_refusals.py: the truth's SWP placed against the end of the followed seam line, and
the cause classes its docstring names; dev seeds only."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def tool(load_bench_script):
    return load_bench_script("end_refusals")


def test_offset_in_the_lines_frame(tool):
    # a line heading up-left at 30 deg; the truth 10 px beyond its end and 2 px to its left (+normal)
    u = np.array([-np.cos(np.radians(30)), -np.sin(np.radians(30))])
    nrm = np.array([-u[1], u[0]])
    end = np.array([200.0, 150.0])
    off = tool.end_offset(end + 10 * u + 2 * nrm, end, 3 * u)  # the direction need not be a unit vector
    assert off.along == pytest.approx(10.0)
    assert off.across == pytest.approx(2.0)


@pytest.mark.parametrize(("along", "across", "cause"), [
    (0.5, 0.3, "at the end"), (-5.9, 3.9, "at the end"), (6.1, 0.0, "stops short"),
    (-6.1, 0.0, "runs past the end"), (0.0, 4.1, "another line"), (-300.0, -50.0, "another line")])
def test_causes(tool, along, across, cause):
    assert tool.cause_of(tool.EndOffset(along, across)) == cause


def test_another_direction(tool):
    # a line through the true SWP, crossing the true seam (SWP -> EWP along +x) at 30 deg
    u = np.array([np.cos(np.radians(30)), np.sin(np.radians(30))])
    off = tool.end_offset([100.0, 50.0], np.array([100.0, 50.0]) + 40 * u, u, truth_ewp_px=[-100.0, 50.0])
    assert off.angle_deg == pytest.approx(30.0)
    assert abs(off.across) < 1e-9 and off.along == pytest.approx(-40.0)
    assert tool.cause_of(off) == "another line"
    # the same seam seen end on from the other end: a line, not a direction
    end_on = tool.end_offset([0.0, 0.0], [-5.0, 0.0], [1.0, 0.0], truth_ewp_px=[-80.0, 0.0])
    assert end_on.angle_deg == pytest.approx(0.0)


def test_no_line(tool):
    assert tool.cause_of(None) == "no line"


def test_test_range_refused(tool, capsys):
    from swpd.sim import random_scene

    with pytest.raises(SystemExit):
        tool.main(["--start", str(random_scene.TEST_SEEDS.start), "--count", "1"])
    assert "dev seeds only" in capsys.readouterr().err
