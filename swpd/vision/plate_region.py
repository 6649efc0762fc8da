"""The workpiece's plate regions: compact areas of the image whose level differs from the table's.

The seam search's ridge map (:mod:`.seam`) is a black-hat: the image's closing minus the image.
The closing is the image with every dark line up to the structuring element's width erased -
the seam, but also a slotted table's slots, wires, scratches. On the closing the workpiece
(both plates and the seam between them) is one area of about one level, and the table (its
slots filled) another. What the seam search's table-line veto (:mod:`.seam_on_table`) needs from
it:

- the table's level: the closing's median over the image border (a workpiece this search is
  for - small, or anywhere in the view - leaves most of the border to the table);
- the regions that differ from it by clearly more than the table's own spread, either
  polarity (dark plates on a bright table, bright on dark), each a connected area that is not
  the table itself (it does not hold most of the image border or most of the image).

A slot, a wire or a streak of the table lies on the table's level on the closing, so it is in
no plate region: the dark line inside a plate region is the seam's candidate, and the ridge
threshold there is the plate's own texture, not the darkest clutter of the whole view.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from . import fit as _fit

#: A plate region differs from the table's level by this many of the table's spreads (MAD-based
#: sigma of neighbouring differences along the image border) ...
TABLE_SIGMAS = 4.0
#: ... and by at least this many grey levels (an 8-bit image's quantisation and fixed-pattern noise)
MIN_LEVEL_STEP = 8.0
#: ... and by this share of the brighter of the two levels (a surface's grey is its reflectance
#: times the light: vignetting, a light's fall-off and a shadow change the table's level by
#: 10-15 % across a view, a plate differs from its table by a factor)
MIN_RELATIVE_STEP = 0.2
#: At most this many regions (the largest) are searched (each costs a ridge analysis)
MAX_REGIONS = 6
#: A region holding more than this share of the image border, or of the image, is the table (or
#: a workpiece too large for this search to tell from it)
TABLE_BORDER_SHARE = 0.4
TABLE_AREA_SHARE = 0.5
#: Regions smaller than this share of the image are specks (marks, clamps' bolt heads)
MIN_AREA_SHARE = 0.002
#: The closing is median-filtered over this many px (half resolution) before it is split: the
#: table's texture and the plates' marks must not fragment the regions
SMOOTH_PX = 5


@dataclass
class PlateRegion:
    """One region of the closing that is not the table (half-resolution pixel mask)."""

    mask: np.ndarray   # uint8 0/1, the region's pixels
    level: float       # the region's median level on the closing
    area: int
    border_share: float  # its share of the image border's pixels


@dataclass
class PlateRegions:
    """The table's level and spread, and the regions that differ from it."""

    table_level: float
    table_sigma: float
    regions: list[PlateRegion]


@dataclass
class TableLevel:
    """The table's level on the (median-filtered) closing, and the step a plate differs by."""

    smooth: np.ndarray     # the closing, median-filtered (SMOOTH_PX)
    level: float           # the median over the image border
    sigma: float           # the border's spread (neighbouring samples' differences)
    step: float            # the least step of level a plate differs by (before MIN_RELATIVE_STEP)

    def difference(self, values: np.ndarray, relative: float = MIN_RELATIVE_STEP) -> tuple[np.ndarray, np.ndarray]:
        """``values`` (levels on ``smooth``) less the table's, and the step each must exceed:
        the larger of ``step`` and ``relative`` of the brighter of the two levels."""
        v = np.asarray(values, np.float32)
        background = np.float32(self.level)
        return v - background, np.maximum(np.float32(self.step), np.float32(relative) * np.maximum(v, background))

    def at_table(self, values: np.ndarray, relative: float = MIN_RELATIVE_STEP) -> np.ndarray:
        """Which of ``values`` lie at the table's level (differ from it by less than the step;
        ``relative``: its share of the brighter level)."""
        diff, need = self.difference(values, relative)
        return np.abs(diff) < need

    def border_at_table(self) -> float:
        """The share of the image border's pixels at the table's level."""
        return float(self.at_table(_border_pixels(self.smooth)).mean())


def _border_pixels(img: np.ndarray) -> np.ndarray:
    return np.concatenate([img[0, :], img[-1, :], img[1:-1, 0], img[1:-1, -1]])


def table_level(closing: np.ndarray) -> TableLevel:
    """The table's level on ``closing`` (the view with its dark lines erased): cheap, the border only."""
    smooth = cv2.medianBlur(closing, SMOOTH_PX)
    border = _border_pixels(smooth).astype(np.float32)
    table = float(_fit.fast_median(border))
    # the spread of neighbouring border samples' differences: the table's texture and noise, not
    # its slow changes of level (vignetting, a light's fall-off: +-20 grey across a view)
    sigma = float(_fit.fast_median(np.abs(np.diff(border)))) * 1.4826 / np.sqrt(2)
    return TableLevel(smooth, table, sigma, max(TABLE_SIGMAS * sigma, MIN_LEVEL_STEP))


def plate_regions(closing: np.ndarray, table: TableLevel | None = None) -> PlateRegions:
    """The plate regions of ``closing`` (the image with its dark lines erased; ``table``: its
    :func:`table_level`, when known)."""
    table = table if table is not None else table_level(closing)
    # (per pixel: the step against the brighter of the pixel's and the table's levels)
    diff, need = table.difference(table.smooth)
    regions: list[PlateRegion] = []
    for polarity in (1, -1):
        mask = (diff * polarity >= need).astype(np.uint8)
        regions += _regions_of(mask, table.smooth)
    regions.sort(key=lambda r: -r.area)
    return PlateRegions(table.level, table.sigma, regions[:MAX_REGIONS])


def _regions_of(mask: np.ndarray, smooth: np.ndarray) -> list[PlateRegion]:
    """The connected areas of ``mask`` that are neither specks nor the table."""
    h, w = mask.shape
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, 8, cv2.CV_32S)
    border_labels = _border_pixels(labels)
    border_count = np.bincount(border_labels, minlength=n)
    areas = stats[:, cv2.CC_STAT_AREA]
    shares = border_count / len(border_labels)
    # (the filter at once: a textured view's mask has thousands of specks)
    kept = (areas >= MIN_AREA_SHARE * h * w) & (areas <= TABLE_AREA_SHARE * h * w) & (shares <= TABLE_BORDER_SHARE)
    kept[0] = False
    out = []
    for lb in np.flatnonzero(kept):
        area, border_share = int(areas[lb]), float(shares[lb])
        region = (labels == lb).astype(np.uint8)
        level = float(_fit.fast_median(smooth[region > 0]))
        out.append(PlateRegion(region, level, area, border_share))
    return out
