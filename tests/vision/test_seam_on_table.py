"""A dark line with the table on both sides is never the seam (:mod:`swpd.vision.seam_on_table`).

Synthetic views with exact truth: two plates meeting at a seam from (300, 240) to (520, 240),
and a wire lying on the table. Dark plates on a bright table made the seam search take the
wire (its sides are the brightest of the view; the seam's are the dark plates).
"""

import cv2
import numpy as np

from swpd.config import VisionSettings
from swpd.vision import seam, seam_on_table

SEAM_ENDS = np.array([[300.0, 240.0], [520.0, 240.0]])
WIRE = np.array([[40, 60], [120, 80], [200, 70], [260, 110]], np.int32)


def _view(table=200.0, plate=70.0, wire=True, plate_box=(300, 150, 520, 330), seed=3):
    rng = np.random.default_rng(seed)
    img = np.full((480, 640), table)
    x0, y0, x1, y1 = plate_box
    cv2.rectangle(img, (x0, y0), (x1, y1), plate, -1)
    cv2.line(img, (300, 240), (520, 240), 25.0, 3)   # the seam: 3 px dark gap between the plates
    if wire:
        cv2.polylines(img, [WIRE], False, 60.0, 4)
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0, 2, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _seam_ends(grey):
    found, why = seam._find_seam(grey, VisionSettings())
    assert found is not None, why
    return found.curve.point_at(np.array([found.s_lo, found.s_hi]))


def _near_truth(ends, tol=4.0):
    ends = ends[np.argsort(ends[:, 0])]
    return bool(np.all(np.hypot(*(ends - SEAM_ENDS).T) <= tol))


def test_dark_plates_seam_wins_over_a_wire_on_a_bright_table():
    assert _near_truth(_seam_ends(_view()))


def test_the_wire_is_the_vetoed_candidate():
    grey = _view()
    rm = seam._ridge_map(grey, VisionSettings(), 2)
    pix = seam._coherent_pixels(rm.ridge, rm.thr)
    comps = seam._components(rm.ridge, pix, 2)
    labels = np.arange(1, comps.n)
    closing = seam_on_table.ClosingTable(seam_on_table.coarse_closing(rm.half, rm.ridge, 2))
    veto = seam_on_table.table_lines(comps, labels[comps.length[1:] >= 100], closing, wanted=99)
    assert veto.applies
    centre = {lb: (comps.mx[lb], comps.my[lb]) for lb in veto.shares}
    # the wire (upper left) is vetoed, the seam (its centre ~ (410, 240)) is not
    assert any(centre[lb][0] < 280 and centre[lb][1] < 130 for lb in veto.on_table)
    assert all(not (380 < centre[lb][0] < 440 and abs(centre[lb][1] - 240) < 5) for lb in veto.on_table)


def test_bright_plates_on_a_dark_table_keep_their_seam():
    assert _near_truth(_seam_ends(_view(table=60.0, plate=190.0)))


def test_no_veto_when_the_workpiece_fills_the_view():
    # the plates cover the whole border but the left part: their level is the border's, and the
    # seam between them has it on both sides - the veto must not take the seam for a table line
    grey = _view(table=200.0, plate=70.0, wire=False, plate_box=(300, -5, 645, 485))
    rm = seam._ridge_map(grey, VisionSettings(), 2)
    pix = seam._coherent_pixels(rm.ridge, rm.thr)
    comps = seam._components(rm.ridge, pix, 2)
    top = np.arange(1, comps.n)[comps.length[1:] >= 100]
    closing = seam_on_table.ClosingTable(seam_on_table.coarse_closing(rm.half, rm.ridge, 2))
    assert not seam_on_table.table_lines(comps, top, closing, wanted=99).on_table
