"""The second-chance seam search on depth relative to the level beside a line
(:mod:`swpd.vision.relative_seam`).

Synthetic views with exact truth: a bright table with dark slots (full height, every 90 px,
none under the plates' outline)
and two dark plates meeting at a seam from (300, 240) to (520, 240), the seam 40 % darker
than the plates. The slots set the main search's threshold (0.3 x the deepest line) far above
the dark plates' seam: it finds no line at all.
"""

import cv2
import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import relative_seam, seam, swp
from swpd.vision.swp import ImageDetection

SEAM_ENDS = np.array([[300.0, 240.0], [520.0, 240.0]])


def _view(plates=True, plate=45.0, table=200.0, wire=False, slots=True, seed=5):
    rng = np.random.default_rng(seed)
    img = np.full((480, 640), table)
    for x in range(50, 640, 90) if slots else ():
        cv2.rectangle(img, (x, 0), (x + 12, 479), 20.0, -1)   # the table's slots
    if wire:
        cv2.polylines(img, [np.array([[40, 420], [150, 400], [260, 440]], np.int32)], False, 60.0, 4)
    if plates:   # (lying on the table: over the slots)
        cv2.rectangle(img, (300, 150), (520, 330), plate, -1)
        cv2.line(img, (300, 240), (520, 240), 0.6 * plate, 3)
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0, 2, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _ends(found: relative_seam.RelativeSeam) -> np.ndarray:
    ends = found.seam.curve.point_at(np.array([found.seam.s_lo, found.seam.s_hi]))
    return ends[np.argsort(ends[:, 0])]


@pytest.mark.parametrize("plate", [30.0, 45.0, 70.0])
def test_dark_plates_seam_is_found_where_the_main_search_finds_none(plate):
    grey = _view(plate=plate)
    main, why = seam._find_seam(grey, VisionSettings())
    assert main is None and why.startswith("no seam")
    found = relative_seam.find_relative_seam(grey, VisionSettings())
    assert found.seam is not None, found.reason
    ends = _ends(found)
    # on the seam's line, over its whole length (the far end within a few px of the plate's end)
    assert np.all(np.abs(found.seam.points[:, 1] - 240.0) <= 4.0)
    assert np.all(np.hypot(*(ends - SEAM_ENDS).T) <= 8.0)
    assert found.plates_darker
    assert found.side_level == pytest.approx(plate, abs=6.0)
    assert found.table_level == pytest.approx(200.0, abs=6.0)


def test_grey_level_depth_not_relative():
    # the end stages compare the seam's depth with grey steps: 40 % of a 45-grey plate
    found = relative_seam.find_relative_seam(_view(plate=45.0), VisionSettings())
    assert 10.0 <= found.seam.depth <= 25.0


def test_table_alone_gives_no_seam():
    # slots run out of the view at both ends and lie on the table: no candidate
    grey = _view(plates=False)
    found = relative_seam.find_relative_seam(grey, VisionSettings())
    assert found.seam is None and found.reason.startswith("no seam")


def test_a_wire_on_the_table_is_not_taken():
    # the wire is deep relative to the bright table, but the table lies on both its sides
    grey = _view(plates=False, wire=True, slots=False)
    rr = relative_seam.relative_ridge_map(grey, VisionSettings())
    rm = rr.relative
    pix = seam._coherent_pixels(rm.ridge, rm.thr)
    comps = seam._components(rm.ridge, pix, 2)
    wire = [lb for lb in range(1, comps.n) if comps.my[lb] > 380 and comps.length[lb] > 100]
    assert wire   # the wire is a line of the relative map ...
    assert relative_seam._best_on_workpiece(comps, np.array(wire), rr.table) is None   # ... never the seam


def test_dark_plates_answer_is_refused_as_dark_plate_end():
    # located right (the plates' end at x = 520, no end face in view) but refused: on real dark
    # plates the end face is taken for the top edge as confidently
    det = swp.detect_swp(_view(plate=45.0), VisionSettings())
    assert not det.ok
    assert det.factors["dark_plate_end"] == relative_seam.DARK_PLATE_END
    assert "dark_plate_end" in det.reason
    assert np.hypot(det.swp_px[0] - 520.5, det.swp_px[1] - 240.0) <= 1.5


def _ok_detection(conf=0.9):
    return ImageDetection(ok=True, swp_px=(1.0, 2.0), confidence=conf, factors={"fit": conf})


def test_dark_plate_end_factor_only_on_darker_plates():
    seam_stub = object()
    darker = relative_seam.RelativeSeam(seam_stub, "", side_level=40.0, table_level=180.0)
    brighter = relative_seam.RelativeSeam(seam_stub, "", side_level=190.0, table_level=50.0)
    det = _ok_detection()
    relative_seam.weigh_dark_plate_end(det, darker, 0.5)
    assert not det.ok and det.confidence == pytest.approx(0.9 * relative_seam.DARK_PLATE_END)
    det = _ok_detection()
    relative_seam.weigh_dark_plate_end(det, brighter, 0.5)
    assert det.ok and det.confidence == pytest.approx(0.9) and "dark_plate_end" not in det.factors
