"""A tack weld or a tab's weld on one plate's end: the workpiece boundary past it, not at it.

Plates butted on a table are often tack-welded at the seam's ends (and to run-on / run-off
tabs there). Seen from above, such a tack sits on one plate's end, between the plate's top and
the table: grey metal, neither the plate's level nor the table's. The coarse step takes, per
side of the seam, the innermost edge chain crossing the corridor beside the seam end for the
boundary; on the tack's side that is the plate-to-tack transition, tens of px before the plate
ends, while the other side's boundary is the plate's end against the table. The two sides then
"step" along the seam like a lap's plates (real photographs: 15.6 px), and the SWP is refused
or put at the tack's start.

The boundary is where the workpiece meets the table. When the two sides' boundaries lie far
apart along the seam and the inner side has a further crossing edge where the other side's
boundary is, the stretch between that side's two edges is looked at: when it is metal (its grey
on the plate's side of the table's, far from it), and beyond the further edge lies the table
(the same grey as beyond the other side's boundary), while the other side shows its plate's
grey over the whole stretch up to its boundary, the further edge is that side's boundary.
A staggered plate end (table between the shorter plate's end and the longer plate's), clutter
beyond the end (table before it), a tab across both sides (no step between the sides) and a
chamfered or rounded plate edge (its slope's grey on both sides, one side's top edge missed by
the edge map: random cell 1003) do not qualify: those boundaries stand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The two sides' boundaries must lie this far apart (px, along the seam) for a tack to be looked
#: for (butt joints' flush ends: <= 1 px; a tack on one plate's end: 15 px in a 768 px photograph)
SIDES_APART_PX = 4.0
#: The inner side's further edge must lie this close (px, along the seam) to the other side's boundary
SIDES_AGREE_PX = 3.0
#: The sides' grey is sampled this far across the seam, beyond the band's half width (px): the
#: corridor the boundary candidates are taken from
ACROSS_PX = (3.0, 12.0)
#: ... and from this far to that far along the seam past a boundary (px) for the table's level,
#: before it for the plate's (the edges' blur kept out)
BEYOND_PX = (2.0, 8.0)
#: Beyond a boundary the plate-table contrast must be at least this (grey levels)
MIN_CONTRAST = 20.0
#: The stretch between the inner side's two edges is metal when its level lies between the
#: table's and the plate's, at least this share of their contrast from either (random cell 1035:
#: an oil mark darker than the plate, beyond a rounded edge's highlight brighter than it, is not)
METAL_SHARE = 0.25
#: ... and beyond its further edge is the table when the level there is the other side's table
#: level within this share of the contrast
TABLE_SHARE = 0.15


@dataclass(frozen=True)
class StretchLevels:
    """Median grey levels beside the seam end, over the stretch along the seam between the inner
    side's boundary and its further edge, before it and beyond it (the other side: the one whose
    boundary lies further out)."""

    plate: float  # the other side's plate before the stretch
    other_stretch: float  # the other side over the stretch: its plate's grey when it runs flush to its end
    table: float  # the other side's table beyond its boundary
    stretch: float  # the inner side over the stretch
    beyond: float  # the inner side beyond its further edge

    @property
    def contrast(self) -> float:
        return self.plate - self.table

    def is_metal_then_table(self) -> bool:
        """The inner side's stretch is metal (a tack, a tab's weld: neither the plate's grey nor
        the table's) with the table beyond it, where the other side's plate runs on to its end."""
        c = self.contrast
        if not abs(c) >= MIN_CONTRAST:  # (nan: a stretch outside the image)
            return False
        other_flush = abs(self.other_stretch - self.plate) <= TABLE_SHARE * abs(c)
        table_beyond = abs(self.beyond - self.table) <= TABLE_SHARE * abs(c)
        share = (self.stretch - self.table) / c  # 0 at the table's grey, 1 at the plate's
        metal = METAL_SHARE <= share <= 1.0 - METAL_SHARE
        return bool(other_flush and table_beyond and metal)


def _side_level(grey: np.ndarray, o, u, nrm, hw: float, side: int, s0: float, s1: float) -> float:
    """Median grey over the corridor on ``side`` from ``s0`` to ``s1`` along the seam (nan when
    the stretch is empty or leaves the image)."""
    if s1 - s0 < 1.0:
        return float("nan")
    sg = np.arange(s0, s1 + 1e-9, 1.0)
    tau = np.arange(hw + ACROSS_PX[0], hw + ACROSS_PX[1] + 1e-9, 1.0)
    pts = o + sg[:, None, None] * u + side * tau[None, :, None] * nrm
    ij = np.round(pts.reshape(-1, 2)).astype(int)
    h, w = grey.shape
    if ij[:, 0].min() < 0 or ij[:, 1].min() < 0 or ij[:, 0].max() >= w or ij[:, 1].max() >= h:
        return float("nan")
    return float(np.median(grey[ij[:, 1], ij[:, 0]]))


def stretch_levels(grey: np.ndarray, o, u, nrm, hw: float, inner: int, s_inner: float, s_far: float,
                   s_other: float) -> StretchLevels:
    """The levels :meth:`StretchLevels.is_metal_then_table` judges (``s_*``: the boundaries'
    positions along the seam from ``o``: the inner side's, its further edge's, the other side's)."""
    b0, b1 = BEYOND_PX
    other = -inner
    return StretchLevels(
        plate=_side_level(grey, o, u, nrm, hw, other, s_inner - b1, s_inner - b0),
        other_stretch=_side_level(grey, o, u, nrm, hw, other, s_inner + b0, s_other - b0),
        table=_side_level(grey, o, u, nrm, hw, other, s_other + b0, s_other + b1),
        stretch=_side_level(grey, o, u, nrm, hw, inner, s_inner + b0, s_far - b0),
        beyond=_side_level(grey, o, u, nrm, hw, inner, s_far + b0, s_far + b1))


@dataclass(frozen=True)
class PastTack:
    """A side's boundary moved past a tack on its plate's end: the side, its new boundary
    (sigma at the seam, points) and where along the seam the tack lies (sigma from the seam end)."""

    side: int
    boundary: tuple
    s_from: float  # the side's boundary before the move: the tack's inner end
    s_to: float    # after it: the plate's end beyond the tack

    def span(self, o, u) -> tuple:
        """The two points along the seam between which the tack stands beside it, for the band's
        fit to leave out (its grey beside the seam is neither plate's)."""
        return (o + self.s_from * u, o + self.s_to * u)


def boundary_past_tack(grey: np.ndarray, candidates: dict, boundary: dict, o, u, nrm, hw: float) -> PastTack | None:
    """The inner side's boundary moved past a tack on its plate's end (module docstring), or None
    when ``boundary`` (side -> (sigma at the seam, points), the coarse step's choice per side)
    stands; ``candidates``: side -> every crossing edge there (same form)."""
    if len(boundary) != 2:
        return None
    sig = {side: float(boundary[side][0]) for side in (-1, 1)}
    inner = min(sig, key=sig.get)
    other = -inner
    if sig[other] - sig[inner] <= SIDES_APART_PX:
        return None
    further = [c for c in candidates.get(inner, ()) if abs(c[0] - sig[other]) <= SIDES_AGREE_PX]
    if not further:
        return None
    far = min(further, key=lambda c: abs(c[0] - sig[other]))
    levels = stretch_levels(grey, o, u, nrm, hw, inner, sig[inner], float(far[0]), sig[other])
    if not levels.is_metal_then_table():
        return None
    return PastTack(inner, far, sig[inner], float(far[0]))
