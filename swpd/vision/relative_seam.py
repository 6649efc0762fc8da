"""The second-chance seam search: a dark line's depth as a share of the level beside it.

The main search (:func:`.seam._find_seam`) thresholds the ridge map in grey levels against the
whole view: the larger of its noise (median and MAD over the image) and 0.3 x its deepest
line, then wants a component's mean depth 6 MADs above the median. A seam's depth is at most
its plates' level: between dark plates on a bright table (random cells, dev seeds 1000-1299:
plates of grey 25-100 beside a table of 120-230) the seam is 10-45 grey deep, while the
table's slots and holes, the plates' outline against the table and the bright table's texture
set that threshold to 20-75 grey and the depth rule to 25-110. Of the 127 qualified images
refused "no seam" there (89 of them dark plates on a bright table), the seam's ridge is below
the threshold in 80 (57 of them set by 0.3 x the deepest line), its component fails the depth
rule in 39, a shape rule alone in 6, and 2 lose to other lines.

A surface's grey is its reflectance times the light: a dark line's depth as a share of the
closing (the level the line is cut into) does not depend on the plate's level. Run only when
the main search finds no line, this search thresholds that relative ridge map against its own
noise (its pixels at least MIN_GREY_DEPTH deep in grey too), scores the components as the main
search does (long, thin, clearly deeper than the texture - DEPTH_MAD -, not running out of the
image at both ends, not one of a periodic row), and keeps a candidate only when the view tells
the workpiece from the table (:mod:`.plate_region`: the table's level holds most of the image
border) and both its sides lie off the table's level, on the workpiece, along most of its
length. The brightness weighing of the main search (bright plate on both sides) is not used:
it is what makes dark plates lose. On the dev seeds this finds the seam in 49 of the 127
images, another line in 10 (a tee's web face, a lap's edge: all between dark plates).

Answers on such seams between plates darker than the table are refused (DARK_PLATE_END): the
end stages take such a plate's end face for its top edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..config import VisionSettings
from . import fit as _fit
from . import plate_region as _plate_region
from . import seam as _seam
from . import seam_on_table as _seam_on_table

#: The relative ridge map is stored in uint8 at this many levels per unit depth share
RELATIVE_SCALE = 255.0
#: The closing is taken no darker than this (grey) when a depth is divided by it: in a nearly
#: black area the sensor's noise alone would make deep "lines"
MIN_LEVEL = 16.0
#: ... and a pixel of a line is this many grey levels deeper than the grey ridge map's median
#: (the main search's least step above it)
MIN_GREY_DEPTH = 5.0
#: Both sides of a kept candidate lie off the table's level (on the workpiece) at this share of
#: its points and more (a seam's sides are plate everywhere but at its ends)
ON_WORKPIECE_SHARE = 0.8
#: A candidate's mean relative depth exceeds the map's median by this many MADs (the main
#: search: 6; its ranked retries 4, seam_retry.RETRY_DEPTH_MAD)
DEPTH_MAD = 4.0
#: How many of the best-scored candidates are weighed
POOL = 5


@dataclass
class RelativeRidge:
    """The relative ridge map (:class:`.seam._RidgeMap`, depth shares x RELATIVE_SCALE), the
    grey-level map it was made from (the seam's weights
    and depth are grey levels, as the main search's) and the table's level on the closing."""

    relative: _seam._RidgeMap
    grey_ridge: np.ndarray
    table: _plate_region.TableLevel


def table_on_half_closing(rm: "_seam._RidgeMap", line_map: "_seam._LineMap | None" = None) -> _plate_region.TableLevel:
    """The table's level on the closing of the first pass's ridge map ``rm`` (half resolution):
    the one the main search's table-line veto measured, when ``line_map`` (rm's) kept it."""
    if line_map is not None:
        return line_map.closing_table.table
    return _plate_region.table_level(_seam_on_table.coarse_closing(rm.half, rm.ridge, 2))


def relative_ridge_map(grey: np.ndarray, settings: VisionSettings,
                       maps: "_seam.LineMaps | None" = None) -> RelativeRidge:
    """The first pass's ridge map (half resolution) as a share of its closing, thresholded
    against its own noise (no share of its deepest line: that is a slot's or a hole's). (Its
    noise measured over the workpiece alone - off the table's level - was tried: 2 more seams
    found on the dev seeds, 5 more other lines, 4 of them beside bright plates.)"""
    line_map = maps.at(grey, settings, 2) if maps is not None else None
    rm = line_map.rm if line_map is not None else _seam._ridge_map(grey, settings, 2)
    closing = cv2.add(rm.half, rm.ridge)
    share = rm.ridge.astype(np.float32) / np.maximum(closing.astype(np.float32), MIN_LEVEL)
    rel = np.clip(share * RELATIVE_SCALE + 0.5, 0, 255).astype(np.uint8)
    # (its noise over the whole map, before the cut below: after it most pixels are 0)
    sub = rel[::4, ::4].astype(np.float32)
    med = float(_fit.fast_median(sub))
    mad = float(_fit.fast_median(np.abs(sub - med))) * 1.4826 + 0.5
    thr = max(med + 5.0, med + 3.0 * mad)
    # a line's pixels are MIN_GREY_DEPTH deep in grey too: the sensor's noise is no share of the
    # level, deep relative to a dark plate's, and the seam's component took in its blurred flanks
    rel[rm.ridge < rm.med + MIN_GREY_DEPTH] = 0
    # (the map is not cut to the workpiece's pixels, off the table's level: a slot's pieces beside
    # the plates then no longer run out of the view, and 11 more other lines were found on the dev
    # seeds, 3 beside bright plates)
    table = table_on_half_closing(rm, line_map)
    return RelativeRidge(_seam._RidgeMap(rm.half, rel, med, mad, thr, float(rel.max())), rm.ridge, table)


@dataclass
class RelativeSeam:
    """The second-chance search's seam (None: none found, ``reason`` says so), and the levels on
    the closing beside it and of the table."""

    seam: _seam._Seam | None
    reason: str
    side_level: float = 0.0
    table_level: float = 0.0

    @property
    def plates_darker(self) -> bool:
        """The plates beside the seam are darker than the table (dark plates on a bright table)."""
        return self.seam is not None and self.side_level < self.table_level


@dataclass
class _Candidate:
    label: int
    side_level: float  # the median level of the closing beside the line (both sides)
    table_level: float


def find_relative_seam(grey: np.ndarray, settings: VisionSettings,
                       maps: "_seam.LineMaps | None" = None, pool: int | None = POOL) -> RelativeSeam:
    """The seam as the best long, thin line deep relative to its closing with the workpiece on
    both sides (module docstring); ``maps``: the image's line maps (the main search's ridge map
    is this one's start); ``pool``: how many of the best-scored lines are weighed (None: all of
    them, the best with the workpiece on both sides whatever its rank)."""
    none = RelativeSeam(None, "no seam: no long thin dark line in the image (nor one deep against the level beside it)")
    rr = relative_ridge_map(grey, settings, maps)
    rm = rr.relative
    # (the view must tell the table's level - it holds most of the image border - for the
    # candidates' sides to be told from it)
    if rm.rmax < 8.0 or rr.table.border_at_table() < _seam_on_table.TABLE_BORDER_HOLD:
        return none
    pix = _seam._coherent_pixels(rm.ridge, rm.thr)
    comps = _seam._components(rm.ridge, pix, 2) if pix is not None else None
    if comps is None:
        return none
    score = _seam._component_scores(comps, rm, grey, settings, 2, DEPTH_MAD, 0)
    top = np.argsort(-score)[:pool]
    top = top[score[top] > 0]
    if not len(top):
        return none
    best = _best_on_workpiece(comps, top, rr.table)
    if best is None:
        return none
    pts, _ = _seam._seam_pixels(comps, pix, best.label, rm.half, 2)
    # (grey-level weights and depth: the end stages compare the seam's depth with grey steps)
    hy = np.clip(np.round(pts[:, 1] / 2).astype(np.intp), 0, rm.half.shape[0] - 1)
    hx = np.clip(np.round(pts[:, 0] / 2).astype(np.intp), 0, rm.half.shape[1] - 1)
    wts = rr.grey_ridge[hy, hx].astype(np.float64)
    seam, why = _seam._component_seam(comps, pix, best.label, pts, wts, rm.ridge, settings, 2)
    return RelativeSeam(seam, why, best.side_level, best.table_level)


def _best_on_workpiece(comps, top: np.ndarray, table: _plate_region.TableLevel) -> _Candidate | None:
    """The best of the candidates ``top`` (best first) whose two sides lie off the ``table``'s
    level; None when none does."""
    for lb in (int(v) for v in top):
        share, level = _sides_on_workpiece(comps, lb, table)
        if share >= ON_WORKPIECE_SHARE:
            return _Candidate(lb, level, table.level)
    return None


def _sides_on_workpiece(comps, lb: int, table: _plate_region.TableLevel) -> tuple[float, float]:
    """The share of component ``lb``'s pixels whose two sides, across its main axis, both lie off
    the table's level (:func:`.seam_on_table.side_levels`), and the sides' median level."""
    side_a, side_b = _seam_on_table.side_levels(comps, lb, table)
    both = ~table.at_table(side_a) & ~table.at_table(side_b)
    if not len(both):
        return 0.0, 0.0
    return float(both.mean()), float(_fit.fast_median(np.concatenate([side_a, side_b]).astype(np.float32)))


#: The factor of an answer on a seam this search found between plates darker than the table.
#: Such a plate's end face, seen beside its top, is about as dark as the top: the end stages put
#: the SWP on the face's outer edge against the table, 2.5-5.5 px beyond the plate's top edge, as
#: confidently as they put it right (random dev seeds 1000-1299: 7 of 13 answers 2.5-5.5 px off
#: at confidence 0.55-0.94, the 6 others within 1.1 px at 0.60-0.99; the same on the plate-region
#: search tried before). Below any sensible vision.min_confidence: refused, and named.
DARK_PLATE_END = 0.3


def weigh_dark_plate_end(det, found: RelativeSeam, min_confidence: float,
                         found_as: str = "only against its plates' own level") -> None:
    """An answer (``det``, an :class:`~swpd.vision.swp.ImageDetection`) on ``found``'s seam
    between plates darker than the table gets the ``dark_plate_end`` factor (DARK_PLATE_END);
    ``found_as`` says in a refusal's reason how the fallback search found the seam."""
    if not det.ok or not found.plates_darker:
        return
    det.factors["dark_plate_end"] = DARK_PLATE_END
    det.confidence = float(np.clip(det.confidence * DARK_PLATE_END, 0, 1))
    det.ok = det.confidence >= min_confidence
    if not det.ok:
        det.reason = (f"low confidence ({det.confidence:.2f}): dark_plate_end; the seam was found {found_as}, "
                      f"between plates darker than the table: their end face cannot be told "
                      f"from their top edge")
