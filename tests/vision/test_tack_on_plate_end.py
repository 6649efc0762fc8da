"""A tack weld on one plate's end: the workpiece boundary is past the tack, where the table is.

Synthetic butt joints with exact truth (:mod:`vision_synth`): plates on a darker table, the
seam's end at their flush ends; on one plate a tack weld (grey between the plate's and the
table's, a little texture) covers the plate's last ``TACK_LEN`` px up to its end.
"""

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import swp as vswp
from swpd.vision import tack_boundary
from vision_synth import butt_joint

G = dict(size=(400, 300), swp=(260.3, 150.6), length=180, plate_width=60.0, gap=3.0, noise=1.0)
TACK_LEN = 16.0


def _with_tack(img: np.ndarray, truth: dict, level: float, above: bool, across: float = 40.0, seed: int = 1):
    """``img`` with a tack of grey ``level`` on the plate above the gap (``above``, y < the SWP's
    y) or below it: from TACK_LEN px inside the plates' end up to the end, ``across`` px wide."""
    out = img.astype(np.float64)
    x_end, y = truth["swp"]
    yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    off = yy - y if not above else y - yy
    inside = (xx >= x_end - TACK_LEN) & (xx <= x_end) & (off >= 2.5) & (off <= 2.5 + across)
    rng = np.random.default_rng(seed)
    out[inside] = level + rng.normal(0, 8.0, int(inside.sum()))
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("above", [True, False])
@pytest.mark.parametrize("plates, table, tack", [((200.0, 195.0), 70.0, 135.0), ((60.0, 65.0), 210.0, 140.0)])
def test_swp_is_at_the_plates_end_not_the_tacks_start(above, plates, table, tack):
    img, truth = butt_joint(**dict(G, plate_a=plates[0], plate_b=plates[1], table=table))
    img = _with_tack(img, truth, tack, above)
    det = vswp.analyse(img, VisionSettings()).detection
    assert det.initial_px is not None, det.reason
    # (before: the plate-to-tack transition was that side's boundary, the initial SWP half the
    # tack's length inside the plates, the SWP refused for the two sides' 16 px "step")
    assert np.linalg.norm(np.subtract(det.initial_px, truth["swp"])) < 2.0
    if plates[0] > table:  # (plates darker than the table: refused as dark_plate_end, another rule's)
        assert det.ok, det.reason
    if det.ok:
        assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 1.0


def _levels(**kw) -> tack_boundary.StretchLevels:
    base = dict(plate=200.0, other_stretch=199.0, table=70.0, stretch=135.0, beyond=72.0)
    base.update(kw)
    return tack_boundary.StretchLevels(**base)


def test_metal_between_plate_and_table_is_a_tack():
    assert _levels().is_metal_then_table()
    # dark plates on a bright table: the same in the other polarity
    assert _levels(plate=60.0, other_stretch=61.0, table=220.0, stretch=140.0, beyond=215.0).is_metal_then_table()


def test_other_stretches_are_not_a_tack():
    assert not _levels(stretch=75.0).is_metal_then_table()  # the table: a staggered plate end
    assert not _levels(stretch=195.0).is_metal_then_table()  # the plate: an edge across it
    assert not _levels(stretch=240.0).is_metal_then_table()  # brighter than the plate (not between)
    assert not _levels(other_stretch=130.0).is_metal_then_table()  # the other side slopes too: a chamfer
    assert not _levels(beyond=150.0).is_metal_then_table()  # no table beyond the further edge
    assert not _levels(plate=80.0, other_stretch=80.0, stretch=75.0).is_metal_then_table()  # no contrast
    assert not _levels(stretch=float("nan")).is_metal_then_table()  # a stretch outside the image


def _analysed_with_and_without_the_rule(img, monkeypatch):
    with_rule = vswp.analyse(img, VisionSettings()).detection
    monkeypatch.setattr(tack_boundary, "boundary_past_tack", lambda *a: None)  # the rule off: no move
    without = vswp.analyse(img, VisionSettings()).detection
    return with_rule, without


@pytest.mark.parametrize("scene", ["stagger", "wall"])
def test_ends_without_a_tack_keep_their_boundary(scene, monkeypatch):
    # stagger: plate a (above the gap) runs on 12 px beyond plate b's end, the table beside it;
    # wall: both plates' end faces seen beyond their top edges (a grey strip between plate and
    # table on both sides). Neither is a tack on one plate's end: the answer is the one without the rule.
    if scene == "wall":
        img, truth = butt_joint(**dict(G, plate_a=200.0, plate_b=195.0, table=70.0, wall=6.0, wall_level=130.0))
    else:
        img, truth = butt_joint(**dict(G, plate_a=200.0, plate_b=195.0, table=70.0))
        x_end, y = truth["swp"]
        img[int(y - 62) : int(y - 2), int(x_end) + 1 : int(x_end) + 13] = 200
    with_rule, without = _analysed_with_and_without_the_rule(img, monkeypatch)
    assert (with_rule.ok, with_rule.swp_px, with_rule.initial_px) == (without.ok, without.swp_px, without.initial_px)
