"""The third-chance seam search: a hairline gap, too thin for the half-resolution ridge map.

The main search (:func:`.seam._find_seam`) looks for the seam at half resolution: a dark line
1-2 px wide (a 0.2-0.5 mm hairline gap seen from 400-800 mm) loses most of its depth in the
pyramid step (the pyrDown kernel spreads it over ~3 px), and what is left lies below the
threshold the table's texture and deeper lines (slots, holes, a plate's outline) set. The
second-chance search (:mod:`.relative_seam`) works on the same half-resolution map. Random
cells, dev seeds 1000-1299: of the 76 qualified images refused "no seam", the half-resolution
ridge on the true seam was 3-15 grey deep on the hairline ones, below thresholds of 15-83.

Run only where both searches find no line (any joint but tee: a tee's analysis runs the
full-resolution pass itself), this search takes the dark lines of the full-resolution
thin-line map (:func:`.seam._find_thin_seam`'s: a small structuring element, the threshold
against the map's own noise), scores them by the main search's rules (long, thin, deeper than
the map's noise, not running out of the view at both ends, not one of a periodic row), and
keeps the best whose two sides lie on the workpiece - off the table's level along most of its
length (the rule of :mod:`.relative_seam`), where the view tells the table from the workpiece
(the table's level holds most of the image border). Either polarity: the thin pass's own choice
weighs the lines by the brightness beside them, which takes a clamp's edge on a bright plate, or
a streak on a bright table, over a hairline between darker plates (dev seed 1042: a clamp's
lower edge, located 41 px from the SWP, confidently). A plate's end wall seen edge-on, a wire
or a slot on the table have the table on one side or both.

Answers on a seam between plates darker than the table are refused as the relative search's
are (:func:`.relative_seam.weigh_dark_plate_end`): the end stages take such a plate's end face
for its top edge whichever search found the seam.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import VisionSettings
from . import relative_seam as _relative_seam
from . import seam as _seam
from . import seam_on_table as _seam_on_table

#: How many of the best-scored thin lines are weighed (as the relative search: relative_seam.POOL)
POOL = 5


@dataclass
class HairlineSeam:
    """The hairline search's seam (None: none kept, ``reason`` says why), the half width of its
    line, and the levels beside it and of the table (on the first pass's closing)."""

    seam: _seam._Seam | None
    reason: str
    half_width: float = 0.0
    side_level: float = 0.0
    table_level: float = 0.0

    @property
    def plates_darker(self) -> bool:
        """The plates beside the seam are darker than the table (dark plates on a bright table:
        :func:`.relative_seam.weigh_dark_plate_end` applies)."""
        return self.seam is not None and self.side_level < self.table_level


def find_hairline_seam(grey: np.ndarray, settings: VisionSettings,
                       maps: "_seam.LineMaps | None" = None) -> HairlineSeam:
    """The seam as a hairline found at full resolution with the workpiece on both sides (module
    docstring); ``maps``: the image's line maps (the thin-line pass's map is kept there)."""
    lines = maps.at(grey, settings, 1) if maps is not None else _seam._line_map(grey, settings, 1)
    comps = lines.comps
    if comps is None:
        return HairlineSeam(None, "no seam: no dark line in the image")
    # (the table's level on the first pass's closing, as the relative search tells it: the thin
    # pass's small element leaves a holed or slotted table's texture in its closing)
    half = maps.at(grey, settings, 2) if maps is not None else None
    rm = half.rm if half is not None else _seam._ridge_map(grey, settings, 2)
    table = _relative_seam.table_on_half_closing(rm, half)
    if table.border_at_table() < _seam_on_table.TABLE_BORDER_HOLD:
        return HairlineSeam(None, "no seam: the view does not tell the table from the workpiece")
    score = _seam._component_scores(comps, lines.rm, grey, settings, 1, _seam.SECOND_PASS_DEPTH_MAD, 0)
    top = np.argsort(-score, kind="stable")[:POOL]
    best = _relative_seam._best_on_workpiece(comps, top[score[top] > 0], table)
    if best is None:
        return HairlineSeam(None, "no seam: no thin line with the workpiece on both sides")
    pts, wts = _seam._seam_pixels(comps, lines.pix, best.label, lines.rm.half, 1)
    seam, why = _seam._component_seam(comps, lines.pix, best.label, pts, wts, lines.rm.ridge, settings, 1)
    if seam is None:
        return HairlineSeam(None, why)
    if seam.closed:   # (a closed seam has its own search: the main one's ellipse)
        return HairlineSeam(None, "no seam: the thin line found is closed", seam.half_width)
    return HairlineSeam(seam, "", seam.half_width, best.side_level, best.table_level)


def joints_to_infer(joints: tuple[str, ...], hairline: bool) -> tuple[str, ...]:
    """The joints auto mode re-analyses a refused view as (``joints``), without the lap when the
    view's seam is a hairline (``hairline``): the lap inference reads a step between the plates'
    top edges at the seam's end, and butt plates whose ends are staggered show the same step
    beside their hairline gap (dev seed 1135: a 0.43 mm gap, plate ends staggered, analysed as a
    lap 6 px from the SWP, confidently). A lap declared in ``vision.joint`` is analysed as one."""
    return tuple(j for j in joints if not (hairline and j == "lap"))
