"""Does the seam run on past the answered SWP? Then the "end" is an object lying across it.

A wire, a hose or a tack weld lying across the seam stops the dark line as a plate's end
does, and its edge can pass every end test: it is straight, it crosses the seam, and on a
plate of the table's grey it does not visibly run on past the plates (random cell 1144: a
hose across a butt seam, its edge answered 94 px short of the SWP at confidence 0.94). What
the plate's real end never shows is the seam itself again beyond the object: the same thin
dark line, in line with the seam, with the same plates beside it. This module looks for
that, out to RESUME_LOOK_PX past the SWP, and refuses the answer when it finds it.

One documented function, :func:`seam_resumes_past`, and :func:`refuse_if_resumed` (the hook).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from . import fit as _fit

#: How far past the SWP (px) the seam is looked for again: the widest object seen across a
#: seam (a hose of 5 mm at 400 mm) with room for the seam to show.
RESUME_LOOK_PX = 70.0
#: The seam's own profile is measured over this stretch inside the SWP (px from the SWP)
INSIDE_FROM_PX, INSIDE_TO_PX = 6.0, 30.0
#: A resumed seam must show over at least this many consecutive px ...
MIN_RESUMED_RUN_PX = 12
#: ... at least this share of the seam's own depth (dark centre below the plates beside it) ...
MIN_DEPTH_SHARE = 0.5
#: ... with each side within this share of the seam's depth of the plate's grey inside
SIDE_TOLERANCE_SHARE = 0.5
#: The resumed line may lie this far (px) across the seam's continuation (its curvature
#: extrapolated from the last SEAM_FIT_PX of the line)
LATERAL_SEARCH_PX = 3
SEAM_FIT_PX = 60.0
#: The sides of a profile are read this far (px) from its dark centre
SIDE_NEAR_PX, SIDE_FAR_PX = 5, 12
PROFILE_HALF_PX = LATERAL_SEARCH_PX + SIDE_FAR_PX + 1


@dataclass(frozen=True)
class SeamProfile:
    """The seam's look across it: its dark centre and the plates' grey on each side."""

    centre: float
    side_a: float
    side_b: float

    @property
    def depth(self) -> float:
        return min(self.side_a, self.side_b) - self.centre


@dataclass(frozen=True)
class SeamResumption:
    """Where the seam shows again past the SWP (px along the continuation), and how long."""

    start_px: float
    run_px: int
    inside: SeamProfile


@dataclass(frozen=True)
class Continuation:
    """The seam's line carried on past the SWP: ``origin + t d + bend t^2 n`` (n = d turned
    +90 deg), t > 0 outward."""

    origin: np.ndarray
    d: np.ndarray
    bend: float

    @property
    def n(self) -> np.ndarray:
        return np.array([-self.d[1], self.d[0]])


def across_profiles(grey: np.ndarray, line: Continuation, along: np.ndarray) -> np.ndarray:
    """Grey profiles across ``line`` at every ``t`` of ``along``: an array
    (len(along), 2 * PROFILE_HALF_PX + 1), bilinear, -1 outside the image."""
    o = np.arange(-PROFILE_HALF_PX, PROFILE_HALF_PX + 1, dtype=float)
    lateral = line.bend * along ** 2
    pts = (line.origin + along[:, None, None] * line.d
           + (lateral[:, None] + o[None, :])[..., None] * line.n)
    mx = pts[..., 0].astype(np.float32)
    my = pts[..., 1].astype(np.float32)
    h, w = grey.shape[:2]
    out = cv2.remap(grey, mx, my, cv2.INTER_LINEAR).astype(np.float32)
    out[(mx < 0) | (my < 0) | (mx > w - 1) | (my > h - 1)] = -1.0
    return out


def _profile_at(row: np.ndarray, centre: int) -> SeamProfile | None:
    """The seam profile of one across-line ``row`` with its dark centre at index ``centre``."""
    a = row[centre - SIDE_FAR_PX: centre - SIDE_NEAR_PX + 1]
    b = row[centre + SIDE_NEAR_PX: centre + SIDE_FAR_PX + 1]
    if len(a) == 0 or len(b) == 0 or a.min() < 0 or b.min() < 0 or row[centre] < 0:
        return None
    return SeamProfile(float(row[centre - 1: centre + 2].mean()), _fit.fast_median(a), _fit.fast_median(b))


def _seam_like(rows: np.ndarray, inside: SeamProfile) -> np.ndarray:
    """Per across-line row: whether it shows the seam as it looks inside (as dark, the same
    plates' grey beside it), its dark centre within LATERAL_SEARCH_PX of the row's middle."""
    mid = PROFILE_HALF_PX
    window = rows[:, mid - LATERAL_SEARCH_PX: mid + LATERAL_SEARCH_PX + 1]
    c = mid - LATERAL_SEARCH_PX + np.argmin(window, axis=1)
    near = np.arange(SIDE_NEAR_PX, SIDE_FAR_PX + 1)
    r = np.arange(len(rows))[:, None]
    side_a = rows[r, c[:, None] - near].mean(axis=1)
    side_b = rows[r, c[:, None] + near].mean(axis=1)
    centre = rows[r, c[:, None] + np.arange(-1, 2)].mean(axis=1)
    tol = SIDE_TOLERANCE_SHARE * inside.depth
    valid = rows.min(axis=1) >= 0
    return (valid & (np.minimum(side_a, side_b) - centre >= MIN_DEPTH_SHARE * inside.depth)
            & (np.abs(side_a - inside.side_a) <= tol) & (np.abs(side_b - inside.side_b) <= tol))


def continuation(swp, seam_px) -> Continuation | None:
    """The seam carried on past the SWP: its direction there (pointing away from the EWP end)
    and its bend, the parabola ``bend t^2`` that best fits the last SEAM_FIT_PX of the centre
    line (``seam_px``: SWP end first, every ~2 px)."""
    o = np.asarray(swp, float)
    pts = np.asarray(seam_px[: int(SEAM_FIT_PX)], float) - o
    r = np.hypot(pts[:, 0], pts[:, 1])
    far = np.flatnonzero(r >= INSIDE_TO_PX)
    if len(far) == 0:
        return None
    d = -pts[far[0]] / r[far[0]]
    near = pts[r <= SEAM_FIT_PX]
    t, lat = near @ d, near @ np.array([-d[1], d[0]])
    t4 = float(np.sum(t ** 4))
    return Continuation(o, d, float(np.sum(lat * t ** 2)) / t4 if t4 > 0 else 0.0)


def seam_resumes_past(grey: np.ndarray, swp, seam_px) -> SeamResumption | None:
    """Where the seam shows again past ``swp`` (``seam_px``: the seam's centre line, SWP end
    first), or None: the dark line ends at the SWP as a plate's end makes it end."""
    line = continuation(swp, seam_px)
    if line is None:
        return None
    g = grey if grey.ndim == 2 else cv2.cvtColor(grey, cv2.COLOR_BGR2GRAY)
    inside_rows = across_profiles(g, line, -np.arange(INSIDE_FROM_PX, INSIDE_TO_PX))
    if inside_rows.min() < 0:
        return None
    inside = _profile_at(_fit.axis_medians(inside_rows, 0), PROFILE_HALF_PX)
    if inside is None or inside.depth <= 0:
        return None
    along = np.arange(2.0, RESUME_LOOK_PX)
    seen = _seam_like(across_profiles(g, line, along), inside)
    run = 0
    for i, s in enumerate(seen.tolist()):  # (Python bools: iterating the array costs a scalar each)
        run = run + 1 if s else 0
        if run >= MIN_RESUMED_RUN_PX:
            return SeamResumption(float(along[i - run + 1]), run, inside)
    return None


def refuse_if_resumed(det, grey: np.ndarray) -> None:
    """Refuse an ok ``det`` (an :class:`~swpd.vision.swp.ImageDetection`) whose seam runs on
    past its SWP: an object lies across the seam and the real SWP is further on or hidden."""
    if not det.ok or det.swp_px is None or not det.seam_px:
        return
    r = seam_resumes_past(grey, det.swp_px, det.seam_px)
    if r is None:
        return
    det.ok = False
    det.factors["resumes"] = 0.0
    det.confidence = 0.0
    det.reason = (f"the seam runs on {r.start_px:.0f} px past the SWP found (over {r.run_px} px): "
                  "an object lies across the seam; the SWP is further on or hidden")
