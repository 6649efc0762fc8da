"""The third-chance seam search for hairline gaps (:mod:`swpd.vision.hairline_seam`).

Synthetic views with exact truth, drawn at 4x and averaged down (full-resolution pixel k covers
[k - 0.5, k + 0.5]): a dark table (50) and two bright plates (170) over x 300-520, y 150-330,
meeting at a 1 px hairline gap (grey 120) along y 239.0-240.0. The plates end at x = 519.75: the
SWP is (519.75, 239.5). The gap is too thin and shallow for the half-resolution ridge map: the
main and the relative searches find no line.
"""

import cv2
import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import hairline_seam, relative_seam, seam, swp

SS = 4
SWP = (519.75, 239.5)


def _view(gap_level=120.0, gap_px=1, plates=True, table_line=False, plate=170.0, table=50.0, decoy=False, seed=1):
    rng = np.random.default_rng(seed)
    img = np.full((480 * SS, 640 * SS), table)
    if plates:
        cv2.rectangle(img, (300 * SS, 150 * SS), (520 * SS, 330 * SS), plate, -1)
        y0 = int((240 - gap_px / 2) * SS)
        cv2.rectangle(img, (300 * SS, y0), (520 * SS, y0 + gap_px * SS - 1), gap_level, -1)
    if decoy:
        cv2.rectangle(img, (100 * SS, 380 * SS), (230 * SS, 420 * SS), 240.0, -1)
        cv2.rectangle(img, (120 * SS, 400 * SS), (220 * SS, 401 * SS - 1), 180.0, -1)
    if table_line:   # a thin dark line on the table alone (a scratch, a thin wire)
        cv2.line(img, (100 * SS, 240 * SS), (400 * SS, 250 * SS), 10.0, SS)
    img = cv2.resize(img, (640, 480), interpolation=cv2.INTER_AREA)
    img = cv2.GaussianBlur(img, (0, 0), 0.8) + rng.normal(0, 2.5, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_hairline_found_where_the_other_searches_find_none(seed):
    grey, settings = _view(seed=seed), VisionSettings()
    assert seam._find_seam(grey, settings)[0] is None
    assert relative_seam.find_relative_seam(grey, settings).seam is None
    found = hairline_seam.find_hairline_seam(grey, settings)
    assert found.seam is not None, found.reason
    assert found.side_level == pytest.approx(170.0, abs=8.0) and not found.plates_darker
    assert np.all(np.abs(found.seam.points[:, 1] - 239.5) <= 2.0)
    ends = np.sort(found.seam.curve.point_at(np.array([found.seam.s_lo, found.seam.s_hi]))[:, 0])
    assert ends[0] <= 310.0 and ends[1] >= 505.0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_hairline_swp_located(seed):
    # the old detector: "no seam" on these views
    det = swp.detect_swp(_view(seed=seed), VisionSettings())
    assert det.ok, det.reason
    assert abs(det.swp_px[0] - SWP[0]) <= 0.6 and abs(det.swp_px[1] - SWP[1]) <= 0.6


def test_a_thin_line_on_the_table_is_no_hairline_seam():
    found = hairline_seam.find_hairline_seam(_view(plates=False, table_line=True), VisionSettings())
    assert found.seam is None and found.reason.startswith("no seam")
    # (the line is there: the thin pass alone takes it)
    assert seam._find_thin_seam(_view(plates=False, table_line=True), VisionSettings())[0] is not None


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_either_polarity_dark_plates_hairline_found_and_refused_as_dark_plate_end(seed):
    # dark plates (80) on a bright table (200), the 1 px gap at 30: found against the workpiece
    # on both sides (no brightness weighing), and an answer on it refused (their end face)
    grey = _view(gap_level=30.0, plate=80.0, table=200.0, seed=seed)
    assert seam._find_seam(grey, VisionSettings())[0] is None
    found = hairline_seam.find_hairline_seam(grey, VisionSettings())
    assert found.seam is not None, found.reason
    assert np.all(np.abs(found.seam.points[:, 1] - 239.5) <= 2.0)
    assert found.plates_darker
    assert found.side_level == pytest.approx(80.0, abs=8.0) and found.table_level == pytest.approx(200.0, abs=8.0)
    det = swp.ImageDetection(ok=True, swp_px=SWP, confidence=0.9, factors={"fit": 0.9})
    relative_seam.weigh_dark_plate_end(det, found, VisionSettings().min_confidence)
    assert not det.ok and det.factors["dark_plate_end"] == relative_seam.DARK_PLATE_END


def test_the_line_with_the_workpiece_beside_it_beats_a_brighter_sided_one():
    # plates of 120 with a 1 px gap 50 deep (220 px long), and a brighter plate (240) carrying a
    # 1 px line 60 deep over 100 px: the thin pass's own choice (weighed by the brightness beside
    # a line) takes the short line; by the main rules (integrated depth along the line) with the
    # workpiece on both sides, the seam
    grey = _view(gap_level=70.0, plate=120.0, decoy=True)
    assert seam._find_seam(grey, VisionSettings())[0] is None
    thin, _ = seam._find_thin_seam(grey, VisionSettings())
    found = hairline_seam.find_hairline_seam(grey, VisionSettings())
    assert found.seam is not None, found.reason
    assert np.all(np.abs(found.seam.points[:, 1] - 239.5) <= 2.0)
    assert thin is not None and not np.all(np.abs(thin.points[:, 1] - 239.5) <= 2.0)


def test_no_lap_inferred_on_a_hairline():
    assert hairline_seam.joints_to_infer(("lap", "tee"), hairline=True) == ("tee",)
    assert hairline_seam.joints_to_infer(("lap", "tee"), hairline=False) == ("lap", "tee")


def test_a_dark_plate_refusal_on_a_hairline_says_how_the_seam_was_found(monkeypatch):
    # the relative search left out (as where its relative map keeps no line): the hairline search
    # finds the seam between dark plates, and the refusal names that search, not the relative one
    grey = _view(gap_level=30.0, plate=80.0, table=200.0, seed=1)
    monkeypatch.setattr(relative_seam, "find_relative_seam",
                        lambda *a, **k: relative_seam.RelativeSeam(None, "no seam: left out by the test"))
    an = swp.analyse(grey, VisionSettings())
    assert an.hairline and not an.detection.ok
    assert "dark_plate_end" in an.detection.reason
    assert "as a hairline at full resolution" in an.detection.reason
    assert "against its plates' own level" not in an.detection.reason
