"""The fallback seam search (:mod:`swpd.vision.seam_search_local`): the seam of a small, dark
workpiece that the whole view's threshold misses, found inside its plate region; the table's
clutter never taken for it."""

import cv2
import numpy as np

from swpd.config import VisionSettings
from swpd.vision import seam as vseam
from swpd.vision import swp as vswp
from swpd.vision import seam_search_local
from vision_synth import butt_joint

GEOMETRY = dict(size=(640, 480), swp=(360.4, 240.6), seam_angle_deg=190.0, length=90, plate_width=32, gap=3.0, blur=1.0)


def _with_slots(img, plates_mask, slot_level=8.0, pitch=40, width=14, noise=2.0):
    """Dark slots across the table (not under the plate), then sensor noise."""
    canvas = img.astype(np.float32)
    xx = np.arange(img.shape[1])[None, :] + 0.3 * np.arange(img.shape[0])[:, None]
    slot = (xx % pitch) < width
    canvas[slot & ~plates_mask] = slot_level
    canvas = cv2.GaussianBlur(canvas, (0, 0), 0.8) + np.random.default_rng(5).normal(0, noise, canvas.shape)
    return np.clip(np.round(canvas), 0, 255).astype(np.uint8)


def _plates_mask():
    plates, _ = butt_joint(**GEOMETRY, plate_a=255.0, plate_b=255.0, gap_level=255.0, table=0.0)
    return plates >= 128


def dark_plate_on_slotted_table():
    img, truth = butt_joint(**GEOMETRY, plate_a=52.0, plate_b=48.0, gap_level=34.0, table=120.0)
    return _with_slots(img, _plates_mask()), truth


def _seam_passes_through_swp(seam, swp, tol_px, end_px=12.0):
    """The seam's centre line passes within ``tol_px`` of the SWP, and its end is near it (the
    ridge component's end, which the end steps then locate, stops a few px short)."""
    s, t = seam.curve.to_frame(np.asarray(swp, float)[None])
    ends = seam.curve.point_at(np.array([seam.s_lo, seam.s_hi]))
    off_line = abs(float(t[0] - seam.curve.t_at(s)[0]))
    end_gap = float(np.min(np.linalg.norm(ends - np.asarray(swp), axis=1)))
    return off_line <= tol_px and end_gap <= end_px


def test_dark_plate_seam_found_inside_its_region_despite_darker_slots():
    img, truth = dark_plate_on_slotted_table()
    # the whole view's threshold (0.3 x the slots' depth) is above the seam's ridge
    seam, _ = vseam._find_seam_at(img, VisionSettings(), 2, vseam.FIRST_PASS_DEPTH_MAD)
    assert seam is None
    seam, why = vseam._find_seam(img, VisionSettings())
    assert seam is not None, why
    assert not seam.closed
    assert _seam_passes_through_swp(seam, truth["swp"], 1.5)


def test_small_plate_in_a_very_dark_image():
    img, truth = butt_joint(**GEOMETRY, plate_a=46.0, plate_b=44.0, gap_level=33.0, table=9.0)
    img = np.clip(img.astype(np.float32) + np.random.default_rng(7).normal(0, 1.5, img.shape), 0, 255).astype(np.uint8)
    seam, why = vseam._find_seam(img, VisionSettings())
    assert seam is not None, why
    assert _seam_passes_through_swp(seam, truth["swp"], 1.5)


def test_plate_without_a_seam_on_a_slotted_table_gives_none():
    # one plate (no gap): its region holds no dividing line, and the slots lie on the table
    img, _ = butt_joint(**GEOMETRY, plate_a=50.0, plate_b=50.0, gap_level=50.0, table=120.0)
    img = _with_slots(img, _plates_mask())
    seam, why = seam_search_local.find_seam_in_plates(img, VisionSettings())
    assert seam is None
    assert why.startswith("no seam")


def test_a_scratch_that_does_not_cross_the_plate_is_no_seam():
    # a dark mark over a third of the plate's length: it does not divide the region
    img, truth = butt_joint(**GEOMETRY, plate_a=50.0, plate_b=50.0, gap_level=50.0, table=120.0)
    canvas = img.copy()
    p0, d = truth["swp"], truth["seam_dir"]
    a, b = p0 + 30 * d, p0 + 60 * d
    cv2.line(canvas, tuple(int(v) for v in a), tuple(int(v) for v in b), 30, 3)
    canvas = _with_slots(canvas, _plates_mask())
    seam, _ = seam_search_local.find_seam_in_plates(canvas, VisionSettings())
    assert seam is None


def test_the_fallback_is_not_used_for_a_declared_lap():
    from dataclasses import replace
    img, _ = dark_plate_on_slotted_table()
    seam, _ = vseam._find_seam(img, replace(VisionSettings(), joint="lap"))
    assert seam is None


def test_a_dark_line_along_the_plates_outline_is_no_seam():
    # a burr's or shadow's dark line along one long edge of a seamless plate: the table on one side
    img, truth = butt_joint(**GEOMETRY, plate_a=50.0, plate_b=50.0, gap_level=50.0, table=120.0)
    p0, d = truth["swp"], truth["seam_dir"]
    nrm = np.array([-d[1], d[0]])
    edge = 1.5 + GEOMETRY["plate_width"] - 1.5   # just inside plate_a's outer edge
    a, b = p0 + edge * nrm, p0 + edge * nrm + GEOMETRY["length"] * d
    canvas = img.copy()
    cv2.line(canvas, tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in b), 25, 3)
    canvas = _with_slots(canvas, _plates_mask())
    seam, _ = seam_search_local.find_seam_in_plates(canvas, VisionSettings())
    assert seam is None


def test_seam_found_when_the_main_search_takes_a_wire_on_the_table():
    # a black wire on the table sets the whole view's threshold above the seam's shallow ridge;
    # the wire ends on the plain table (no boundary there) and is refused
    img, truth = butt_joint(**GEOMETRY, plate_a=160.0, plate_b=155.0, gap_level=128.0, table=100.0)
    canvas = img.copy()
    cv2.polylines(canvas, [np.array([[70, 410], [160, 395], [250, 420], [330, 405]], np.int32)], False, 0, 3)
    canvas = np.clip(canvas.astype(np.float32) + np.random.default_rng(11).normal(0, 1.5, canvas.shape), 0, 255)
    canvas = canvas.astype(np.uint8)
    first, _ = vseam._find_seam_at(canvas, VisionSettings(), 2, vseam.FIRST_PASS_DEPTH_MAD)
    assert first is not None and not _seam_passes_through_swp(first, truth["swp"], 3.0)   # the wire
    det = vswp.detect_swp(canvas, VisionSettings())
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 1.0
