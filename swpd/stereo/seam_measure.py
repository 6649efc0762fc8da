"""The seam in 3D from one stereo pair: the steps of :mod:`swpd.stereo.seam` and
:mod:`swpd.stereo.surface` put together, and the seam frame at the SWP.

Which 3D position a seam point gets: where the seam crosses the epipolar line at a good angle
(``min_crossing_deg``), the midpoint triangulation of the matched pixels; elsewhere the left
pixel at the plate surface's disparity (the seam lies on the plates), marked
``poorly_determined`` (its *epipolar* depth was not usable). The surface normal: for a butt or
V joint the plates either side are one surface (their mean normal); where the two sides' surfaces
are offset at the seam by more than ``STEP_MM`` (a lap's upper plate, a tee's web) the lower
plate is the work surface and the other face is taken as the step's wall, perpendicular to
it through the seam and facing the lower plate (not measured: the wall is seen edge-on); the
reference direction is then the bisector of the two faces.

A V-groove (``joint="v-groove"``) is between two flat plates: their top faces are measured as
for a butt joint, but only with the plane model (the curved model, meant for a plate curved
along the seam, bends into the groove's bias), and the free planes' miss of the SWP / EWP
disparity is held to MAX_ANCHOR_MISS_GROOVE_PX: next to the groove's wide, dark bevels the
free planes miss the detector's (correct, top-plane) seam ends by 0.7-0.8 px on the bench
where a flat butt joint's miss by ~0.3 px, and a curved plate's by more than 10 px.

A joint not named lap / tee / V-groove whose surface is refused (the two sides' normals
disagreeing, or the free plane missing the seam's ends: a plate curved along the seam) gets
its frame at the SWP from the plates' end edge instead (:mod:`swpd.stereo.seam_edge`,
``frame_from="end edge"``), and only the SWP as its points.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from . import seam as _seam
from . import seam_edge as _seam_edge
from . import seam_inputs as _seam_inputs
from . import surface as _surface
from . import triangulate as _triangulate

#: The joints measured their own way (``measure_seam(joint=)``; vision.joint names them).
JOINTS = ("v-groove", "lap", "tee")
#: Two sides' surfaces further apart than this at the seam are a stepped joint (mm).
STEP_MM = 2.0
#: A side whose alignment residual exceeds this (grey levels) is not trusted.
MAX_ALIGN_RMS = 12.0
#: The quadratic (curved along the seam) surface model is taken when it lowers the alignment
#: residual by at least this fraction.
CURVED_GAIN = 0.03
#: A triangulated seam point further than this from the plate surface is not used (mm).
MAX_TRIANGULATION_OFF_MM = 1.5
#: A butt joint's two plates' normals disagreeing by more than this refuse the frame (deg).
MAX_SIDES_DISAGREE_DEG = 3.0
#: The free plane missing the SWP's or EWP's disparity by more than this refuses the frame (px).
MAX_ANCHOR_MISS_PX = 0.6
#: The same for a V-groove's top plates (see the module docstring).
MAX_ANCHOR_MISS_GROOVE_PX = 1.2
#: The image step along the SWP's tangent lifted onto the surface for the 3D tangent (px).
LIFT_STEP_PX = 4.0


@dataclass(frozen=True)
class SideSurface:
    side: int                  # +1 / -1: the left seam line's left normal's side, or the other
    surface: _surface.DisparitySurface  # pinned to the SWP / EWP anchors
    free: _surface.DisparitySurface     # the plane fitted without the anchors
    seam_points_mm: np.ndarray  # (N, 3) the seam line placed on the pinned surface
    free_seam_points_mm: np.ndarray  # the same on the free plane
    anchor_miss_px: float       # the free plane's largest disparity miss at the SWP / EWP

    @property
    def pin_cost(self) -> float:
        """How much worse the surface fits when made to pass through the seam's ends."""
        return self.surface.rms / max(self.free.rms, 1e-9)


@dataclass(frozen=True)
class Seam3D:
    """The seam measured from one stereo pair (left-camera frame, mm), SWP first.

    ``poorly_determined`` marks points whose epipolar crossing angle (``crossing_deg``) is below
    the limit: their triangulated depth is uncertain by ~ lateral error / sin(angle), and their
    position is the surface's. ``travel``: unit tangent at the SWP pointing towards the EWP;
    ``normal``: the work surface's unit normal at the SWP (towards the camera); ``reference``:
    the torch's reference direction (= normal, or a stepped joint's bisector); ``stepped``.
    """

    points_mm: np.ndarray
    poorly_determined: np.ndarray
    crossing_deg: np.ndarray
    triangulated_mm: np.ndarray
    travel: np.ndarray | None
    normal: np.ndarray | None
    reference: np.ndarray | None
    stepped: bool
    reason: str = ""
    #: where travel / normal come from: "surface" (the plates beside the seam) or "end edge"
    #: (:mod:`swpd.stereo.seam_edge`, a curved plate: then the points are the SWP alone)
    frame_from: str = "surface"

    @property
    def ok(self) -> bool:
        return not self.reason


def _grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img


def _anchors(calib, rect, det_l, det_r) -> list[tuple[np.ndarray, float]]:
    out = []
    for pl, pr in ((det_l.swp_px, det_r.swp_px), (det_l.ewp_px, det_r.ewp_px)):
        if pl is None or pr is None:
            continue
        a = _surface.to_rectified(calib, rect, np.asarray(pl)[None])[0]
        b = _surface.to_rectified(calib, rect, np.asarray(pr)[None], right=True)[0]
        out.append((a, float(a[0] - b[0])))
    return out


def _fit_side(pyramid, rect, seam_r, anchors, side: int, band_width_px: float,
              flat: bool = False) -> SideSurface | None:
    """One side's surfaces (``pyramid``: the rectified pair's :func:`surface.align_pyramid`);
    ``flat``: the plane model only (a V-groove's top plates)."""
    win = _surface.side_window(rect, seam_r, 0, len(seam_r) - 1, side, band_width_px)
    along = seam_r[min(5, len(seam_r) - 1)] - seam_r[0]

    def fit(quadratic: bool, pinned: bool):
        f = _surface.align_on_pyramid(pyramid, win.pixels, seam_r[0], along, anchors, quadratic, pinned)
        return f if f is not None and f.converged and f.rms <= MAX_ALIGN_RMS else None

    free = fit(False, False)
    plane, curved = fit(False, True), (None if flat else fit(True, True))
    if free is None or (plane is None and curved is None):
        return None
    # the plane unless the curved model explains the strip clearly better
    best = plane
    if best is None or (curved is not None and curved.rms < plane.rms * (1 - CURVED_GAIN)):
        best = curved
    axy = np.array([a[0] for a in anchors], float).reshape(-1, 2)
    miss = float(np.max(np.abs(free.disparity(axy) - [a[1] for a in anchors]))) if anchors else 0.0
    return SideSurface(side, best, free, _surface.reproject(rect, seam_r, best.disparity(seam_r)),
                       _surface.reproject(rect, seam_r, free.disparity(seam_r)), miss)


def _side_surfaces(calib, left_img, right_img, line: _seam.CentreLine, det_l, det_r,
                   flat: bool = False) -> tuple[list[SideSurface], _surface.Rectification, np.ndarray]:
    rect = _surface.rectify(calib)
    lr, rr = _surface.rectified_pair(calib, rect, left_img, right_img)
    seam_r = _surface.to_rectified(calib, rect, line.points)
    anchors = _anchors(calib, rect, det_l, det_r)
    width = _band_width_px(det_l)
    # (blurred once for the pair: the six fits' blurs of the whole rectified images were a
    # quarter of measure_seam's time)
    pyramid = _surface.align_pyramid(lr, rr)
    sides = [_fit_side(pyramid, rect, seam_r, anchors, side, width, flat) for side in (1, -1)]
    return [s for s in sides if s is not None], rect, seam_r


def _work_side(sides: list[SideSurface], joint: str) -> tuple[list[SideSurface], bool]:
    """The side(s) the seam lies on and whether the joint is stepped. Both sides (one surface)
    for a butt or V joint; for a lap or tee (``joint``, or the two sides' free planes offset at
    the seam by more than STEP_MM) the side that fits best through the seam's ends (the SWP
    and EWP lie at the step's foot, on the lower plate; the other side, an upper plate or a
    web's face seen edge-on, is often not measured at all)."""
    stepped = joint in ("lap", "tee")
    if len(sides) == 2 and not stepped:
        gap = np.median(np.linalg.norm(sides[0].free_seam_points_mm - sides[1].free_seam_points_mm, axis=1))
        stepped = bool(gap > STEP_MM)
    if not stepped or len(sides) < 2:
        return sides, stepped
    return [min(sides, key=lambda s: s.pin_cost)], True


def _surface_doubt(work: list[SideSurface], normals: list[np.ndarray], groove: bool = False) -> str:
    """Why the measured surface is not to be used ("" when it is)."""
    if len(normals) == 2 and _angle_deg(normals[0], normals[1]) > MAX_SIDES_DISAGREE_DEG:
        return (f"the plates either side of the seam disagree by {_angle_deg(normals[0], normals[1]):.1f} deg "
                f"(max {MAX_SIDES_DISAGREE_DEG:g}): the surface is not measured well enough")
    miss = max(s.anchor_miss_px for s in work)
    limit = MAX_ANCHOR_MISS_GROOVE_PX if groove else MAX_ANCHOR_MISS_PX
    if miss > limit:
        return (f"the plate's plane misses the seam's ends by {miss:.2f} px of disparity (max "
                f"{limit:g}): the part is not flat along the seam (a curved plate?)")
    return ""


def _not_measured(reason: str) -> Seam3D:
    """A seam refused before any of it was measured: no points, no frame."""
    empty = np.zeros((0, 3))
    return Seam3D(empty, np.zeros(0, bool), np.zeros(0), empty, None, None, None, False, reason)


def measure_seam(calib, left_img, right_img, det_l, det_r, min_crossing_deg: float = 8.0,
                 tangent_reach_mm: float = 50.0, joint: str = "") -> Seam3D:
    """The seam between two detections (``ImageDetection`` with ``seam_px``) in 3D; ``joint``
    is ``vision.joint`` when it names one (else the detection's)."""
    if not det_l.seam_px or not det_r.seam_px:
        return _not_measured("no seam line in one of the images")
    doubt = _seam_inputs.input_doubt(calib, left_img, right_img, det_l, det_r)
    if doubt:
        return _not_measured(doubt)
    left_img, right_img = _grey(left_img), _grey(right_img)
    left = _seam.refine_centreline(left_img, det_l.seam_px, _band_width_px(det_l), det_l.swp_px)
    right = _seam.refine_centreline(right_img, det_r.seam_px, _band_width_px(det_r), det_r.swp_px)
    if len(left.points) < 2 or len(right.points) < 2:
        # no band sample refined beyond the SWP (a seam end seen over a few px only): no line
        return _not_measured("the seam's band could not be followed from the SWP in "
                             + ("the left image" if len(left.points) < 2 else "the right image"))
    kind = joint or det_l.joint
    sides, rect, seam_r = _side_surfaces(calib, left_img, right_img, left, det_l, det_r, kind == "v-groove")
    work, stepped = _work_side(sides, kind)
    if not work:
        match = _seam.match_epipolar(calib, left, right)
        poor = np.ones(len(left.points), bool)
        return Seam3D(match.point_mm, poor, _seam.crossing_angle_deg(match.crossing_sine), match.point_mm,
                      None, None, None, False,
                      "the plates beside the seam could not be measured (no texture or edges to align)")
    on_surface = np.mean([s.seam_points_mm for s in work], axis=0)
    match = _seam.match_epipolar(calib, left, right, _project_right(calib, on_surface))
    crossing = _seam.crossing_angle_deg(match.crossing_sine)
    tri_ok = np.all(np.isfinite(match.point_mm), axis=1) & left.ok
    # a well-crossed match far from the surface is a wrong crossing (or the surface is off):
    # either way its depth is not trusted
    off = np.linalg.norm(np.nan_to_num(match.point_mm - on_surface, nan=np.inf), axis=1)
    poor = (crossing < min_crossing_deg) | ~tri_ok | (off > MAX_TRIANGULATION_OFF_MM)
    points = np.where(poor[:, None], on_surface, match.point_mm)
    travel = _travel_on_surface(calib, rect, work, left)
    if travel is None:
        travel = _seam.tangent_at_start(on_surface, tangent_reach_mm)
    # the normal from the free planes: pinning them to the SWP and EWP (whose positions come
    # from the detector, the EWP's coarser) tilts them by ~1-2 deg on the bench
    normals = [_surface.surface_normal_at(rect, s.free, seam_r[0]) for s in work]
    normal = np.mean(normals, axis=0)
    normal /= np.linalg.norm(normal)
    reason = _surface_doubt(work, normals, kind == "v-groove")
    # (not ``stepped``: a curved plate's free planes are offset at the seam, as a step's are)
    if reason and kind not in JOINTS:
        return _frame_from_end_edge(calib, left_img, right_img, det_l, det_r, left, right, reason)
    reference = normal
    if stepped and travel is not None:
        reference = _bisector_with_wall(normal, travel, work[0].side, seam_r, rect, points)
    if travel is None:
        reason = "too few seam points to give the travel direction"
    return Seam3D(points, poor, crossing, match.point_mm, travel, normal, reference, stepped, reason)


def _frame_from_end_edge(calib, left_img, right_img, det_l, det_r, left, right, surface_doubt: str) -> Seam3D:
    """A butt joint whose plates are not one plane along the seam (a curved plate): the frame
    at the SWP from the plates' end edge, and the SWP as the only point (the plate's bend
    along the seam is not measured: points beyond the SWP would be guesses). Refused, with
    both reasons, when the end edge does not give it."""
    frame = _seam_edge.edge_frame(calib, left_img, right_img, det_l, det_r, left, right)
    swp = _triangulate.triangulate(calib, det_l.swp_px, det_r.swp_px).point_mm[None]
    one = np.zeros(1, bool)
    doubt = frame.reason or _seam_edge.course_doubt(calib, frame, left, right)
    if doubt:
        return Seam3D(swp, ~one, np.full(1, np.nan), swp, None, None, None, False,
                      f"{surface_doubt}; {doubt}", "end edge")
    return Seam3D(swp, one, np.full(1, np.nan), swp, frame.travel, frame.normal, frame.normal, False,
                  "", "end edge")


def _travel_on_surface(calib, rect, work: list[SideSurface], left: _seam.CentreLine) -> np.ndarray | None:
    """The 3D tangent at the SWP: the image tangent there (precise to a few 0.01 px) lifted onto
    the measured surface (the seam lies on it): the surface points at the SWP and a step along
    the tangent."""
    t2 = _seam.image_tangent_at_start(left)
    if t2 is None:
        return None
    p0 = left.points[0]
    probe = _surface.to_rectified(calib, rect, np.array([p0, p0 + LIFT_STEP_PX * t2]))
    lifted = [_surface.reproject(rect, probe, s.surface.disparity(probe)) for s in work]
    d = np.mean([q[1] - q[0] for q in lifted], axis=0)
    n = float(np.linalg.norm(d))
    return d / n if n > 0 else None


def _band_width_px(det) -> float:
    """The seam band's width at the SWP: its two corners on the plate's end edge (px)."""
    c = det.corners_px
    if not c or len(c) < 2 or c[0] is None or c[1] is None:
        return 2.0
    return float(np.clip(np.hypot(c[0][0] - c[1][0], c[0][1] - c[1][1]), 1.0, 12.0))


def _angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def _project_right(calib, points_left: np.ndarray) -> np.ndarray:
    """Raw right pixels (N, 2) of left-camera-frame points."""
    rvec = cv2.Rodrigues(np.asarray(calib.R, float))[0]
    px, _ = cv2.projectPoints(np.asarray(points_left, float).reshape(-1, 1, 3), rvec,
                              np.asarray(calib.T, float).reshape(3, 1), np.asarray(calib.K2, float),
                              np.asarray(calib.D2, float))
    return px.reshape(-1, 2)


def _bisector_with_wall(normal, travel, lower_side: int, seam_r, rect, points) -> np.ndarray:
    """The bisector of the work surface and the step's wall (perpendicular, facing the lower
    plate side)."""
    lateral = np.cross(normal, travel)
    lateral /= np.linalg.norm(lateral)
    # which way is the lower side in 3D: a pixel off the seam on that side, on the surface
    probe_dir = np.gradient(seam_r, axis=0)[0]
    probe_dir = np.array([-probe_dir[1], probe_dir[0]]) * lower_side
    wall = lateral if _side_sign(rect, seam_r[0], probe_dir, points[0], lateral) > 0 else -lateral
    b = normal + wall
    return b / np.linalg.norm(b)


def _side_sign(rect, xy0, probe_dir, p0, lateral) -> float:
    """Sign of the lower side's direction along ``lateral``, from the left image: the pixel
    offset towards the lower side, back-projected at the seam point's depth."""
    xy = np.asarray(xy0, float) + 10.0 * probe_dir / max(np.linalg.norm(probe_dir), 1e-9)
    # the ray through the offset pixel (rectified -> left camera frame), scaled to p0's depth
    fx = rect.P1[0, 0]
    cx, cy = rect.P1[0, 2], rect.P1[1, 2]
    ray_rect = np.array([(xy[0] - cx) / fx, (xy[1] - cy) / fx, 1.0])
    ray = rect.R1.T @ ray_rect
    q = ray * (np.linalg.norm(p0) / np.linalg.norm(ray))
    return float((q - p0) @ lateral)
