"""The seam frame at the SWP from the plates' end edge (a curved plate's fallback).

With the paper's horizontal baseline the seam runs across the image, nearly along the epipolar
lines, so its own depth (and so the 3D tangent's tilt out of the image) is poorly determined,
and on a plate curved along the seam (the spatial arc) no plane through the seam's ends fits
the strips beside it. The plates' end edge at the SWP, though, runs roughly perpendicular to
the seam in the image, i.e. across the epipolar lines: the two back-projected planes of its
image lines meet at a good angle, and their intersection is the edge's 3D direction ``e``.

For square-cut plates (the end edge perpendicular to the seam's tangent, as the renderer's
plates and a cylinder cut across its axis are) the 3D tangent ``t`` lies in the back-projected
plane of the seam's image tangent at the SWP and is perpendicular to ``e``: ``t = m x e`` with
``m`` that plane's normal (from each view; their mean). The surface normal is ``t x e``.

Accepted only where these assumptions can be checked: each plate's edge found on a long enough
straight stretch, the two plates' edges agreeing in 3D (``MAX_EDGES_DISAGREE_DEG``), and the
edge crossing the epipolar lines well (``MIN_EDGE_CROSSING_DEG``) in both views, and the
tangent agreeing with the seam's own epipolar triangulation over ``COURSE_REACH_MM``
(``MAX_COURSE_DISAGREE_DEG``). That last check is coarse, but it is the one that catches an end
not square to the seam: the edge lies nearly in the image plane, so the tangent's tilt in depth
is ~1 / (the edge's depth component) times the cut's error (3-4x with the paper's view). A
V-groove 2 deg off square came out 6.6-7.6 deg off, its triangulated course 6.8-8.3 deg from
that frame; the spatial arc's frame 0.2-1.3 deg off and 0.5-2.5 deg from its course.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from . import seam as _seam

#: The end edge is sampled from this far to this far from the seam band's corner (px).
EDGE_REACH_PX = (6.0, 90.0)
#: Step between samples along the edge (px).
EDGE_STEP_PX = 2.0
#: The walk's steps at most: three times the reach's (a sample can land back along the edge).
MAX_EDGE_STEPS = int(3 * (EDGE_REACH_PX[1] - EDGE_REACH_PX[0]) / EDGE_STEP_PX)
#: Half length of the profile across the edge searched for its gradient peak (px).
PROFILE_HALF_PX = 6.0
#: Fewest edge samples kept by the robust line fit for a plate's edge to count.
MIN_EDGE_SAMPLES = 20
#: Largest RMS of the samples about the fitted image line (px).
MAX_EDGE_RMS_PX = 0.5
#: The two plates' 3D edge directions disagreeing by more than this refuse the frame (deg).
MAX_EDGES_DISAGREE_DEG = 1.5
#: The seam's image tangent at the SWP for the tangent plane: from the refined centre line up to
#: this arc length (px; longer than seam.TANGENT_REACH_PX: the plane's tilt error is amplified
#: here by the edge's small depth component, and a curved plate's seam bends little in the image).
TANGENT_REACH_PX = 45.0
#: The seam's epipolar triangulation's tangent at the SWP: a quadratic over this much seam (mm)...
COURSE_REACH_MM = 100.0
#: ...further than this from the end edge's tangent refuses the frame (deg).
MAX_COURSE_DISAGREE_DEG = 4.5
#: The edge's image line crossing the epipolar line by less than this refuses the frame (deg).
MIN_EDGE_CROSSING_DEG = 45.0


@dataclass(frozen=True)
class ImageEdge:
    """One plate's end edge in one image: a point on it and its unit direction (raw px), the
    samples' RMS about the line (px) and how many samples it was fitted to."""

    point_px: np.ndarray
    direction_px: np.ndarray
    rms_px: float
    samples: int


@dataclass(frozen=True)
class EdgeFrame:
    """The seam frame from the end edge (left-camera frame): ``edge`` the 3D edge direction,
    ``travel`` the seam tangent towards the EWP, ``normal`` towards the camera; ``reason`` says
    why it is not to be used ("" when it is)."""

    edge: np.ndarray | None
    travel: np.ndarray | None
    normal: np.ndarray | None
    edges_disagree_deg: float
    crossing_deg: float
    reason: str = ""

    @property
    def ok(self) -> bool:
        return not self.reason


def _bilinear(grey: np.ndarray, xy: np.ndarray) -> np.ndarray:
    m = xy.reshape(-1, 1, 2).astype(np.float32)
    out = cv2.remap(grey, m[..., 0], m[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1).astype(float)


def _edge_sample(grey: np.ndarray, centre: np.ndarray, across: np.ndarray) -> np.ndarray | None:
    """The plate's top edge on a profile along ``across`` (pointing into the plate) within
    PROFILE_HALF_PX of ``centre`` (sub-pixel): of the strong steps (half the strongest or
    more), the one nearest the plate: beyond the top edge a plate's end face seen obliquely
    makes a second step (end face to table) that can be the stronger one."""
    u = np.arange(-PROFILE_HALF_PX, PROFILE_HALF_PX + 0.25, 0.5)
    prof = _bilinear(grey, centre[None] + u[:, None] * across[None])
    g = np.abs(np.gradient(prof))
    peaks = [i for i in range(1, len(g) - 1) if g[i] >= g[i - 1] and g[i] > g[i + 1] and g[i] >= 0.5 * g.max()]
    if not peaks:
        return None
    i = peaks[-1]
    den = g[i - 1] - 2 * g[i] + g[i + 1]
    off = 0.5 * (g[i - 1] - g[i + 1]) / den if den < 0 else 0.0
    return centre + (u[i] + off * 0.5) * across


def plate_edge(grey: np.ndarray, corner_px, seam_tangent_px: np.ndarray, side: int) -> ImageEdge | None:
    """One plate's end edge, walked from the band's ``corner_px`` away from the seam on
    ``side`` (+1: the seam tangent's left normal), across the seam tangent's direction."""
    t = np.asarray(seam_tangent_px, float) / np.linalg.norm(seam_tangent_px)
    away = side * np.array([-t[1], t[0]])
    c0 = np.asarray(corner_px, float)
    pts, heading, centre = [], away, c0 + EDGE_REACH_PX[0] * away
    for _ in range(MAX_EDGE_STEPS):
        if np.linalg.norm(centre - c0) >= EDGE_REACH_PX[1]:
            break
        # the edge is crossed along the seam's direction (it runs roughly perpendicular to it);
        # the walk follows the edge found so far (in perspective it is not perpendicular) and
        # steps on from where it is where a sample finds no edge
        p = _edge_sample(grey, centre, t)
        if p is not None:
            pts.append(p)
            if np.linalg.norm(p - c0) > 2 * EDGE_REACH_PX[0]:
                heading = (p - c0) / np.linalg.norm(p - c0)
        centre = (centre if p is None else p) + EDGE_STEP_PX * heading
    else:
        return None  # samples that step back along the edge: no straight edge walked out
    if len(pts) < MIN_EDGE_SAMPLES:
        return None
    pts = np.array(pts, np.float32)
    vx, vy, x0, y0 = cv2.fitLine(pts, cv2.DIST_HUBER, 0, 0.01, 0.01).reshape(-1)
    d, p0 = np.array([vx, vy], float), np.array([x0, y0], float)
    resid = (pts - p0) @ np.array([-d[1], d[0]])
    inl = np.abs(resid) < 3 * max(1.4826 * np.median(np.abs(resid)), 0.05)
    if inl.sum() < MIN_EDGE_SAMPLES:
        return None
    return ImageEdge(p0, d, float(np.sqrt(np.mean(resid[inl] ** 2))), int(inl.sum()))


def _rays(K, D, px: np.ndarray) -> np.ndarray:
    """Unit-less camera-frame rays (N, 3) through raw pixels."""
    n = cv2.undistortPoints(np.asarray(px, float).reshape(-1, 1, 2), np.asarray(K, float), np.asarray(D, float))
    n = n.reshape(-1, 2)
    return np.column_stack([n, np.ones(len(n))])


def _plane_normal(K, D, p0: np.ndarray, direction: np.ndarray, step_px: float) -> np.ndarray:
    """Unit normal of the plane through the camera centre and the image line (p0, direction)."""
    r = _rays(K, D, np.array([p0 - step_px * direction, p0 + step_px * direction]))
    m = np.cross(r[0], r[1])
    return m / np.linalg.norm(m)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b), 0, 1))))


def _edge_direction_3d(calib, edge_l: ImageEdge, edge_r: ImageEdge) -> np.ndarray:
    """The intersection of the two views' back-projected edge planes (left-camera frame)."""
    R = np.asarray(calib.R, float)
    n_l = _plane_normal(calib.K1, calib.D1, edge_l.point_px, edge_l.direction_px, 30.0)
    n_r = R.T @ _plane_normal(calib.K2, calib.D2, edge_r.point_px, edge_r.direction_px, 30.0)
    return _unit(np.cross(n_l, n_r))


def _epipolar_crossing_deg(calib, edge: ImageEdge, right: bool) -> float:
    """Angle between an edge's image line and the epipolar line through its point (deg), in
    the view's normalised image plane: the edge's back-projected plane against the epipolar
    plane (through the ray and the other camera's centre)."""
    R, T = np.asarray(calib.R, float), np.asarray(calib.T, float).reshape(3)
    K, D = (calib.K2, calib.D2) if right else (calib.K1, calib.D1)
    other_centre = T if right else -R.T @ T  # the other camera's centre in this view's frame
    ray = _rays(K, D, edge.point_px[None])[0]
    epi = np.cross(ray, other_centre)
    own = _plane_normal(K, D, edge.point_px, edge.direction_px, 30.0)
    # image-line directions of the two planes in the normalised image (z = 1)
    d_epi, d_own = _unit(np.array([-epi[1], epi[0]])), _unit(np.array([-own[1], own[0]]))
    return float(np.degrees(np.arccos(np.clip(abs(d_epi @ d_own), 0, 1))))


def _seam_plane_normals(calib, left: _seam.CentreLine, right: _seam.CentreLine) -> list[np.ndarray]:
    """Both views' back-projected planes of the seam's image tangent at the SWP (left frame)."""
    out = []
    views = ((left, calib.K1, calib.D1, np.eye(3)), (right, calib.K2, calib.D2, np.asarray(calib.R, float)))
    for line, K, D, rot in views:
        t2 = _seam.image_tangent_at_start(line, TANGENT_REACH_PX)
        if t2 is not None:
            out.append(rot.T @ _plane_normal(K, D, line.points[0] + 4.0 * t2, t2, 4.0))
    return out


def _plate_edges(grey: np.ndarray, det, line: _seam.CentreLine) -> list[ImageEdge | None]:
    """Both plates' end edges in one image, from the band's two corners (side +1, then -1)."""
    t2 = _seam.image_tangent_at_start(line)
    corners = det.corners_px or []
    if t2 is None or len(corners) < 2 or any(c is None for c in corners[:2]):
        return [None, None]
    normal = np.array([-t2[1], t2[0]])
    out = []
    for side in (1, -1):
        # the corner on this side of the seam centre line
        c = max(corners[:2], key=lambda q: side * (np.asarray(q, float) - line.points[0]) @ normal)
        out.append(plate_edge(grey, c, t2, side))
    return out


def edge_frame(calib, left_grey, right_grey, det_l, det_r, left: _seam.CentreLine,
               right: _seam.CentreLine) -> EdgeFrame:
    """The seam frame at the SWP from the plates' end edge (module docstring)."""
    edges_l, edges_r = _plate_edges(left_grey, det_l, left), _plate_edges(right_grey, det_r, right)
    return frame_from_edges(calib, edges_l, edges_r, left, right)


def frame_from_edges(calib, edges_l: list[ImageEdge | None], edges_r: list[ImageEdge | None],
                     left: _seam.CentreLine, right: _seam.CentreLine) -> EdgeFrame:
    """The frame from both plates' end edges in both views (side +1, -1 in each) and the seam's
    refined centre lines (SWP first), with the checks of the module docstring."""
    pairs = [(a, b) for a, b in zip(edges_l, edges_r, strict=True) if a is not None and b is not None]
    if len(pairs) < 2:
        return EdgeFrame(None, None, None, float("nan"), float("nan"),
                         "the plates' end edge at the SWP was not found on both plates in both views")
    bad = [e for pair in pairs for e in pair if e.rms_px > MAX_EDGE_RMS_PX]
    if bad:
        return EdgeFrame(None, None, None, float("nan"), float("nan"),
                         f"the plates' end edge is not straight at the SWP ({bad[0].rms_px:.2f} px RMS)")
    dirs = [_edge_direction_3d(calib, a, b) for a, b in pairs]
    disagree = _angle_deg(dirs[0], dirs[1])
    crossing = min(min(_epipolar_crossing_deg(calib, a, False), _epipolar_crossing_deg(calib, b, True))
                   for a, b in pairs)
    reason = ""
    if crossing < MIN_EDGE_CROSSING_DEG:
        reason = (f"the end edge crosses the epipolar lines at {crossing:.0f} deg (min "
                  f"{MIN_EDGE_CROSSING_DEG:g}): its depth is poorly determined")
    elif disagree > MAX_EDGES_DISAGREE_DEG:
        reason = (f"the two plates' end edges disagree by {disagree:.1f} deg in 3D (max "
                  f"{MAX_EDGES_DISAGREE_DEG:g}): not one square-cut end")
    edge = _unit(dirs[0] + np.sign(dirs[0] @ dirs[1]) * dirs[1])
    travel, normal = _tangent_and_normal(calib, left, right, edge)
    if travel is None and not reason:
        reason = "the seam's image tangent at the SWP is not known"
    return EdgeFrame(edge, travel, normal, disagree, crossing, reason)


def _tangent_and_normal(calib, left, right, edge: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The tangent perpendicular to the edge in the seam tangent's back-projected planes."""
    ts = []
    for m in _seam_plane_normals(calib, left, right):
        t = _unit(np.cross(m, edge))
        ts.append(t)
    if not ts:
        return None, None
    ray0 = _rays(calib.K1, calib.D1, left.points[:1])[0]
    ahead = _rays(calib.K1, calib.D1, left.points[min(10, len(left.points) - 1)][None])[0]
    # towards the EWP: the tangent's step moves the SWP's ray towards the next seam samples
    ts = [t if t @ (ahead - ray0) > 0 else -t for t in ts]
    travel = _unit(np.mean(ts, axis=0))
    normal = _unit(np.cross(travel, edge))
    if normal @ ray0 > 0:  # towards the camera
        normal = -normal
    return travel, normal


def course_doubt(calib, frame: EdgeFrame, left: _seam.CentreLine, right: _seam.CentreLine) -> str:
    """Why the frame disagrees with the seam's triangulated course ("" when it does not)."""
    match = _seam.match_epipolar(calib, left, right)
    course = _seam.tangent_at_start(match.point_mm, COURSE_REACH_MM)
    if course is None:
        return "the seam could not be triangulated near the SWP to check the end edge's frame"
    off = float(np.degrees(np.arccos(np.clip(course @ frame.travel, -1, 1))))
    if off > MAX_COURSE_DISAGREE_DEG:
        return (f"the end edge's travel direction is {off:.1f} deg from the seam's triangulated course "
                f"(max {MAX_COURSE_DISAGREE_DEG:g}): the plates' end is not square to the seam")
    return ""
