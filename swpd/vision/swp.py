"""The coarse-to-fine detection of the start (and end) welding position in one image.

Paper: Chen et al., "The autonomous detection and guiding of start welding position for arc
welding robot", Industrial Robot 37/1 (2010), sections 2.2, 3.1 and 3.2 (Figure 4):

1. Edges (Canny) of the whole image; the seam and the workpiece boundary told apart.
2. Coarse step: least-squares polynomials (eq. 1) of the two seam edges and of the boundary; their
   two intersections; the midpoint is the initial SWP (the red asterisk of Figures 5 and 6).
3. Fine step: an M x N window around the initial SWP (``window_width`` x ``window_height``). In
   the recognised edge image the triangle-angle corner detector (eq. 2, 3) finds the two corners
   formed by the seam edges and the boundary; when the edges are broken near the SWP by more
   than ``max_gap_px``, the grey window is used instead with the SUSAN detector (source "grey").
   The SWP is the midpoint of the two corners (the blue dot).
4. Beyond the paper - sub-pixel refinement: in the window, a blurred dark-band model is fitted to
   the seam's pixels (its two edges, so the result is not biased when the plates differ in
   brightness) and a blurred (double) step to the boundary's pixels on each side of the seam (the
   first step, nearest the plate, is the top edge; a side wall seen below it is the second). The
   two seam edges meet the top edge in the two corners; their midpoint is the SWP. When the two
   edges do not separate, the band model still gives the centre line of the dark ridge.

The SWP is the seam end with the bigger image x (paper section 2.2); the other end is the end
welding position (EWP), found the same way. A closed seam has no boundary end: the SWP is the
seam point nearest a reference point (the image centre by default - the paper's rule for the
left image); :func:`detect_pair` finds the right image's match on the epipolar line.

Confidence (0..1) is the product of independent factors, each 1 when all is well:

- ``fit``: residual RMS of the sub-pixel fits relative to the seam's and boundary's contrast
  (a wrong model -> lower), ``exp(-(r/contrast / k)^2)`` per fit (k = 0.18 for the seam band,
  0.12 for the boundary steps), their geometric mean; r is the part of the RMS the image's
  noise does not explain (:mod:`.confidence`; a lap / tee's: the band's and the lower plate's);
- ``soft_boundary`` (0.8, present only then): the boundary was found on a second-chance edge
  map of gradient ramps (:mod:`.boundary`: defocus, rounded edges, low contrast);
- ``contrast``: the seam's depth and the boundary's step against the image noise;
- ``agree``: the fine (pixel-level corner) result and the sub-pixel result agree (a lap / tee:
  less half the plates' step, which the paper's corner midpoint lies off the lower plate's SWP
  by construction), and the final SWP lies well inside the window around the coarse one
  (coarse/fine agreement);
- ``corners``: both corners found by the paper's detector (one: 0.85, none: 0.7);
- ``symmetry``: the two corners straddle the seam centre line at its width;
- ``saturation``: share of saturated pixels near the SWP (reflective material), 1 - 4x share;
- ``boundary``: the top edge was fitted on both sides of the seam (one side only: 0.7; both,
  though the coarse search saw one: BOUNDARY_COARSE_ONE_SIDE);
- ``occlusion``: the boundary edge ends at the plate's corners (a plate edge) rather than
  running on over the table (an occluder's silhouette across the seam): 1 down to 0.05. Only
  an edge *on* the boundary line past the corner counts, so an occluder elsewhere (a conduit
  passing near the plate's far corner) does not refuse a clear SWP;
- ``band`` (safety): 0.05 when the two plates' top edges, fitted on each side of the seam, are
  offset along it by more than STEP_JOG_PX (a lap's upper plate or a tee's web stands above
  the lower plate) at the SWP or at the seam's other end (the EWP), 0.1 when a narrow band
  has one clean and one soft edge (a step face beside the crevice), 0.05 when the band is
  wider than 2 x ``max_seam_width_px``; these are bands whose centre is not the seam's,
  refused rather than reported biased (as a butt / V joint; see lap and tee below). As a lap
  the band factor is 0.05 when no step shows at either end;
- ``shoulder`` (lap): the crevice's fitted width over the blur (a crevice narrower than the
  blur is a doubtful split of crevice and face), 0.1..1, 0.3 when the face hits its bound;
- ``flange`` (tee): present when no crisp edge tells the flange's side and the fits' choice
  is not the brighter side (which is then taken): exp(-(d / TEE_SIDE_SCALE_PX)^2), d = how
  far apart the two sides' top edges meet the crevice (the cost of the wrong choice).

A detection is ``ok`` when a SWP was located and its confidence reaches ``min_confidence``;
``reason`` then names the weakest factor when it is below 0.8, otherwise it is empty.

Lap and tee joints (paper Figure 2, types L and T). The SWP of both is where the crevice's
centre line meets the lower plate's (the flange's) top edge, which runs on under the crevice;
the other side's "boundary" belongs to the step (the upper plate's end, displaced along the
seam by the step's height; the web's end edge, which runs up the web) and is not used
(:func:`_stepped_swp`).

- Lap: the upper plate's face beside the crevice is as narrow as the crevice (1.5-2 px each
  at 660 mm), so the dark band is crevice + face and its centre lies ~0.5 px towards the
  face. A crevice | face | upper plate profile (:func:`fit.fit_shoulder_profile`, six starts,
  grey levels bounded to what is physical) is fitted over 44 px of the seam ending before
  the boundary; the lower plate is on the side of the band's sharper edge (the face makes
  the other a two-step staircase). The lower plate's top edge line is fitted over
  LAP_TOP_EDGE_ACROSS_PX beside the band (twice a butt joint's): the SWP rests on that one
  line, its slope extrapolated to the crevice. The joint must show itself: the plates' top
  edges step by more than STEP_JOG_PX at the SWP or at the seam's other end, else the lap is
  refused.
- Tee: the web's face is wide (~20 px) and much darker than the flange here, so the
  crevice's ridge (its depth below the darker side) is faint, at half resolution the face
  itself or the flange's end wall is taken for the seam. :func:`_find_thin_seam` looks at
  full resolution with a small structuring element, a lower depth threshold, only among
  lines well inside the convex hull of the bright (plate) areas (an end wall lies on the
  hull's outline), and extends the line's ends through the ridge mask. The band model's two
  edges are then the crevice's own. The joint must show itself: a wide surface of its own
  level on both sides of the crevice (flange, web face), clearly different
  (:func:`_web_face_beside`), else the tee is refused.

``vision.joint``: ``lap`` / ``tee`` analyse as that joint only; ``butt`` / ``v-groove`` never
try them (a stepped band is refused: the ``band`` factor); ``auto`` analyses as a butt / V
joint and, when that is refused for a stepped band, as a lap, or when it finds no seam or no
boundary, as a tee - kept only when that analysis succeeds, with ``joint`` set and the reason
saying so. :func:`detect_pair` then analyses the other image as the same joint.

With ``vision.joint`` butt or v-groove declared, the plates' top edges may step at the SWP by
up to BUTT_MAX_JOG_PX (staggered plate ends, a tab): each corner is its own plate's.
Second chances, taken only when the first attempt found no boundary at the SWP end and kept
only when they give a confident end: the seam followed on past where its ridge component
stops (:mod:`.seam_end`), then across a tack weld to the open seam beyond it (:mod:`.tack_end`;
the band's fit leaves the tack out), then the soft edge maps, then a one-sided end (one plate ends on a
soft ramp, the other runs on: :mod:`.one_sided`; not for a lap or tee). A dark line running out of the frame at both
ends (a fixture slot) is never the seam; when the best line has no boundary at its end (or a
covered one: a slot under a plate, :mod:`.occlusion`), the next-ranked lines wholly in view are
tried (:mod:`.seam_retry`); when the main search finds no line at all (dark plates on a bright
table: the table's slots set its threshold), the line deep relative to the level beside it,
with the workpiece on both sides (:mod:`.relative_seam`). A plate's top edge too faint to
measure a step against (``faint_edge``, :mod:`.faint_edge`) is replaced by the other plate's
line; only a pair's other view, seeing both
edges meet at the seam, makes such a view confident. A dark band that runs on from the located
end to the image border is a line leaving the frame, not a seam end (:mod:`.band_run_on`).
A SWP short of where the plates' grey, along the seam, gets half way to the table's is not at
the plates' end (a long ramp, an end face before the drop: :mod:`.end_profile`).
``vision.swp_end`` in-view: when the larger-x end runs
out of the image, the one end in view is the SWP.

Stages: :mod:`.seam` (seam finding), :mod:`.end` (one seam end: coarse, fine, sub-pixel),
:mod:`.stepped` (lap and tee geometry), :mod:`.occlusion`, :mod:`.confidence`, :mod:`.boundary`,
:mod:`.seam_end`, :mod:`.tack_end`, :mod:`.plate_corner` (a small plate's corners inside the
boundary search's corridor), :mod:`.one_sided`; this module: the detection record, closed seams, the entry points.

A seam end (its point or a corner) within END_BORDER_MARGIN_PX of the image border is not
located: the plate's edge there runs out of the frame (no EWP is reported; a SWP there is
refused with that reason).

Known limits (bench/bench_detect.py measures them): a lap seen from the side of its upper
plate (the face hidden) and a tee whose web face is as bright as the flange are not covered
by the bench scenes (the second is found only as a declared tee whose two views agree,
:mod:`.bright_web`; its ``flange`` factor refuses the doubtful views); a tee's thin-line pass
costs ~10 ms more.
A plate's end face seen edge-on beside the SWP (a dark strip along the boundary) can join the
seam's ridge component; the component is then split where its direction jumps and the part with
plate on both sides is kept (:func:`_seam_part_at_bend`). A tee view where the thin-line pass
misses the crevice and the web's whole face is taken for the seam is refused ("no workpiece
boundary found"; 1 of 394 bench views).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from ..config import VisionSettings
from . import boundary as _boundary
from . import bright_web as _bright_web
from . import confidence as _conf
from . import edges as _edges
from . import faint_edge as _faint_edge
from . import seam_retry as _seam_retry
from . import fit as _fit
from . import joint_evidence as _joint_evidence
from . import one_sided as _one_sided
from . import relative_seam as _relative_seam
from . import hairline_seam as _hairline_seam
from . import seam_end as _seam_end
from . import seam_resumes as _seam_resumes
from . import end_profile as _end_profile
from . import tack_end as _tack_end
from . import shallow_tack as _shallow_tack
from . import tack_at_plate_end as _tack_at_plate_end
from .seam import (  # noqa: F401 (the seam stage's names, used here and by the tests)
    BEND_DEG,
    FIRST_PASS_DEPTH_MAD,
    LineMaps,
    SECOND_PASS_DEPTH_MAD,
    SECOND_PASS_SE_PX,
    _extend_end,
    _find_seam,
    _find_seam_at,
    _find_thin_seam,
    _inside_workpiece,
    _Seam,
    _seam_part_at_bend,
)
from .end import (  # noqa: F401 (the end step's names, used here and by the tests)
    BUTT_MAX_JOG_PX,
    END_BORDER_MARGIN_PX,
    STEP_JOG_PX,
    _End,
    _end_curve,
    _locate_end,
    _noise_sigma_patch,
    _refine_end,
)
from .frames import _local, _pixels_box
from .occlusion import LOCAL_OCCLUSION_TEST, OCCLUSION_WALK_PX, _boundary_ends_at_plate  # noqa: F401

__all__ = ["ImageDetection", "detect_swp", "detect_pair", "analyse"]

@dataclass
class ImageDetection:
    """One image's result; pixels are raw (distorted) image coordinates, OpenCV convention."""

    swp_px: tuple[float, float] | None = None
    initial_px: tuple[float, float] | None = None
    corners_px: list[tuple[float, float]] | None = None
    ewp_px: tuple[float, float] | None = None
    source: str = "edges"
    confidence: float = 0.0
    window: tuple[int, int, int, int] | None = None
    ok: bool = False
    reason: str = ""
    timings_ms: dict = field(default_factory=dict)
    closed: bool = False
    factors: dict = field(default_factory=dict)
    ewp_initial_px: tuple[float, float] | None = None
    pixel_swp_px: tuple[float, float] | None = None  # the paper's pixel-level corner midpoint
    joint: str = ""  # in auto mode, the joint the images showed when it was not a butt / V one ("lap", "tee")
    # the coarse seam centre line, SWP end first, every 2 px (swpd.stereo.seam refines it)
    seam_px: list[tuple[float, float]] | None = None

    def to_json(self) -> dict:
        """The per-image object of the ``swpd detect`` contract (docs/cli.md)."""

        def pt(p):
            return None if p is None else [round(float(p[0]), 3), round(float(p[1]), 3)]

        return {
            "swp_px": pt(self.swp_px),
            "initial_px": pt(self.initial_px),
            "corners_px": None if self.corners_px is None else [pt(c) for c in self.corners_px],
            "ewp_px": pt(self.ewp_px),
            "source": self.source,
            "confidence": round(float(self.confidence), 3),
        }


def _tup(p) -> tuple[float, float] | None:
    return None if p is None else (float(p[0]), float(p[1]))


# ----------------------------------------------------------------------------------------
# Closed seams


def _closed_point(grey_f, seam: _Seam, ref: np.ndarray):
    """The seam point nearest ``ref``: ellipse point, then the band model's centre line."""
    (ex, ey), (ea, eb), ang = seam.ellipse
    th = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    ca, sa = np.cos(np.radians(ang)), np.sin(np.radians(ang))
    px = ex + ea / 2 * np.cos(th) * ca - eb / 2 * np.sin(th) * sa
    py = ey + ea / 2 * np.cos(th) * sa + eb / 2 * np.sin(th) * ca
    pts = np.stack([px, py], 1)
    i = int(np.argmin(np.linalg.norm(pts - ref, axis=1)))
    return _closed_refine(grey_f, seam, pts, i, lambda o, u, nrm, prof: _nearest_on_profile(o, u, nrm, prof, ref))


def _nearest_on_profile(o, u, nrm, prof, ref):
    ss = np.linspace(-8, 8, 161)
    cpts = o + ss[:, None] * u + prof.centre(ss)[:, None] * nrm
    j = int(np.argmin(np.linalg.norm(cpts - ref, axis=1)))
    return float(ss[j])


def _closed_refine(grey_f, seam, pts, i, pick):
    P = pts[i]
    tang = pts[(i + 3) % len(pts)] - pts[(i - 3) % len(pts)]
    u = tang / max(np.linalg.norm(tang), 1e-9)
    nrm = np.array([-u[1], u[0]])
    box = _pixels_box(grey_f.shape, P, 16)
    if box is None:
        return None
    x0, y0, x1, y1, xx, yy = box
    vals = grey_f[y0:y1, x0:x1].ravel().astype(np.float64)
    sg, tu = _local(np.stack([xx, yy], 1), P, u, nrm)
    hw = seam.half_width
    m = (np.abs(sg) <= 10) & (np.abs(tu) <= hw + 6)
    prof = _fit.fit_seam_profile(sg[m], tu[m], vals[m], width0=2 * hw, centre0=0.0, curvature=True)
    if prof is None or not prof.converged:
        return None
    s_star = pick(P, u, nrm, prof)
    c = float(prof.centre(s_star))
    swp = P + s_star * u + c * nrm
    corners = [P + s_star * u + (c - prof.width / 2) * nrm, P + s_star * u + (c + prof.width / 2) * nrm]
    contrast = max(min(prof.level_neg, prof.level_pos) - prof.level_gap, 1e-3)
    fit_q = float(np.clip(np.exp(-((prof.rms / contrast / 0.12) ** 2)) * 1.15, 0, 1))
    noise = _noise_sigma_patch(vals)
    contrast_q = float(np.clip(contrast * max(prof.width, 1.0) / (6 * noise), 0, 1))
    window = (int(x0), int(y0), int(x1 - 1), int(y1 - 1))
    return swp, corners, P, {"fit": fit_q, "contrast": contrast_q}, window, prof, u, nrm


# ----------------------------------------------------------------------------------------
# Public entry points


@dataclass
class Analysis:
    """Everything :func:`analyse` found in one image (for detect_pair and the annotator)."""

    detection: ImageDetection
    grey: np.ndarray | None = None
    seam: _Seam | None = None
    # the plates' top edges' offset along the seam (px) at the SWP end and at the other end
    # (None: not located); an inferred lap's step at the SWP end must show at the other end too
    # (:mod:`.joint_evidence`)
    swp_jog_px: float = 0.0
    ewp_jog_px: float | None = None
    # a lap / tee SWP's fit and agree factors by the strict rules (:mod:`.joint_evidence`)
    strict_factors: dict = field(default_factory=dict)
    # the image's dark-line maps, shared by every seam search in it (:class:`.seam.LineMaps`)
    line_maps: LineMaps | None = None
    # the seam was found only by the hairline search (:mod:`.hairline_seam`)
    hairline: bool = False


#: The second seam pass (vision.joint tee) replaces a doubtful SWP of the first only when it
#: locates the SWP within this many px of it
SECOND_PASS_SAME_SWP_PX = 3.0


def _fail(det: ImageDetection, reason: str, t0: float) -> ImageDetection:
    det.ok = False
    det.reason = reason
    det.timings_ms["total"] = (time.perf_counter() - t0) * 1e3
    return det


def analyse(image: np.ndarray, settings: VisionSettings, reference_px=None,
            line_maps: LineMaps | None = None) -> Analysis:
    """:func:`detect_swp` plus the intermediate results (seam fit, grey image). ``line_maps``:
    those of an earlier analysis of the same image (:class:`.seam.LineMaps`), reused."""
    t0 = time.perf_counter()
    grey = _edges.to_grey(image)  # ValueError for non-images
    if line_maps is None or line_maps.grey is not grey:
        line_maps = LineMaps(grey)
    an = Analysis(ImageDetection(), grey, line_maps=line_maps)
    unusable = _unusable_image(grey)
    if unusable:
        _fail(an.detection, unusable, t0)
        return an
    an = _analyse_joint(an, settings, reference_px, t0)
    if getattr(settings, "joint", "auto") != "auto" or an.detection.ok or an.detection.closed:
        return an
    return _analyse_as_inferred_joint(an, settings, reference_px, t0)


def _unusable_image(grey: np.ndarray) -> str:
    """Why the image holds nothing to analyse (saturated, blank), else ""."""
    probe = grey[::4, ::4]
    if np.count_nonzero(probe >= 254) / probe.size > 0.6:  # = np.mean (an exact count)
        return "saturated image"
    # OpenCV's standard deviation (~5x faster) decides unless it is within 1e-6 of the limit,
    # numpy's then (the two differ by rounding only, ~1e-12 relative)
    std = float(cv2.meanStdDev(probe)[1][0, 0])
    if abs(std - 2.0) < 1e-6:
        std = float(probe.std())
    return "blank image (no contrast)" if std < 2.0 else ""


def _joints_to_infer(d: ImageDetection, min_confidence: float) -> tuple[str, ...]:
    """The joints auto mode looks at a refused view as. A stepped band (the band factor refused
    it: the plates' top edges step at an end, or one band edge is soft) is looked at as a lap; no
    seam or no boundary found (a tee's web face taken for the seam, its crevice too faint) as a
    tee. The lap and tee analyses check their own signature (a step at either end; a wide web
    face), so a butt or V joint refused for other reasons is not turned into one.
    A lap only when the band alone refused it: an occluded or misfitted butt view (other factors
    low too) looked at as a lap could pass (bench_stereo: an occluded S-curve view, 7 px off at
    confidence 0.70); the lap views' other factors are >= 0.79 on the bench."""
    others = math.prod(v for k, v in d.factors.items() if k != "band")
    if d.factors.get("band", 1.0) < 0.5:
        return ("lap", "tee") if others >= min_confidence else ("tee",)
    return ("tee",) if d.swp_px is None else ()


def _analyse_as_inferred_joint(an: Analysis, settings: VisionSettings, reference_px, t0: float) -> Analysis:
    """Auto mode, the view refused as the joint it was taken for: the images tell the joint
    (:func:`_joints_to_infer`); the first inferred joint found confidently, else ``an``."""
    d = an.detection
    for alt in _hairline_seam.joints_to_infer(_joints_to_infer(d, settings.min_confidence), an.hairline):
        fresh = Analysis(ImageDetection(timings_ms=dict(d.timings_ms)), an.grey, line_maps=an.line_maps)
        an_alt = _analyse_joint(fresh, replace(settings, joint=alt), reference_px, t0)
        if an_alt.detection.ok and _joint_evidence.inferred_confident(
                an_alt.detection.confidence, an_alt.detection.factors, an_alt.strict_factors, settings.min_confidence):
            lap = _joint_evidence.lap_step_evidence(an_alt.swp_jog_px, an_alt.ewp_jog_px, STEP_JOG_PX)
            if alt != "lap" or lap.shown:
                break
            # (refused, and no tee tried: the step was there, it is the joint that is unclear)
            d.reason = f"not analysed as a lap joint: {lap.reason}; {d.reason}"
            return an
    else:
        return an
    an_alt.detection.joint = alt
    sign = "a step between the plates' top edges" if alt == "lap" else "a wide web face beside the crevice"
    note = f"analysed as a {alt} joint ({sign})"
    an_alt.detection.reason = note + (f"; {an_alt.detection.reason}" if an_alt.detection.reason else "")
    return an_alt


def _analyse_joint(an: Analysis, settings: VisionSettings, reference_px, t0: float) -> Analysis:
    """:func:`analyse` for the configured joint: the seam (one or two passes), then its ends."""
    det, grey = an.detection, an.grey
    tm = det.timings_ms
    # A tee's crevice (vision.joint) is a thin line beside the web's face: the thin-line
    # pass goes first there (a tee's crevice is faint at half resolution and the flange's end
    # wall, a dark line ending at the crevice, wins); otherwise it is the second chance.
    first, second = _find_seam, _find_thin_seam
    if getattr(settings, "joint", "auto") == "tee":
        first, second = second, first
    t = time.perf_counter()
    maps = an.line_maps
    seam, why = first(grey, settings, maps)
    tm["seam"] = (time.perf_counter() - t) * 1e3
    if seam is not None:
        an = _analyse_seam(an, seam, settings, reference_px, t0)
        if an.detection.ok:
            return an
        if _seam_retry.worth_retrying(an.detection, NO_BOUNDARY) and getattr(settings, "joint", "auto") != "tee":
            alt = _seam_retry.next_confident_seam(
                grey, settings, lambda rank: _find_seam_at(grey, settings, 2, _seam_retry.RETRY_DEPTH_MAD, rank, maps),
                lambda s: _analyse_seam(Analysis(ImageDetection(timings_ms=dict(tm)), grey, line_maps=maps), s,
                                        settings, reference_px, t0))
            if alt is not None:
                return alt
            if an.detection.reason.startswith(NO_BOUNDARY):
                relative = _relative_seam_analysis(grey, settings, maps, reference_px, t0, tm)
                if _seam_retry.reaches_an_end(an, relative):
                    return relative
    if getattr(settings, "joint", "auto") != "tee":
        # (the thin-line pass costs ~10 ms and, on other joints, finds nothing the first pass
        # misses that the later tests accept: it is a tee's)
        if seam is None:
            return _relative_seam_instead(an, settings, reference_px, t0, why)
        return an
    # Second chance. Taken only when it gives a result: otherwise the first pass's reason stands.
    t = time.perf_counter()
    seam2, why2 = second(grey, settings, maps)
    tm["seam_thin"] = (time.perf_counter() - t) * 1e3
    if seam2 is not None:
        an2 = _analyse_seam(Analysis(ImageDetection(timings_ms=dict(tm)), grey, line_maps=maps), seam2, settings,
                            reference_px, t0)
        # Where the first pass located a SWP (doubtful), the second pass's must be that one: a
        # line ending elsewhere is another line (a web's top edge was analysed as a tee's seam
        # 100 px off the doubtful SWP, at confidence 0.68)
        d1, d2 = an.detection.swp_px, an2.detection.swp_px
        same = d1 is None or (d2 is not None and math.dist(d1, d2) <= SECOND_PASS_SAME_SWP_PX)
        if (an2.detection.ok and same) or seam is None:
            return an2
    if seam is None:
        an.seam = None
        _fail(det, why, t0)
    return an


def _relative_seam_instead(an: Analysis, settings: VisionSettings, reference_px, t0: float, why: str) -> Analysis:
    """The line of the second-chance seam search (:mod:`.relative_seam`: depth relative to the
    level beside it), analysed, where the main search finds none; else the main search's ``why``."""
    t = time.perf_counter()
    found = _relative_seam.find_relative_seam(an.grey, settings, an.line_maps)
    an.detection.timings_ms["seam_relative"] = (time.perf_counter() - t) * 1e3
    if found.seam is None:
        hairline = _hairline_seam.find_hairline_seam(an.grey, settings, an.line_maps)
        if hairline.seam is not None:
            an.hairline = True
            an = _analyse_seam(an, hairline.seam, settings, reference_px, t0)
            _relative_seam.weigh_dark_plate_end(an.detection, hairline, settings.min_confidence,
                                                 "only as a hairline at full resolution")
            return an
        _fail(an.detection, why, t0)
        return an
    an = _analyse_seam(an, found.seam, settings, reference_px, t0)
    _relative_seam.weigh_dark_plate_end(an.detection, found, settings.min_confidence)
    return an


def _relative_seam_analysis(grey, settings: VisionSettings, maps, reference_px, t0: float, tm: dict) -> Analysis | None:
    """The analysis of the relative search's line (:mod:`.relative_seam`, its ``dark_plate_end``
    factor applied), or None when it finds no line: the last line tried after the best one has
    no boundary at its end (:func:`.seam_retry.reaches_an_end`). Every line is weighed, not only
    the five best: the lines that outscore the seam there are slots and wires, often many."""
    t = time.perf_counter()
    found = _relative_seam.find_relative_seam(grey, settings, maps, pool=None)
    tm["seam_relative"] = (time.perf_counter() - t) * 1e3
    if found.seam is None:
        return None
    an = _analyse_seam(Analysis(ImageDetection(timings_ms=dict(tm)), grey, line_maps=maps), found.seam, settings,
                       reference_px, t0)
    _relative_seam.weigh_dark_plate_end(an.detection, found, settings.min_confidence)
    return an


NO_BOUNDARY = "no workpiece boundary found at the seam end"
#: A seam's end this close (px) to the image border runs out of the frame (``vision.swp_end``)
FRAME_RUN_OUT_PX = 12.0


def _runs_out_of_frame(p: np.ndarray, shape) -> bool:
    h, w = shape[:2]
    return bool(min(p[0], p[1], w - 1 - p[0], h - 1 - p[1]) < FRAME_RUN_OUT_PX)


def _continued_seam(grey, seam: _Seam, at_hi: bool) -> _Seam | None:
    """``seam`` with the dark band's points beyond its component's end at ``at_hi`` added
    (:func:`seam_end.continue_band`), or None when the band does not go on."""
    if seam.closed:
        return None
    cv, s_end, _ = _end_curve(seam, at_hi)
    cont = _seam_end.continue_band(grey, cv, s_end, seam.half_width)
    if cont is None:
        return None
    return seam.extended(cont.points, at_hi)


def _soft_boundary_end(grey, seam: _Seam, at_hi: bool, settings: VisionSettings, end: _End, edges, cache):
    """The SWP end located again on the second-chance edge maps (:mod:`.boundary`: ramps at a
    larger blur, thresholds from the region's gradients) when the crisp ones hold no boundary
    there; (end, edges, chains cache) of the first map that gives a confident end, else the inputs."""
    cv, s_end, _ = _end_curve(seam, at_hi)
    e = cv.point_at(np.array([s_end]))[0]
    h, w = grey.shape
    r = _boundary.END_REGION_PX
    box = (max(int(e[0]) - r, 0), max(int(e[1]) - r, 0), min(int(e[0]) + r + 1, w), min(int(e[1]) + r + 1, h))
    if box[2] - box[0] < 16 or box[3] - box[1] < 16:
        return end, edges, cache
    for sigma in _boundary.SOFT_EDGE_SIGMAS:
        soft, _ = _boundary.soft_edge_map(grey, box, sigma)
        soft_cache: dict = {}
        alt = _locate_end(grey, grey, soft, soft_cache, seam, at_hi, settings)
        if alt.ok:
            # named, so a result that needed it says so (synthetic defocus 1.5-2 px: SWPs
            # 0.5-1.2 px off where the crisp edges found none)
            alt.factors["soft_boundary"] = _conf.SOFT_BOUNDARY
            alt.confidence = float(np.prod(list(alt.factors.values())))
            if alt.confidence >= settings.min_confidence:
                return alt, soft, soft_cache
    return end, edges, cache


def _seam_edges(grey: np.ndarray, seam: _Seam, settings: VisionSettings) -> np.ndarray:
    """Canny (paper step 1) on the region around the seam only: the rest of the frame cannot
    hold the seam's edges or the boundary at its ends."""
    h, w = grey.shape
    margin = 60
    ex0, ey0 = np.maximum(np.floor(seam.points.min(0)) - margin, 0).astype(int)
    ex1, ey1 = np.minimum(np.ceil(seam.points.max(0)) + margin + 1, [w, h]).astype(int)
    roi = cv2.GaussianBlur(grey[ey0:ey1, ex0:ex1], (0, 0), 1.0)
    roi_edges = cv2.Canny(roi, float(settings.canny_low), float(settings.canny_high), L2gradient=True)
    # the full frame: the region's edges with zeros around them, each pixel written once (a
    # zeroed frame and the region copied into it wrote the region twice and cost a memset of
    # the whole frame, ~0.4 M instructions a seam)
    return cv2.copyMakeBorder(roi_edges, int(ey0), int(h - ey1), int(ex0), int(w - ex1), cv2.BORDER_CONSTANT, value=0)


def _analyse_closed_seam(an: Analysis, seam: _Seam, settings: VisionSettings, reference_px, t0: float) -> Analysis:
    """:func:`analyse` for a closed seam: the point nearest the reference (default: the image centre)."""
    det = an.detection
    tm = det.timings_ms
    grey_f = an.grey
    h, w = grey_f.shape
    t = time.perf_counter()
    det.closed = True
    det.source = "grey"
    ref = np.array([(w - 1) / 2, (h - 1) / 2]) if reference_px is None else np.asarray(reference_px, float)
    r = _closed_point(grey_f, seam, ref)
    tm["closed"] = (time.perf_counter() - t) * 1e3
    if r is None:
        _fail(det, "closed seam: the seam profile cannot be fitted", t0)
        return an
    swp, corners, P, factors, window, *_ = r
    det.swp_px, det.initial_px, det.corners_px = _tup(swp), _tup(P), [_tup(c) for c in corners]
    det.window = window
    det.pixel_swp_px = _tup(P)
    det.factors = factors
    det.confidence = float(np.prod(list(factors.values())))
    det.ok = det.confidence >= settings.min_confidence
    det.reason = "" if det.ok else "low confidence: " + min(factors, key=factors.get)
    tm["total"] = (time.perf_counter() - t0) * 1e3
    return an


def _swp_end_side(seam: _Seam, shape, settings: VisionSettings) -> tuple[bool, str]:
    """Whether the SWP is at the seam's high-s end (the larger-x end; ``vision.swp_end``
    in-view: the end in view when the other runs out of the image), and a note saying so."""
    p_lo, p_hi = seam.curve.point_at(np.array([seam.s_lo, seam.s_hi]))
    swp_at_hi = bool(p_hi[0] >= p_lo[0])
    in_view_note = ""
    if getattr(settings, "swp_end", "larger-x") == "in-view":
        out_hi, out_lo = _runs_out_of_frame(p_hi, shape), _runs_out_of_frame(p_lo, shape)
        if (out_hi if swp_at_hi else out_lo) and not (out_lo if swp_at_hi else out_hi):
            swp_at_hi = not swp_at_hi
            in_view_note = "the seam's larger-x end runs out of the image: the end in view is the SWP"
    return swp_at_hi, in_view_note


def _locate_swp_end(an: Analysis, seam: _Seam, swp_at_hi: bool, settings: VisionSettings, edges, cache):
    """The SWP's end, with the fallbacks where no boundary was found there. Returns (end, seam,
    edges, cache): the seam continued, the edge map and chains cache a fallback used."""
    grey = an.grey
    grey_f = grey
    end = _locate_end(grey_f, grey, edges, cache, seam, swp_at_hi, settings)
    if not end.ok and end.reason.startswith(NO_BOUNDARY):
        # the ridge component may stop short of the plate's edge: the band followed on
        # (the fallbacks replace the failure only with a confident end: otherwise the first
        # reason stands - auto mode then tries a tee for a seam with no end found, 2 bench views)
        longer = _continued_seam(grey, seam, swp_at_hi)
        if longer is not None:
            alt = _locate_end(grey_f, grey, edges, cache, longer, swp_at_hi, settings)
            if alt.ok and alt.confidence >= settings.min_confidence:
                end, seam = alt, longer
                an.seam = seam
    if not end.ok and end.reason.startswith(NO_BOUNDARY):
        # a tack weld across the seam near its end: the open seam beyond it (:mod:`.tack_end`)
        beyond = _tack_end.end_beyond_tack(grey, seam, swp_at_hi, settings, edges, cache)
        if beyond is None:  # a tack that leaves the band shallower, its bead on the plates
            beyond = _shallow_tack.end_beyond_shallow_tack(grey, seam, swp_at_hi, settings, edges, cache)
        if beyond is None:  # a tack reaching almost to the plates' end: no open band beyond it
            beyond = _tack_at_plate_end.end_at_plate_end(grey, seam, swp_at_hi, settings, edges, cache)
        if beyond is not None:
            end, seam = beyond
            an.seam = seam
    if not end.ok and end.reason.startswith(NO_BOUNDARY) and getattr(settings, "joint", "auto") not in ("lap", "tee"):
        # (not for a lap's or tee's analysis: a soft boundary's two sides differ by more than a
        # butt's top edges do, and the stepped-joint models took blurred butt joints for laps,
        # 2.8 px off at confidence > 0.5 on a synthetic 2.5 px defocus)
        end, edges, cache = _soft_boundary_end(grey, seam, swp_at_hi, settings, end, edges, cache)
        if not end.ok and end.reason.startswith(NO_BOUNDARY):
            # one plate ends here, the other runs on, its edge a soft ramp (:mod:`.one_sided`)
            end = _one_sided.one_sided_fallback(grey, seam, swp_at_hi, settings, end)
    return end, seam, edges, cache


def _check_joint_at_both_ends(end: _End, ewp: _End, settings: VisionSettings) -> None:
    """The joint is the same at both ends: a step at the EWP refuses a butt's SWP, none at
    either end a declared lap's (the ``band`` factor)."""
    joint = getattr(settings, "joint", "auto")
    # (also for a declared butt / V joint, which accepts a stagger at the SWP: a lap declared a
    # butt by mistake shows its step at one end at least - test_joints' lap view)
    ewp_stepped = ewp.ok and ewp.swp is not None and ewp.confidence >= 0.3 and ewp.jog > STEP_JOG_PX
    if joint not in ("lap", "tee") and end.ok and ewp_stepped:
        # The joint is the same at both ends: a step seen at the seam's other end (a lap's upper
        # plate, a tee's web) biases the SWP's band centre too, even where the SWP's view hides it
        # (bench: lap-steel EWP jog 1.7-5 px, butt / V joints <= 0.8 px).
        end.factors["band"] = min(end.factors.get("band", 1.0), 0.05)
        end.confidence = float(np.prod(list(end.factors.values())))
        end.reason = (f"the plate edges step by {ewp.jog:.1f} px at the seam's other end (a lap or tee joint?): "
                      "the band centre would be biased; set vision.joint for a lap or tee")
    if joint == "lap" and end.ok:
        # vision.joint lap on a workpiece that is not one (a butt or V joint: the shoulder model
        # then splits a plain band, SWPs up to 3 px off on the bench): a lap's upper plate top
        # edge is displaced along the seam from the lower plate's by the step's height, at the
        # SWP or at the seam's other end (bench lap-steel: the larger of the two 1.7-5 px on all
        # views; butt, V, S-curve <= 0.5 px)
        ewp_jog = ewp.jog if ewp.ok and ewp.swp is not None else 0.0
        if max(end.jog, ewp_jog) <= STEP_JOG_PX:
            end.factors["band"] = min(end.factors.get("band", 1.0), 0.05)
            end.confidence = float(np.prod(list(end.factors.values())))
            end.reason = (f"vision.joint is lap but the plates' top edges show no step at either end "
                          f"({end.jog:.1f} / {ewp_jog:.1f} px): is the workpiece a lap joint?")


def _report_ends(an: Analysis, end: _End, ewp: _End, cv: _fit.Curve, seam: _Seam, settings: VisionSettings) -> None:
    """The located SWP (and EWP) into the detection: points, factors, confidence and reason."""
    det = an.detection
    an.swp_jog_px = end.jog
    an.strict_factors = dict(end.strict)
    an.ewp_jog_px = ewp.jog if ewp.ok and ewp.swp is not None else None
    if ewp.ok and ewp.swp is not None and ewp.confidence >= 0.3:
        det.ewp_px = _tup(ewp.swp)
        det.ewp_initial_px = _tup(ewp.initial)
    det.swp_px = _tup(end.swp)
    det.seam_px = _seam_line(cv, end.swp, det.ewp_px, seam)
    det.initial_px = _tup(end.initial)
    det.corners_px = [_tup(c) for c in end.corners]
    det.pixel_swp_px = _tup(end.pixel_swp)
    det.source = end.source
    det.window = end.window
    det.factors = {k: round(float(v), 4) for k, v in end.factors.items()}
    det.confidence = float(min(max(end.confidence, 0), 1))  # np.clip's value
    det.ok = det.confidence >= settings.min_confidence
    weakest = min(end.factors, key=end.factors.get) if end.factors else ""
    if not det.ok:
        det.reason = f"low confidence ({det.confidence:.2f}): {weakest}" + (f"; {end.reason}" if end.reason else "")
    elif end.factors.get(weakest, 1) < 0.8:
        det.reason = f"weakest factor: {weakest}" + (f"; {end.reason}" if end.reason else "")


def _analyse_seam(an: Analysis, seam: _Seam, settings: VisionSettings, reference_px, t0: float) -> Analysis:
    """:func:`analyse` from a found seam on: the seam's ends, the SWP and the EWP."""
    det = an.detection
    tm = det.timings_ms
    grey = an.grey
    an.seam = seam
    t = time.perf_counter()
    edges = _seam_edges(grey, seam, settings)
    tm["canny"] = (time.perf_counter() - t) * 1e3
    grey_f = grey  # uint8; patches are converted where they are used (a full-frame copy costs)
    if seam.closed:
        return _analyse_closed_seam(an, seam, settings, reference_px, t0)
    cache: dict = {}
    cv = seam.curve
    swp_at_hi, in_view_note = _swp_end_side(seam, grey.shape, settings)
    t = time.perf_counter()
    end, seam, edges, cache = _locate_swp_end(an, seam, swp_at_hi, settings, edges, cache)
    tm["swp"] = (time.perf_counter() - t) * 1e3
    if not end.ok:
        # (no EWP either: a seam whose SWP end is not found may not be the seam - a tee's web
        # face taken for it reported an "EWP" 330 px off; so it is not located)
        if end.initial is not None:
            det.initial_px = _tup(end.initial)
        _fail(det, end.reason, t0)
        return an
    t = time.perf_counter()
    ewp = _locate_end(grey_f, grey, edges, cache, seam, not swp_at_hi, settings, fine=False)
    tm["ewp"] = (time.perf_counter() - t) * 1e3
    _check_joint_at_both_ends(end, ewp, settings)
    _report_ends(an, end, ewp, cv, seam, settings)
    _seam_resumes.refuse_if_resumed(det, grey)
    _end_profile.refuse_if_ambiguous_end(det, grey)
    if in_view_note:
        det.reason = in_view_note + (f"; {det.reason}" if det.reason else "")
    tm["total"] = (time.perf_counter() - t0) * 1e3
    return an


def _seam_line(cv: _fit.Curve, swp, ewp, seam: _Seam, step_px: float = 2.0) -> list[tuple[float, float]]:
    """The seam's fitted centre line from the SWP to the EWP (or the seam's far end)."""
    s0 = float(cv.to_frame(np.asarray(swp))[0][0])
    if ewp is not None:
        s1 = float(cv.to_frame(np.asarray(ewp))[0][0])
    else:
        s1 = seam.s_lo if abs(seam.s_lo - s0) > abs(seam.s_hi - s0) else seam.s_hi
    return [(x, y) for x, y in cv.sample(s0, s1, step_px).tolist()]  # (= _tup of each row: Python floats)


def detect_swp(image: np.ndarray, settings: VisionSettings, *, reference_px=None) -> ImageDetection:
    """Detect the SWP (and EWP) in one grey or BGR uint8 image (paper sections 3.1-3.2).

    Pure: no I/O, no state. Bad image *content* (blank, saturated, no seam, no boundary) gives
    ``ok=False`` with a ``reason``; an array that is not an image raises ValueError.
    ``reference_px`` is the closed-seam reference point (default: the image centre).
    """
    return analyse(image, settings, reference_px).detection


def _undistort(calib_K, calib_D, pts: np.ndarray) -> np.ndarray:
    p = np.asarray(pts, np.float64).reshape(-1, 1, 2)
    return cv2.undistortPoints(p, calib_K, calib_D).reshape(-1, 2)


def _epipolar_line(calib, uv_left) -> np.ndarray:
    """Epipolar line a x + b y + c = 0 in the right camera's normalised (undistorted) plane."""
    x1 = _undistort(calib.K1, calib.D1, np.asarray(uv_left)[None])[0]
    T = np.asarray(calib.T, np.float64).reshape(3)
    Tx = np.array([[0, -T[2], T[1]], [T[2], 0, -T[0]], [-T[1], T[0], 0]])
    E = Tx @ np.asarray(calib.R, np.float64)
    return E @ np.array([x1[0], x1[1], 1.0])


def _closed_match_right(an_r: Analysis, left_det: ImageDetection, an_l: Analysis, calib, settings) -> ImageDetection:
    seam = an_r.seam
    det = an_r.detection
    (ex, ey), (ea, eb), ang = seam.ellipse
    th = np.linspace(0, 2 * np.pi, 1440, endpoint=False)
    ca, sa = np.cos(np.radians(ang)), np.sin(np.radians(ang))
    px = ex + ea / 2 * np.cos(th) * ca - eb / 2 * np.sin(th) * sa
    py = ey + ea / 2 * np.cos(th) * sa + eb / 2 * np.sin(th) * ca
    pts = np.stack([px, py], 1)
    line = _epipolar_line(calib, left_det.swp_px)
    nrm_pts = _undistort(calib.K2, calib.D2, pts)
    dist = (nrm_pts @ line[:2] + line[2]) / np.hypot(line[0], line[1])
    sc = np.flatnonzero(np.sign(dist) != np.sign(np.roll(dist, -1)))
    if len(sc) == 0:
        det.ok = False
        det.reason = "closed seam: the epipolar line of the left SWP misses the right seam"
        return det
    # the crossing on the same side of the seam as in the left image (angle about the centre)
    (lx, ly), *_ = an_l.seam.ellipse
    al = np.arctan2(left_det.swp_px[1] - ly, left_det.swp_px[0] - lx)
    ar = np.arctan2(pts[sc, 1] - ey, pts[sc, 0] - ex)
    i = int(sc[np.argmin(np.abs(np.angle(np.exp(1j * (ar - al)))))])

    def on_epipolar(o, u, nrm, prof):
        ss = np.linspace(-8, 8, 161)
        cpts = o + ss[:, None] * u + prof.centre(ss)[:, None] * nrm
        d = (_undistort(calib.K2, calib.D2, cpts) @ line[:2] + line[2])
        j = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
        if len(j) == 0:
            return float(ss[int(np.argmin(np.abs(d)))])
        j = int(j[0])
        return float(ss[j] + (ss[j + 1] - ss[j]) * d[j] / (d[j] - d[j + 1]))

    r = _closed_refine(an_r.grey, seam, pts, i, on_epipolar)
    if r is None:
        det.ok = False
        det.reason = "closed seam: the right seam profile cannot be fitted"
        return det
    swp, corners, P, factors, window, *_ = r
    det.swp_px, det.initial_px, det.corners_px = _tup(swp), _tup(pts[i]), [_tup(c) for c in corners]
    det.pixel_swp_px = det.initial_px
    det.window, det.factors, det.source, det.closed = window, factors, "grey", True
    det.confidence = float(np.prod(list(factors.values())))
    det.ok = det.confidence >= settings.min_confidence
    det.reason = "" if det.ok else "low confidence: " + min(factors, key=factors.get)
    return det


def _declared_joint_in_two_views(an_l: Analysis, an_r: Analysis, left, right, settings: VisionSettings,
                                 calib) -> tuple[Analysis, Analysis]:
    """A declared tee's web face that neither view shows (a web as bright as the flange), the two
    views' SWPs matching (:mod:`.bright_web`). Returns the pair's Analyses (new ones when so)."""
    if getattr(settings, "joint", "auto") != "tee":
        return an_l, an_r
    return _bright_web.rescue_pair(
        an_l, an_r, lambda side: analyse(left, settings, line_maps=an_l.line_maps) if side == "left"
        else analyse(right, settings, line_maps=an_r.line_maps), calib)


def detect_pair(left: np.ndarray, right: np.ndarray, settings: VisionSettings,
                calib=None) -> tuple[ImageDetection, ImageDetection]:
    """Detect the SWP in both images of a stereo pair.

    Open seams: each image on its own (the SWP is unique in each, paper section 4). A closed
    seam (paper section 2.2): the left image centre is the reference point, the left SWP is the
    seam point nearest to it, and the right SWP is where the left SWP's epipolar line crosses
    the right seam (which needs ``calib``; without it the right result is not ok).
    """
    an_l = analyse(left, settings)
    an_r = analyse(right, settings)
    _one_joint_for_both(an_l, an_r, left, right, settings)
    an_l, an_r = _declared_joint_in_two_views(an_l, an_r, left, right, settings, calib)
    dl, dr = an_l.detection, an_r.detection
    _stepped_band_condemns_other(dl, dr)
    for this, other in ((dl, dr), (dr, dl)):
        _faint_edge.confirm_by_other_view(this, other, settings.min_confidence)
    if dl.closed or dr.closed:
        dr = _closed_pair_right(an_l, an_r, calib, settings)
    return dl, dr


def _one_joint_for_both(an_l: Analysis, an_r: Analysis, left, right, settings: VisionSettings) -> None:
    """Auto mode: one workpiece, one joint. When one image was found as a lap or tee and the other
    as a butt joint (its view hides the step), the other is analysed as that joint too - and
    refused if it is not found so: its butt result would be the biased band centre."""
    for this, other_an, img in ((an_l.detection, an_r, right), (an_r.detection, an_l, left)):
        other = other_an.detection
        if this.ok and this.joint and other.ok and other.joint != this.joint:
            redo = analyse(img, replace(settings, joint=this.joint), line_maps=other_an.line_maps)
            redo.detection.joint = this.joint
            other_an.detection = redo.detection
            if not redo.detection.ok:
                redo.detection.reason = (f"the other image shows a {this.joint} joint; this one is not found as one"
                                         + (f" ({redo.detection.reason})" if redo.detection.reason else ""))


def _stepped_band_condemns_other(dl: ImageDetection, dr: ImageDetection) -> None:
    """The joint is the workpiece's, not the view's: a stepped (lap / tee) band seen in one image
    condemns the other image's result too - from its angle the step may not show, but its band
    centre is just as biased (bench, lap-steel: the left views' step is invisible)."""
    for this, other, name in ((dl, dr, "left"), (dr, dl, "right")):
        rest = [v for k, v in this.factors.items() if k != "band"]
        # only a credible step: the image is otherwise good (not saturated, occluded, noisy)
        if this.factors.get("band", 1.0) < 0.5 and rest and min(rest) >= 0.5 and other.ok:
            other.ok = False
            other.confidence = min(other.confidence, this.confidence)
            other.reason = f"the {name} image shows a stepped seam band ({this.reason})"


def _closed_pair_right(an_l: Analysis, an_r: Analysis, calib, settings: VisionSettings) -> ImageDetection:
    """A closed seam's right result: where the left SWP's epipolar line crosses the right seam
    (paper section 2.2), or the right detection refused with the reason it cannot be matched."""
    dl, dr = an_l.detection, an_r.detection
    why = ""
    if not (dl.closed and dl.swp_px is not None):
        why = dr.reason or "closed seam: no left SWP to match"
    elif an_r.seam is None or not an_r.seam.closed:
        why = "closed seam in the left image but not in the right"
    elif calib is None:
        why = "closed seam: the right match needs the calibration (epipolar line)"
    if why:
        dr.ok = False
        dr.reason = why
        return dr
    t0 = time.perf_counter()
    dr = _closed_match_right(an_r, dl, an_l, calib, settings)
    dr.timings_ms["epipolar"] = (time.perf_counter() - t0) * 1e3
    return dr
