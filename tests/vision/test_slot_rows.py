"""A row of fixture slots cut by the workpiece is not the seam (:mod:`swpd.vision.clutter`).

The slots end at the plates' edge (a dark line ending at a boundary, like a seam) and are
darker than the seam, on a brighter table: before, one of them was taken for the seam."""

import cv2
import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import clutter, swp as vswp
from vision_synth import butt_joint

# dark plates (x 160..420, y 177..404) on a bright table
GEOMETRY = dict(size=(768, 576), swp=(420.3, 290.6), length=260, plate_width=110, blur=0.0)


def slot_row_scene(pitch=64, slot_px=10, slot_level=60.0, first=130):
    img, truth = butt_joint(**GEOMETRY, plate_a=120.0, plate_b=110.0, gap=3.0, gap_level=40.0, table=200.0)
    plates, _ = butt_joint(**GEOMETRY, plate_a=255.0, plate_b=255.0, gap_level=255.0, table=0.0)
    table = plates < 128
    canvas = img.astype(np.float32)
    ys = np.arange(canvas.shape[0])[:, None]
    for i, x0 in enumerate(range(first, 768 - slot_px, pitch)):
        bar = np.zeros_like(table)
        bar[:, x0 : x0 + slot_px] = True
        bar &= (ys > 60 + 7 * i) & (ys < 520 - 5 * i)   # slots fade out before the frame's border
        canvas[bar & table] = slot_level
    canvas = cv2.GaussianBlur(canvas, (0, 0), 0.8) + np.random.default_rng(5).normal(0, 1.5, canvas.shape)
    return np.clip(np.round(canvas), 0, 255).astype(np.uint8), truth


def test_seam_found_among_a_row_of_slots_ending_at_the_plates():
    img, truth = slot_row_scene()
    det = vswp.detect_swp(img, VisionSettings())
    if det.ok:
        assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 0.5
    an = vswp.analyse(img, VisionSettings())
    assert an.seam is not None
    # the seam's line (horizontal, y = 290.6), not a slot's (vertical)
    assert np.ptp(an.seam.points[:, 1]) < 10 and np.ptp(an.seam.points[:, 0]) > 150


def _lines(offsets, theta=0.0, width=6.0):
    n = len(offsets)
    nrm = np.array([-np.sin(theta), np.cos(theta)])
    c = np.outer(offsets, nrm)
    return clutter.LineComponent(c[:, 0], c[:, 1], np.full(n, theta), np.full(n, width), np.ones(n, bool))


@pytest.mark.parametrize("offsets, periodic", [
    ([0, 60, 120, 180, 240], True),      # a row of five at one pitch
    ([0, 60, 128, 200, 280], True),      # perspective: the gaps grow across the view
    ([-110, 0, 110], False),             # a seam and the plates' two outer edges
    ([-110, 0, 110, 135, 160], False),   # ... and a ruler's two edges
    ([-110, 0, 110, 220], False),        # ... or a fourth line at the same spacing
    ([0, 60, 250, 270, 330], False),     # pairs, not a row
])
def test_a_periodic_row_of_parallel_lines(offsets, periodic):
    assert clutter.in_periodic_family(_lines(offsets), 0) is periodic


def test_a_converging_row_seen_in_perspective_is_periodic():
    # slots at one pitch on the table, converging towards a vanishing point; each piece's
    # centroid lies elsewhere along its slot (cut by the workpiece, faded in a corner)
    vanish = np.array([100.0, -2500.0])
    feet = np.array([[x, 400.0] for x in (0.0, 70.0, 140.0, 210.0, 280.0)])
    dirs = (feet - vanish) / np.linalg.norm(feet - vanish, axis=1)[:, None]
    along = np.array([0.0, -250.0, 120.0, -180.0, 60.0])
    c = feet + along[:, None] * dirs
    theta = np.arctan2(dirs[:, 1], dirs[:, 0])
    lines = clutter.LineComponent(c[:, 0], c[:, 1], theta, np.full(5, 6.0), np.ones(5, bool))
    assert clutter.in_periodic_family(lines, 0) and clutter.in_periodic_family(lines, 2)


def test_a_row_near_its_vanishing_point_fans_wide_and_is_periodic():
    # ~6 deg between neighbours (seed 1025's right view): the candidate's neighbours two pitches
    # away are 12 deg off its direction
    vanish = np.array([140.0, -260.0])
    feet = np.array([[x, 400.0] for x in (0.0, 70.0, 140.0, 210.0, 280.0)])
    dirs = (feet - vanish) / np.linalg.norm(feet - vanish, axis=1)[:, None]
    c = feet + np.array([0.0, -60.0, 40.0, -30.0, 20.0])[:, None] * dirs
    lines = clutter.LineComponent(c[:, 0], c[:, 1], np.arctan2(dirs[:, 1], dirs[:, 0]), np.full(5, 6.0),
                                  np.ones(5, bool))
    assert np.degrees(abs(np.arctan2(dirs[0, 1], dirs[0, 0]) - np.arctan2(dirs[2, 1], dirs[2, 0]))) > 8
    assert clutter.in_periodic_family(lines, 2)
