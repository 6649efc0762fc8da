"""The along-seam look at a located seam end (swpd.vision.end_profile), on synthetic plates
with exact truth: two plates with a dark seam between them along x, ending at a blurred edge."""

import cv2
import numpy as np
import pytest

from swpd.vision import end_profile
from swpd.vision.swp import ImageDetection

END_X, SEAM_Y = 200.0, 120.0


def _plates(end_x: float = END_X, blur: float = 1.2, plate: float = 170, table: float = 50, face_px: float = 0.0,
            face: float = 110) -> np.ndarray:
    """Plates (grey ``plate``) up to ``end_x`` on a table (``table``), a 3 px seam at SEAM_Y, and
    optionally an end face (grey ``face``) ``face_px`` wide past the top edge, all blurred."""
    img = np.full((240, 320), table, np.float32)
    img[:, : int(end_x)] = plate
    if face_px:
        img[:, int(end_x): int(end_x + face_px)] = face
    img[int(SEAM_Y) - 1: int(SEAM_Y) + 2, : int(end_x + face_px)] = 40
    rng = np.random.default_rng(3)
    img = cv2.GaussianBlur(img, (0, 0), blur) + rng.normal(0, 2.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _det(swp_x: float) -> ImageDetection:
    seam = [(swp_x - 2.0 * i, SEAM_Y) for i in range(60)]
    return ImageDetection(swp_px=(swp_x, SEAM_Y), ok=True, confidence=0.9, factors={"fit": 0.9}, seam_px=seam)


@pytest.mark.parametrize("blur", [0.8, 2.5])
def test_a_swp_at_the_plates_end_is_measured_there_and_kept(blur):
    img = _plates(blur=blur)
    det = _det(END_X - 0.5)      # pixel END_X - 1 is the last plate pixel: the edge is at END_X - 0.5
    prof = end_profile.refuse_if_ambiguous_end(det, img)
    assert prof is not None and abs(prof.plate_edge_px) < 0.6
    assert det.ok and det.confidence == 0.9


def test_a_swp_short_of_the_plates_end_is_refused():
    img = _plates()
    det = _det(END_X - 0.5 - 4.0)
    prof = end_profile.refuse_if_ambiguous_end(det, img)
    assert prof is not None and prof.plate_edge_px == pytest.approx(4.0, abs=0.6)
    assert not det.ok and det.confidence == 0.0 and "half way" in det.reason


def test_a_swp_at_the_start_of_a_bright_end_face_is_refused():
    # an end face as bright as half the step: the drop is 6 px past the top edge - where the
    # plate ends is ambiguous in this view
    img = _plates(face_px=7.0, face=140)
    det = _det(END_X - 0.5)
    end_profile.refuse_if_ambiguous_end(det, img)
    assert not det.ok


def test_a_plate_running_on_on_one_side_uses_the_side_that_ends():
    img = _plates()
    img[: int(SEAM_Y) - 1, int(END_X): int(END_X) + 40] = 170   # the upper plate runs on
    prof = end_profile.measure_end_profile(img, (END_X - 0.5, SEAM_Y), _det(END_X - 0.5).seam_px)
    assert prof is not None and len(prof.side_edges_px) == 1 and abs(prof.plate_edge_px) < 0.6


def test_a_refused_or_unlocated_detection_is_left_alone():
    img = _plates()
    det = _det(END_X - 5.0)
    det.ok = False
    assert end_profile.refuse_if_ambiguous_end(det, img) is None and det.confidence == 0.9
    assert end_profile.refuse_if_ambiguous_end(ImageDetection(), img) is None


def _dark_plates_with_end_face() -> np.ndarray:
    # dark plates on a bright table, their end face (5 px as this camera sees it) darker still
    return _plates(plate=60, table=170, face_px=5.0, face=35)


def test_a_swp_at_the_start_of_a_darker_end_face_is_kept():
    # the half way point lies past the strip there: a strip view is not judged by it
    det = _det(END_X - 0.5)
    prof = end_profile.refuse_if_ambiguous_end(det, _dark_plates_with_end_face())
    assert prof is not None and prof.strip and prof.plate_edge_px > end_profile.PLATE_EDGE_MAX_PX
    assert det.ok
