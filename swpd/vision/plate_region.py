"""The workpiece's plate regions: compact areas of the image whose level differs from the table's.

The seam search's ridge map (:mod:`.seam`) is a black-hat: the image's closing minus the image.
The closing is the image with every dark line up to the structuring element's width erased -
the seam, but also a slotted table's slots, wires, scratches. On the closing the workpiece
(both plates and the seam between them) is one area of about one level, and the table (its
slots filled) another. What the fallback seam search (:mod:`.seam_search_local`) needs from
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
#: The table's level is a running median over this share of the view's smaller side
BACKGROUND_SHARE = 0.5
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


def _border_pixels(img: np.ndarray) -> np.ndarray:
    return np.concatenate([img[0, :], img[-1, :], img[1:-1, 0], img[1:-1, -1]])


def plate_regions(closing: np.ndarray) -> PlateRegions:
    """The plate regions of ``closing`` (the half-resolution image with its dark lines erased)."""
    smooth = cv2.medianBlur(closing, SMOOTH_PX)
    border = _border_pixels(smooth).astype(np.float32)
    table = float(_fit.fast_median(border))
    # the spread of neighbouring border samples' differences: the table's texture and noise, not
    # its slow changes of level (vignetting, a light's fall-off: +-20 grey across a view)
    sigma = float(_fit.fast_median(np.abs(np.diff(border)))) * 1.4826 / np.sqrt(2)
    step = max(TABLE_SIGMAS * sigma, MIN_LEVEL_STEP)
    level = smooth.astype(np.float32)
    background = np.float32(table)
    diff = level - background
    # (per pixel: the step against the brighter of the pixel's and the table's levels)
    need = np.maximum(step, MIN_RELATIVE_STEP * np.maximum(level, background))
    regions: list[PlateRegion] = []
    for polarity in (1, -1):
        mask = (diff * polarity >= need).astype(np.uint8)
        regions += _regions_of(mask, smooth)
    regions.sort(key=lambda r: -r.area)
    return PlateRegions(table, sigma, regions[:MAX_REGIONS])


def _table_background(smooth: np.ndarray) -> np.ndarray:
    """The table's level at every pixel: a median over BACKGROUND_SHARE of the view (at an eighth
    of the half-resolution size), which a plate smaller than half that window does not move; the
    table's slow changes of level (vignetting, the light's fall-off) it follows."""
    h, w = smooth.shape
    small = cv2.resize(smooth, (max(w // 8, 8), max(h // 8, 8)), interpolation=cv2.INTER_AREA)
    k = int(BACKGROUND_SHARE * min(small.shape)) | 1
    bg = cv2.medianBlur(small, max(k, 3))
    return cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float32)


def _regions_of(mask: np.ndarray, smooth: np.ndarray) -> list[PlateRegion]:
    """The connected areas of ``mask`` that are neither specks nor the table."""
    h, w = mask.shape
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, 8, cv2.CV_32S)
    border_labels = _border_pixels(labels)
    border_count = np.bincount(border_labels, minlength=n)
    out = []
    for lb in range(1, n):
        area = int(stats[lb, cv2.CC_STAT_AREA])
        border_share = float(border_count[lb]) / len(border_labels)
        if area < MIN_AREA_SHARE * h * w or area > TABLE_AREA_SHARE * h * w or border_share > TABLE_BORDER_SHARE:
            continue
        region = (labels == lb).astype(np.uint8)
        level = float(_fit.fast_median(smooth[region > 0]))
        out.append(PlateRegion(region, level, area, border_share))
    return out
