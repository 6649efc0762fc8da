"""bench/bench_random.py's scoring: found, confident wrong and refused are what its docstring
says, and the test seed range cannot be mixed with dev seeds."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def bench(load_bench_script):
    return load_bench_script("bench_random")


def pair(bench, qualified, ok_l, ok_r, err_l, err_r):
    return bench.PairResult(1, qualified, {"left": ok_l, "right": ok_r}, {"left": err_l, "right": err_r},
                            {"left": "", "right": ""}, None, {"joint": "butt", "marks": []})


def test_found_wrong_and_refused(bench):
    assert pair(bench, True, True, True, 0.1, 4.9).found
    assert not pair(bench, True, True, True, 0.1, 4.9).wrong
    wrong = pair(bench, True, True, True, 0.1, 5.1)
    assert wrong.wrong and not wrong.found
    half = pair(bench, True, True, False, 0.1, None)       # one image refused: the pair is not found
    assert not half.found and not half.wrong and not half.answered
    unq = pair(bench, False, True, True, 0.1, 0.2)
    assert unq.answered and not unq.found and not unq.wrong
    assert pair(bench, False, True, True, 0.1, 9.0).wrong


def test_seed_ranges_do_not_mix(bench, capsys):
    with pytest.raises(SystemExit):
        bench.main(["--seeds", "dev", "--start", "899990", "--count", "20"])
    assert "not all dev seeds" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench.main(["--seeds", "test", "--start", "1000", "--count", "2"])


def test_knob_labels_name_every_drawn_feature(bench):
    tags = {"sensor": "640x480", "joint": "tee", "end_x0": "tack", "end_xL": "none", "distance_mm": 700,
            "defocus": True, "clamps": 2, "wires": 0, "marks": ["rust"], "bright_web": True}
    labels = bench.knob_labels(tags)
    for want in ("sensor=640x480", "joint=tee", "end=tack", "end=none", "distance=667-800", "defocus",
                 "clamps>0", "marks=rust", "bright_web"):
        assert want in labels
    assert "wires>0" not in labels


def test_report_names_answers_far_off_in_3d_that_the_stereo_checks_pass(bench, capsys):
    far, near, stopped = (pair(bench, True, True, True, 0.5, 3.4) for _ in range(3))
    far.seed, far.err_mm = 1017, 6.7
    near.seed, near.err_mm = 1018, 0.5
    stopped.seed, stopped.err_mm, stopped.stereo_refusal = 1007, 5.1, "the two rays miss each other"
    bench.report([far, near, stopped], "dev")
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("answered more than"))
    assert line.endswith(": 1  (1017: 6.7 mm)")
