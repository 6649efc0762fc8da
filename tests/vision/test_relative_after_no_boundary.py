"""The relative seam search (:mod:`swpd.vision.relative_seam`) is the last line tried where the main
search's best line has no workpiece boundary at its end (:func:`swpd.vision.seam_retry.reaches_an_end`):
beside plates darker than the table, a slot or the plates' outline outscores the seam, whose ridge is
below the main search's threshold."""

from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.sim import random_scene
from swpd.stereo import calibration
from swpd.vision import detect_swp
from swpd.vision import seam_retry

ROOT = Path(__file__).resolve().parents[2]
#: random cells (dev seeds) whose left view's best line was another line with no boundary at its
#: end (a slot, the plates' outline), between dark plates on a bright table: the relative search's
#: line is the seam and its SWP is located 0.5 px (1086) and 0.9 px (1248) off
DARK_PLATES_SLOT_SEEDS = (1086, 1248)


def _analysis(points, swp_px=(10.0, 10.0)):
    seam = SimpleNamespace(points=np.asarray(points, float))
    return SimpleNamespace(seam=seam, detection=SimpleNamespace(swp_px=swp_px))


def test_another_line_whose_end_is_located_replaces_the_best_line():
    first = _analysis([[0, 0], [100, 0]], swp_px=None)
    assert seam_retry.reaches_an_end(first, _analysis([[0, 50], [100, 50]]))


def test_the_same_line_or_no_located_end_changes_nothing():
    first = _analysis([[0, 0], [100, 0]], swp_px=None)
    assert not seam_retry.reaches_an_end(first, _analysis([[1, 1], [101, 1]]))          # the same line
    assert not seam_retry.reaches_an_end(first, _analysis([[0, 50], [100, 50]], None))  # no end located there
    assert not seam_retry.reaches_an_end(first, None)                                   # no relative line


@pytest.mark.slow
@pytest.mark.parametrize("seed", DARK_PLATES_SLOT_SEEDS)
def test_dark_plates_slot_view_follows_the_seam(seed):
    cell = random_scene.draw(seed, calibration.load(ROOT / "config" / "calibration.example.yaml"))
    r = random_scene.render_cell(cell)
    assert r.truth["qualified"] and cell.tags["polarity"] == "dark-on-bright"
    settings = VisionSettings()
    if cell.tags["joint"] in ("lap", "tee"):
        settings = replace(settings, joint=cell.tags["joint"])
    det = detect_swp(r.left, settings)
    assert det.swp_px is not None, det.reason  # (before: no boundary at the end of a slot's line)
    assert np.hypot(*np.subtract(det.swp_px, r.truth["swp_px"]["left"])) < 1.5
    # still refused: such a plate's end face is not told from its top edge (relative_seam.DARK_PLATE_END)
    assert not det.ok and "dark_plate_end" in det.factors
