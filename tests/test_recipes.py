"""Part recipes: validated like the config (one line naming the file and the key), selected
by ``DETECT n`` / ``GUIDE n`` (tests/daemon/test_modbus_recipes.py drives them in the fake
cell: a part 20 mm off its nominal SWP refused before any move, the handoff modes)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from swpd import config
from swpd.recipes import RecipeError, load_book

ROOT = Path(__file__).resolve().parent.parent

GOOD = """number: 5
name: bracket left
joint: v-groove
capture_pose: [800.0, 0.0, 600.0, 180.0, 0.0, 0.0]
nominal_swp: [900.0, 150.0, -250.0]
tolerance_mm: 5.0
standoff_mm: 30.0
fast_speed_mm_s: 100.0
slow_speed_mm_s: 10.0
handoff:
  mode: both
  variables: {swp_p: 20, approach_p: 21, ewp_p: 22, result_kind: I, result_index: 3}
"""


def book(tmp_path, **files):
    for name, text in files.items():
        (tmp_path / f"{name}.yaml").write_text(text)
    return load_book(config.replace(config.Settings(), recipes__path=str(tmp_path)))


def test_the_repository_recipes_load_with_the_default_config():
    s = config.load(ROOT / "config" / "swpd.yaml")
    assert s.recipe_book.numbers[:3] == [0, 1, 2]
    assert s.recipe_book.get(2).handoff.mode == "write"
    assert s.recipe_book.get(0).handoff.mode == "move"     # recipe 0: the config, today's behaviour


def test_a_full_recipe_reads_back_every_key(tmp_path):
    r = book(tmp_path, bracket=GOOD).get(5)
    assert (r.name, r.joint, r.capture_pose, r.nominal_swp) == (
        "bracket left", "v-groove", (800.0, 0.0, 600.0, 180.0, 0.0, 0.0), (900.0, 150.0, -250.0))
    assert r.label == "5:bracket_left" and r.moves and r.writes_variables
    m = r.motion_settings(config.Settings().motion)
    assert (m.approach_standoff_mm, m.fast_speed_mm_s, m.slow_speed_mm_s) == (30.0, 100.0, 10.0)
    v = r.handoff.variables
    assert (v.swp_p, v.approach_p, v.ewp_p, v.result_kind, v.result_index) == (20, 21, 22, "I", 3)
    assert r.misplaced((903.0, 150.0, -246.0)) is None                      # 5.0 mm: in tolerance
    assert "5.1 mm" in r.misplaced((903.1, 150.0, -246.0))


@pytest.mark.parametrize(
    "text, key, expected",
    [
        (GOOD.replace("tolerance_mm: 5.0", "tolerance_mm: 0"), "tolerance_mm", "[0.1, 500]"),
        (GOOD.replace("joint: v-groove", "joint: fillet"), "joint", "'butt'"),
        (GOOD + "colour: red\n", "colour", "unknown key"),
        (GOOD.replace("[800.0, 0.0, 600.0, 180.0, 0.0, 0.0]", "[800.0, 0.0]"), "capture_pose", "'current'"),
        (GOOD.replace("[900.0, 150.0, -250.0]", "here"), "nominal_swp", "a list of 3 numbers"),
        (GOOD.replace("fast_speed_mm_s: 100.0", "fast_speed_mm_s: 400.0"), "fast_speed_mm_s", "max_speed_mm_s"),
        (GOOD.replace("slow_speed_mm_s: 10.0", "slow_speed_mm_s: 120.0"), "slow_speed_mm_s", "fast speed"),
        (GOOD.replace("mode: both", "mode: write"), "capture_pose", "'current'"),
        (GOOD.replace("ewp_p: 22", "ewp_p: 20"), "handoff.variables", "must differ"),
        (GOOD.replace("result_kind: I", "result_kind: D"), "handoff.variables.result_kind", "'B'"),
        (GOOD.replace("number: 5", "number: 1000"), "number", "[0, 999]"),
        (GOOD + "work_angle_deg: 70\n", "work_angle_deg", "[-60, 60]"),
        (GOOD + "travel_angle_deg: -50\n", "travel_angle_deg", "[-45, 45]"),
        (GOOD + "orient_torch: 1\n", "orient_torch", "true or false"),
        (GOOD.replace("result_index: 3}", "result_index: 3, seam_first_p: 15}"), "handoff.variables.seam_first_p",
         "P015-P034 overlap swp_p P020, approach_p P021, ewp_p P022"),
        (GOOD.replace("result_index: 3}", "result_index: 3, seam_first_p: 990}"),
         "handoff.variables.seam_max_points", "runs past P999"),
        (GOOD.replace("result_index: 3}", "result_index: 3, seam_first_p: 30, seam_max_points: 201}"),
         "handoff.variables.seam_max_points", "[2, 200]"),
        (GOOD.replace("result_index: 3}", "result_index: 3, seam_first_p: 30, seam_count_i: 3}"),
         "handoff.variables.seam_count_i", "I003 is the result variable"),
        (GOOD.replace("number: 5\n", ""), "number", "missing"),
        ("[1, 2]\n", "", "expected a mapping"),
        ("number: [5\n", "", "invalid YAML at line"),
    ],
)
def test_bad_recipes_give_one_line_naming_file_and_key(tmp_path, text, key, expected):
    with pytest.raises(RecipeError) as e:
        book(tmp_path, bad=text)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(tmp_path / "bad.yaml")) and key in msg and expected in msg, msg


def test_a_recipes_torch_angles_override_the_seam_section_and_only_those_it_names(tmp_path):
    seam = config.Settings().seam
    r = book(tmp_path, bracket=GOOD + "orient_torch: true\ntravel_angle_deg: -5.0\n").get(5)
    s = r.seam_settings(seam)
    assert (s.orient_torch, s.travel_angle_deg, s.work_angle_deg) == (True, -5.0, seam.work_angle_deg)
    assert s.spacing_mm == seam.spacing_mm and s.max_reorient_deg == seam.max_reorient_deg
    assert book(tmp_path).get(0).seam_settings(seam) == seam          # recipe 0: the seam: section
    assert not r.writes_seam


def test_a_seam_block_clear_of_the_other_variables_is_accepted(tmp_path):
    r = book(tmp_path, bracket=GOOD.replace("result_index: 3}", "result_index: 3, seam_first_p: 23, "
                                                               "seam_max_points: 50, seam_count_i: 4}")).get(5)
    assert r.writes_seam and r.handoff.variables.seam_p_range == range(23, 73)


def test_two_files_with_one_number_are_refused(tmp_path):
    with pytest.raises(RecipeError, match="already used by"):
        book(tmp_path, a=GOOD, b=GOOD.replace("bracket left", "other"))


def test_a_bad_recipe_stops_swpd_like_a_bad_config(tmp_path):
    (tmp_path / "recipes").mkdir()
    (tmp_path / "recipes" / "x.yaml").write_text(GOOD.replace("joint: v-groove", "joint: fillet"))
    cfg = tmp_path / "swpd.yaml"
    cfg.write_text("recipes:\n  path: recipes\n")
    with pytest.raises(config.ConfigError, match="x.yaml: joint"):
        config.load(cfg)
    import subprocess

    r = subprocess.run([sys.executable, "-m", "swpd.cli", "run", "--config", str(cfg)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "x.yaml: joint" in r.stderr and r.stderr.strip().count("\n") == 0
