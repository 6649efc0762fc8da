"""The seam output: the measured seam resampled, in the robot base frame, with the seam frame
and the torch pose at each point, and the torch pose at the SWP.

Built from a :class:`swpd.stereo.seam_measure.Seam3D` (left-camera frame) and the capture pose:
``X_B = P.matrix() @ tool_from_camera @ X_C`` (docs/ARCHITECTURE.md). Without a capture pose
or a hand-eye the output stays in the left-camera frame and says so (``frame``).

Conventions (also in protocols/plc.md, "SEAM"): lengths mm, angles deg; a pose is Yaskawa's
X Y Z Rx Ry Rz with ``R = Rz(rz) @ Ry(ry) @ Rx(rx)`` (rotations about the fixed base X, then Y,
then Z); the seam frame and the torch pose are those of :mod:`swpd.torch` (tool z along the
torch towards the work, tool x along the travel direction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Pose
from .stereo.seam import resample, resampled_count
from .torch import SeamFrame, torch_pose

CONVENTION = "Yaskawa X Y Z Rx Ry Rz (mm, deg), R = Rz(rz) Ry(ry) Rx(rx) about the fixed base axes"


class SeamPathError(ValueError):
    """The seam cannot be given (one line)."""


@dataclass(frozen=True)
class SeamPoint:
    frame: SeamFrame
    torch: Pose
    poorly_determined: bool


@dataclass(frozen=True)
class SeamPath:
    frame_name: str            # "base" or "camera"
    swp: SeamFrame             # at the SWP: travel, the work surface normal
    reference: np.ndarray      # the torch's reference direction (normal, or a lap / tee's bisector)
    torch: Pose                # the torch pose at the SWP
    points: list[SeamPoint]    # SWP first, every spacing_mm
    spacing_mm: float
    stepped: bool
    work_angle_deg: float
    travel_angle_deg: float

    def to_json(self) -> dict:
        def r(v, n=3):
            return [round(float(x), n) for x in v]

        return {
            "frame": self.frame_name,
            "convention": CONVENTION,
            "swp": {"xyz_mm": r(self.swp.origin), "travel": r(self.swp.travel, 5), "normal": r(self.swp.normal, 5),
                    "reference": r(self.reference, 5), "torch": r(self.torch.as_list()),
                    "work_angle_deg": self.work_angle_deg, "travel_angle_deg": self.travel_angle_deg,
                    "joint_faces": 2 if self.stepped else 1},
            "spacing_mm": self.spacing_mm,
            "count": len(self.points),
            "poorly_determined": int(sum(p.poorly_determined for p in self.points)),
            "points": [{"pose": r(p.torch.as_list()), "poor": bool(p.poorly_determined)} for p in self.points],
        }


def _to_frame(T: np.ndarray, seam) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    R, t = T[:3, :3], T[:3, 3]
    return seam.points_mm @ R.T + t, R @ seam.travel, R @ seam.normal, R @ seam.reference


def build(seam, settings, base_from_camera: np.ndarray | None = None) -> SeamPath:
    """The output for a measured seam; ``settings`` is :class:`swpd.config.SeamSettings`.

    SeamPathError when the seam was refused or gives more than ``max_points`` points."""
    if not seam.ok:
        raise SeamPathError(seam.reason)
    if not all(v is not None and np.all(np.isfinite(v)) for v in (seam.points_mm, seam.travel, seam.normal,
                                                                   seam.reference)):
        raise SeamPathError("the measured seam has non-finite points or directions")
    T = np.eye(4) if base_from_camera is None else np.asarray(base_from_camera, float)
    pts, travel, normal, reference = _to_frame(T, seam)
    spacing = float(settings.spacing_mm)
    # counted before resampling: a seam measured far off would be millions of points
    count = resampled_count(pts, spacing)
    if count > settings.max_points:
        raise SeamPathError(f"the seam gives {count} points at seam.spacing_mm {spacing:g} "
                            f"(max {settings.max_points}): raise seam.spacing_mm")
    resampled, poor = resample(pts, spacing, seam.poorly_determined)
    try:
        # the torch reference: a lap / tee's bisector replaces the normal in the torch frame
        swp = SeamFrame.build(resampled[0], travel, normal)
        ref_frame = SeamFrame.build(resampled[0], travel, reference)
    except ValueError:
        raise SeamPathError("the seam's travel direction at the SWP is zero or along the surface normal") from None
    work, trav = float(settings.work_angle_deg), float(settings.travel_angle_deg)
    points = _points(resampled, poor, travel, reference, work, trav)
    return SeamPath("camera" if base_from_camera is None else "base", swp, ref_frame.normal,
                    torch_pose(ref_frame, work, trav), points, spacing, seam.stepped, work, trav)


def _points(resampled, poor, travel, reference, work: float, trav: float) -> list[SeamPoint]:
    """The seam frame and torch pose at each resampled point; SeamPathError where the seam
    turns back on itself (no travel direction there)."""
    # the travel direction at each point from its neighbours; the SWP's is the measured one
    along = np.gradient(resampled, axis=0) if len(resampled) > 1 else travel[None]
    along[0] = travel
    points = []
    for i, (p, d, flag) in enumerate(zip(resampled, along, poor, strict=True)):
        try:
            f = SeamFrame.build(p, d, reference)
        except ValueError:
            raise SeamPathError(f"the seam has no travel direction at point {i + 1} (it turns back on itself, "
                                "or runs along the torch reference)") from None
        points.append(SeamPoint(f, torch_pose(f, work, trav), bool(flag)))
    return points
