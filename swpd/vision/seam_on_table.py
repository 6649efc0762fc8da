"""A dark line lying on the table is never the seam (a veto of the seam search's candidates).

The seam runs between two plates: on both its sides lies the workpiece. A wire, a hose, a
slot's piece, a streak of the table's texture, the gap between two clamps lie on the table,
with the table on both sides. The seam search (:mod:`.seam`) weighs its candidates by the
brightness beside them, which assumes bright plates: dark plates on a bright table (or a seam
whose plates are no brighter than the table) lose to a wire on the table, whose sides are the
brightest of the view, and the end stage then locates the wire's end, 200-330 px from the SWP
(random dev seeds 1015, 1032, 1036, 1046).

On the closing (the ridge map's image with every dark line up to the seam's width erased) a
line on the table has the table's level on both sides; the plate regions
(:mod:`.plate_region`, either polarity) are where the workpiece differs from it. A candidate
whose two sides lie at the table's level over most of its length is dropped - but only where
the view tells the table from the workpiece: some plate region is found, and the table's level
holds most of the image border (a workpiece filling the view makes its own level the
"table's", and its seam would have that level on both sides).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from . import plate_region as _plate_region

#: A candidate is on the table when both its sides lie at the table's level at this share of its
#: points and more (a seam's sides are plate everywhere but at its ends, where a side can run
#: off the plate onto the table for a few px)
ON_TABLE_SHARE = 0.8
#: The veto applies only when the table's level holds this share of the image border and more:
#: a small workpiece, or one in a corner, leaves most of the border to the table
TABLE_BORDER_HOLD = 0.7
#: The sides are sampled this far (full-resolution px) across the line from each of its pixels,
#: and at least this far beyond the line's own half width (the band a wire's shadow widens)
SIDE_OFFSET_PX = 8.0
#: A side is at the table's level when it differs from it by less than this share of the brighter
#: level (and the table's noise step): the table's own level changes by 10-15 % across a view
#: (vignetting, a light's fall-off); a plate differing by more keeps its seam (the plate regions
#: want 20 %, plate_region.MIN_RELATIVE_STEP: a plate between the two is neither)
SIDE_RELATIVE_STEP = 0.15
#: The plate regions are told at a quarter of the full resolution (full-resolution px per pixel):
#: plates are tens of px wide, and the regions' connected areas cost a quarter of the half-size's
CLOSING_SCALE = 4


@dataclass
class TableVeto:
    """Which of the seam search's candidates lie on the table, and why the test was (not) made."""

    applies: bool
    on_table: list[int]        # the vetoed candidates' component labels
    shares: dict[int, float]   # per weighed candidate: the share of its points with table on both sides


class ClosingTable:
    """A view's closing (:func:`coarse_closing`) with its table level and whether it has plate
    regions, each made on first use and kept: the seam search's passes over one line map (the
    first pass, the retried ranks) look at the same ones."""

    def __init__(self, closing: np.ndarray):
        self.closing = closing

    @functools.cached_property
    def table(self) -> _plate_region.TableLevel:
        return _plate_region.table_level(self.closing)

    @functools.cached_property
    def has_plate_regions(self) -> bool:
        return bool(_plate_region.plate_regions(self.closing, self.table).regions)


def table_lines(comps, ranked: np.ndarray, view: ClosingTable, wanted: int = 1) -> TableVeto:
    """The candidates of ``ranked`` (component labels of ``comps``, a :class:`~.seam._Components`,
    best first) that lie on the table, as told by the plate regions of ``view`` (the view's
    closing at CLOSING_SCALE, :func:`coarse_closing`, with its table level). Looked at in rank
    order until ``wanted`` candidates are kept: the ones after them cannot change the choice."""
    if not len(ranked):
        return TableVeto(False, [], {})
    table = view.table
    if table.border_at_table() < TABLE_BORDER_HOLD:
        return TableVeto(False, [], {})
    shares: dict[int, float] = {}
    vetoed: list[int] = []
    for lb in (int(v) for v in ranked):
        shares[lb] = _both_sides_at_table_share(comps, lb, table)
        if shares[lb] >= ON_TABLE_SHARE:
            vetoed.append(lb)
        elif len(shares) - len(vetoed) >= wanted:
            break
    # (the regions' connected areas only when a line would be vetoed: most views have none)
    if vetoed and not view.has_plate_regions:
        return TableVeto(False, [], shares)
    return TableVeto(True, vetoed, shares)


def _both_sides_at_table_share(comps, lb: int, table: _plate_region.TableLevel) -> float:
    """The share of component ``lb``'s pixels whose two sides, across its main axis, both lie at
    the table's level (``table``: on the closing at CLOSING_SCALE)."""
    side_a, side_b = side_levels(comps, lb, table)
    both = table.at_table(side_a, SIDE_RELATIVE_STEP) & table.at_table(side_b, SIDE_RELATIVE_STEP)
    return float(both.mean()) if len(both) else 0.0


def side_levels(comps, lb: int, table: _plate_region.TableLevel) -> tuple[np.ndarray, np.ndarray]:
    """The levels of ``table``'s smoothed closing (CLOSING_SCALE) on each side of component
    ``lb``'s pixels, SIDE_OFFSET_PX (or half that past its width) across its main axis."""
    m = comps.lab == lb
    px, py = comps.xs[m] / CLOSING_SCALE, comps.ys[m] / CLOSING_SCALE
    theta = 0.5 * np.arctan2(2 * comps.cxy[lb], comps.cxx[lb] - comps.cyy[lb])
    nx, ny = -np.sin(theta), np.cos(theta)          # the normal of the main axis
    off = max(SIDE_OFFSET_PX, SIDE_OFFSET_PX / 2 + float(comps.width[lb])) / CLOSING_SCALE
    hh, ww = table.smooth.shape
    sides = []
    for sgn in (-1, 1):
        qx = np.minimum(np.maximum(np.rint(px + sgn * off * nx), 0), ww - 1).astype(np.intp)
        qy = np.minimum(np.maximum(np.rint(py + sgn * off * ny), 0), hh - 1).astype(np.intp)
        sides.append(table.smooth[qy, qx])
    return sides[0], sides[1]


def coarse_closing(image: np.ndarray, ridge: np.ndarray, scale: int) -> np.ndarray:
    """The closing at CLOSING_SCALE from a ridge map (black-hat = closing - image) of ``image``
    at ``scale`` (1: full resolution, 2: half)."""
    closing = cv2.add(image, ridge)
    for _ in range(int(round(np.log2(CLOSING_SCALE / scale)))):
        closing = cv2.pyrDown(closing)
    return closing
