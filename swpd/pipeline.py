"""One stereo pair to a result in the robot base frame: vision -> stereo -> hand-eye.

:class:`Pipeline` is pure (numpy/OpenCV, no I/O) and runs in a worker thread of the
daemon; it applies the paper's refusals (no SWP in an image, out of the working range, a
doubtful triangulation) and returns a :class:`Detection`. The service adds the motion's
refusal rules to whatever pipeline produced the result (tests substitute their own).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .geometry import Pose
from .plc import PlcError
from .seamguide import StereoViews


@dataclass
class Detection:
    capture_pose: Pose
    swp_base: np.ndarray              # (3,) robot base frame, mm
    ewp_base: np.ndarray | None
    swp_camera: np.ndarray            # (3,) left camera frame, mm
    confidence: float
    ray_gap_mm: float
    epipolar_px: float
    doubt: str | None                 # why it must not be moved on, or None
    ewp_note: str | None = None       # why there is no EWP, when there is none
    swp_px: dict = field(default_factory=dict)
    timings_ms: dict = field(default_factory=dict)
    uncertainty_mm: float = float("nan")  # 1-sigma, worst direction (swpd.stereo.uncertainty)
    images: tuple = ()                # the two ImageDetections (left, right), for the archive
    views: Any = None                 # swpd.seamguide.StereoViews (the seam frame needs the pair)


class RefusedPair(PlcError):
    """A refused pair (NOTFOUND, RANGE) with both images' detections (the archive draws why)."""

    def __init__(self, code: str, message: str, images: tuple):
        super().__init__(code, message)
        self.images = images


class Pipeline:
    """detect_pair -> triangulate/check -> camera_to_base, with the paper's refusals."""

    def __init__(self, settings, calib):
        self.settings = settings
        self.calib = calib

    def run(self, left: np.ndarray, right: np.ndarray, capture_pose: Pose, vision=None) -> Detection:
        from .stereo.calibration import CalibrationError
        from .stereo.handeye import camera_to_base
        from .stereo.triangulate import check, triangulate
        from .stereo.uncertainty import outside_working_range, propagate, refusal, too_uncertain
        from .vision.swp import detect_pair

        try:
            self.calib.check_image(left, "left image")
            self.calib.check_image(right, "right image")
        except CalibrationError as exc:
            raise PlcError("CAMERA", str(exc)) from None
        t0 = time.perf_counter()
        dl, dr = detect_pair(left, right, vision or self.settings.vision, self.calib)
        t1 = time.perf_counter()
        for side, d in (("left", dl), ("right", dr)):
            if not d.ok or d.swp_px is None:
                raise RefusedPair("NOTFOUND", f"no SWP in the {side} image: {d.reason or 'not found'}", (dl, dr))
        tri = triangulate(self.calib, dl.swp_px, dr.swp_px)
        stereo = self.settings.stereo
        doubt = check(tri, stereo)
        unc = propagate(self.calib, dl.swp_px, dr.swp_px, stereo.pixel_sigma_px)
        if doubt is None and (why := outside_working_range(float(tri.point_mm[2]), stereo, self.calib)):
            raise RefusedPair("RANGE", f"SWP: {why}", (dl, dr))
        doubt = doubt or too_uncertain(unc.worst_mm, stereo)
        confidence = float(min(dl.confidence, dr.confidence))
        swp_base = camera_to_base(self.calib, capture_pose, tri.point_mm)
        ewp_base, ewp_note = None, None
        if dl.ewp_px is not None and dr.ewp_px is not None:
            tri_e = triangulate(self.calib, dl.ewp_px, dr.ewp_px)
            ewp_note = refusal(self.calib, tri_e, dl.ewp_px, dr.ewp_px, stereo)
            if ewp_note is None:
                ewp_base = camera_to_base(self.calib, capture_pose, tri_e.point_mm)
        else:
            ewp_note = "no end position in " + ("both images" if dl.ewp_px is None and dr.ewp_px is None
                                                 else "the left image" if dl.ewp_px is None else "the right image")
        t2 = time.perf_counter()
        return Detection(
            capture_pose=capture_pose, swp_base=np.asarray(swp_base, float), ewp_base=ewp_base,
            swp_camera=np.asarray(tri.point_mm, float), confidence=confidence,
            ray_gap_mm=float(tri.ray_gap_mm), epipolar_px=float(tri.epipolar_px), doubt=doubt,
            ewp_note=ewp_note, swp_px={"left": list(dl.swp_px), "right": list(dr.swp_px)},
            timings_ms={"detection": (t1 - t0) * 1e3, "triangulation": (t2 - t1) * 1e3},
            uncertainty_mm=unc.worst_mm, images=(dl, dr), views=StereoViews(left, right, dl, dr),
        )


__all__ = ["Detection", "RefusedPair", "Pipeline"]
