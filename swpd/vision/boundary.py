"""Edge maps for the workpiece boundary when the crisp Canny edges at fixed thresholds miss it.

The paper's step 1 is Canny at fixed thresholds (``vision.canny_low`` / ``canny_high``) after a
1 px blur: right for a sharp plate edge with good contrast. A defocused or rounded edge, a
dark frame or a plate barely darker than the table is a gradient *ramp* whose peak stays below
the fixed thresholds, so no boundary is found at the seam end. The second chance here: the
region around the seam end, blurred to the ramp's scale (a few sigmas), with hysteresis
thresholds taken from that region's own gradient statistics. Only the edge map changes; the boundary found from it
goes through every fit and confidence test a crisp one does.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: Half size (px) of the region around the seam end whose edges are found again (the end
#: step's boundary search looks 48 px around the end)
END_REGION_PX = 64
#: Blur scales (px) of the second-chance edge maps, tried in order: soft edges (defocus, a
#: rounded plate edge ~4-8 px wide) and very soft ones
SOFT_EDGE_SIGMAS = (2.0, 3.5)
#: The high hysteresis threshold is this many times the region's median gradient (what noise
#: and texture make of it: a region around a seam end is mostly plate and table; its high
#: percentiles belong to the seam's own band edges and highlights, which set a threshold above
#: a defocused boundary's ramp - outside rendered case_007: p99-based 41, the ramp ~28)...
AUTO_HIGH_MEDIANS = 4.0
#: ... the low one this share of the high one (Canny's usual 2:5)
AUTO_LOW_RATIO = 0.4
#: ... and never below this (Canny's L2 gradient of the blurred image; sensor noise alone)
AUTO_MIN_HIGH = 8.0


@dataclass(frozen=True)
class EdgeScale:
    """One second-chance edge map's blur and hysteresis thresholds."""

    sigma: float
    low: float
    high: float


def auto_scale(roi: np.ndarray, sigma: float) -> EdgeScale:
    """The thresholds for ``roi`` (uint8) blurred by ``sigma``, from its gradient statistics."""
    return _blurred_scale(cv2.GaussianBlur(roi, (0, 0), sigma), sigma)


def _blurred_scale(blurred: np.ndarray, sigma: float) -> EdgeScale:
    """:func:`auto_scale` of the region already blurred by ``sigma``."""
    gx = cv2.Sobel(blurred, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(blurred, cv2.CV_32F, 0, 1, ksize=3)
    mag = cv2.magnitude(gx, gy)
    high = max(AUTO_HIGH_MEDIANS * float(np.median(mag)), AUTO_MIN_HIGH)
    return EdgeScale(sigma, AUTO_LOW_RATIO * high, high)


def soft_edge_map(grey: np.ndarray, box: tuple[int, int, int, int], sigma: float) -> tuple[np.ndarray, EdgeScale]:
    """A full-frame edge map (zeros outside ``box`` = x0, y0, x1, y1) of the ramps at ``sigma``."""
    x0, y0, x1, y1 = box
    roi = grey[y0:y1, x0:x1]
    blurred = cv2.GaussianBlur(roi, (0, 0), sigma)  # (once: the thresholds and the edges both use it)
    scale = _blurred_scale(blurred, sigma)
    h, w = grey.shape
    roi_edges = cv2.Canny(blurred, scale.low, scale.high, L2gradient=True)
    # (zeros around the region written by the border fill: no memset of the whole frame first)
    return cv2.copyMakeBorder(roi_edges, y0, h - y1, x0, w - x1, cv2.BORDER_CONSTANT, value=0), scale
