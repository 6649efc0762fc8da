"""The third-chance seam search: a hairline gap, too thin for the half-resolution ridge map.

The main search (:func:`.seam._find_seam`) looks for the seam at half resolution: a dark line
1-2 px wide (a 0.2-0.5 mm hairline gap seen from 400-800 mm) loses most of its depth in the
pyramid step (the pyrDown kernel spreads it over ~3 px), and what is left lies below the
threshold the table's texture and deeper lines (slots, holes, a plate's outline) set. The
second-chance search (:mod:`.relative_seam`) works on the same half-resolution map. Random
cells, dev seeds 1000-1299: of the 76 qualified images refused "no seam", the half-resolution
ridge on the true seam was 3-15 grey deep on the hairline ones, below thresholds of 15-83.

Run only where both searches find no line (any joint but tee: a tee's analysis runs the
full-resolution pass itself), this search is the full-resolution thin-line pass of
:func:`.seam._find_thin_seam` (a small structuring element, the threshold against the map's
own noise, the component rules, the bright-hull weighing and the table-line veto of the main
search), and keeps its line only when

- it is a hairline: its mask's half width is at most HAIRLINE_HALF_WIDTH_PX (~2.6 px wide).
  A wider line keeps its depth at half resolution: the first pass saw it and refused it (for
  its shape or its depth), and it is not asked again here (a clamp's lower edge seen on a plate,
  1.2 px half width, was taken for the seam and located 41 px from the SWP, dev seed 1042);
- both its sides lie on the workpiece, either polarity: off the table's level along most of
  its length (the rule of :mod:`.relative_seam`, ON_WORKPIECE_SHARE), where the view tells the
  table from the workpiece (the table's level holds most of the image border). A plate's end
  wall seen edge-on, a wire or a slot on the table have the table on one side or both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import VisionSettings
from . import plate_region as _plate_region
from . import relative_seam as _relative_seam
from . import seam as _seam
from . import seam_on_table as _seam_on_table

#: A hairline's half width (px) is at most this (:attr:`.seam._Seam.half_width`, from its mask
#: pixels' count per unit length, at least 0.5: 0.50-0.58 px on the hairline seams the dev seeds'
#: thin pass found; a clamp's edge it found instead, answered 41 px off, 1.19 px)
HAIRLINE_HALF_WIDTH_PX = 0.8
#: The sides are sampled this far (full-resolution px) across the line, at most this many points
SIDE_OFFSET_PX = 8.0
SIDE_SAMPLES = 200


@dataclass
class HairlineSeam:
    """The hairline search's seam (None: none kept, ``reason`` says why), the half width of the
    thin pass's line and the share of its points with the workpiece on both sides."""

    seam: _seam._Seam | None
    reason: str
    half_width: float = 0.0
    on_workpiece: float = 0.0


def find_hairline_seam(grey: np.ndarray, settings: VisionSettings,
                       maps: "_seam.LineMaps | None" = None) -> HairlineSeam:
    """The seam as a hairline found at full resolution with the workpiece on both sides (module
    docstring); ``maps``: the image's line maps (the thin-line pass's map is kept there)."""
    seam, why = _seam._find_thin_seam(grey, settings, maps)
    if seam is None:
        return HairlineSeam(None, why)
    if seam.closed or seam.half_width > HAIRLINE_HALF_WIDTH_PX:
        return HairlineSeam(None, "no seam: the thin line found is no hairline", seam.half_width)
    # (the table's level on the first pass's closing, as the relative search tells it: the thin
    # pass's small element leaves a holed or slotted table's texture in its closing)
    rm = maps.at(grey, settings, 2).rm if maps is not None else _seam._ridge_map(grey, settings, 2)
    table = _plate_region.table_level(_seam_on_table.coarse_closing(rm.half, rm.ridge, 2))
    if table.border_at_table() < _seam_on_table.TABLE_BORDER_HOLD:
        return HairlineSeam(None, "no seam: the view does not tell the table from the workpiece", seam.half_width)
    share = workpiece_sides_share(seam, table)
    if share < _relative_seam.ON_WORKPIECE_SHARE:
        return HairlineSeam(None, "no seam: the thin line found has the table beside it", seam.half_width, share)
    return HairlineSeam(seam, "", seam.half_width, share)


def workpiece_sides_share(seam: _seam._Seam, table: _plate_region.TableLevel) -> float:
    """The share of points along ``seam`` (between its ends) whose two sides, SIDE_OFFSET_PX
    across the curve, both lie off ``table``'s level (on its smoothed closing at
    :data:`.seam_on_table.CLOSING_SCALE`)."""
    s = np.linspace(seam.s_lo, seam.s_hi, SIDE_SAMPLES)
    pts = seam.curve.point_at(s)
    tangent = np.gradient(pts, axis=0)
    tangent /= np.maximum(np.hypot(tangent[:, 0], tangent[:, 1]), 1e-9)[:, None]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    scale = _seam_on_table.CLOSING_SCALE
    hh, ww = table.smooth.shape
    on_workpiece = np.ones(len(s), bool)
    for sgn in (-1.0, 1.0):
        q = (pts + sgn * SIDE_OFFSET_PX * normal) / scale
        qx = np.clip(np.rint(q[:, 0]), 0, ww - 1).astype(np.intp)
        qy = np.clip(np.rint(q[:, 1]), 0, hh - 1).astype(np.intp)
        on_workpiece &= ~table.at_table(table.smooth[qy, qx])
    return float(on_workpiece.mean())


def joints_to_infer(joints: tuple[str, ...], hairline: bool) -> tuple[str, ...]:
    """The joints auto mode re-analyses a refused view as (``joints``), without the lap when the
    view's seam is a hairline (``hairline``): the lap inference reads a step between the plates'
    top edges at the seam's end, and butt plates whose ends are staggered show the same step
    beside their hairline gap (dev seed 1135: a 0.43 mm gap, plate ends staggered, analysed as a
    lap 6 px from the SWP, confidently). A lap declared in ``vision.joint`` is analysed as one."""
    return tuple(j for j in joints if not (hairline and j == "lap"))
