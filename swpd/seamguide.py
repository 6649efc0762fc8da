"""GUIDE into the seam frame: the torch pose at the SWP from the stereo pair GUIDE detected on.

With ``seam.orient_torch`` the daemon does not keep the capture orientation: the seam is
measured in the same pair (:func:`swpd.stereo.seam_measure.measure_seam`), the torch pose at the
SWP built with ``seam.work_angle_deg`` / ``seam.travel_angle_deg`` (:mod:`swpd.seampath`), and
GUIDE approaches along that pose's torch axis and ends in it. Refused (``DOUBT``) when the seam
is refused, (``ENVELOPE``) when the torch would turn more than ``seam.max_reorient_deg`` from the
capture orientation. The position stays the triangulated SWP that passed the paper's checks;
the roll about the torch axis (free: it changes neither the work nor the travel angle) is the
one nearest the capture orientation (:func:`swpd.torch.roll_nearest`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .errors import CodedError
from . import seampath
from .geometry import Pose, make_transform
from .torch import roll_nearest, rotation_angle_deg


@dataclass(frozen=True)
class StereoViews:
    """What the seam needs from a detection: the pair and both images' detections."""

    left: np.ndarray
    right: np.ndarray
    det_left: object
    det_right: object


class SeamGuideRefused(CodedError):
    """The seam frame or path could not be measured honestly; ``code`` is the PLC error code."""


def torch_target(views: StereoViews, calib, capture_pose: Pose, swp_base, settings) -> tuple[Pose, seampath.SeamPath]:
    """The GUIDE target in the seam frame; ``settings`` is the whole :class:`swpd.config.Settings`."""
    path = measure_path(views, calib, capture_pose, settings)
    R = roll_nearest(path.torch.rotation, capture_pose.rotation)
    turn = rotation_angle_deg(capture_pose.rotation, R)
    if turn > settings.seam.max_reorient_deg:
        raise SeamGuideRefused("ENVELOPE", f"the torch would turn {turn:.1f} deg from the capture orientation "
                               f"(max seam.max_reorient_deg {settings.seam.max_reorient_deg:g})")
    return Pose.from_matrix(make_transform(R, np.asarray(swp_base, float))), path


@dataclass(frozen=True)
class TorchAtSwp:
    """The torch pose DETECT hands over and GUIDE moves into, and the seam measured for it."""

    pose: Pose                          # base frame; the SWP with the torch orientation
    path: seampath.SeamPath | None      # measured for the seam frame or the seam handoff
    oriented: bool                      # the pose is the seam frame's (seam.orient_torch)

    def fields(self) -> dict:
        """The DETECT / GUIDE reply's ``torch`` (and, oriented, ``travel normal``) fields."""
        out: dict = {"torch": self.pose.as_list()}
        if self.oriented and self.path is not None:
            out.update(travel=self.path.swp.travel, normal=self.path.swp.normal)
        return out


def settings_for(settings, recipe):
    """The settings with a recipe's seam and vision overrides (``recipe`` may be None)."""
    if recipe is None:
        return settings
    return dataclasses.replace(settings, seam=recipe.seam_settings(settings.seam),
                               vision=recipe.vision_settings(settings.vision))


def torch_at_swp(det, calib, settings, *, keep: Pose | None = None, measure: bool = False) -> TorchAtSwp:
    """The torch pose at a detection's SWP: the seam frame's with ``seam.orient_torch``, else
    the orientation of ``keep`` (default: the capture pose); ``measure`` measures the seam even
    then (the seam handoff). ``settings``: :func:`settings_for`'s. SeamGuideRefused as
    :func:`torch_target`."""
    cp = det.capture_pose
    if settings.seam.orient_torch:
        pose, path = torch_target(det.views, calib, cp, det.swp_base, settings)
        return TorchAtSwp(pose, path, True)
    path = measure_path(det.views, calib, cp, settings) if measure else None
    k = keep or cp
    return TorchAtSwp(Pose(*(float(v) for v in det.swp_base), k.rx, k.ry, k.rz), path, False)


def measure_path(views: StereoViews, calib, capture_pose: Pose, settings) -> seampath.SeamPath:
    """The SEAM command's result (base frame); SeamGuideRefused("DOUBT") when refused."""
    from .stereo.seam_measure import JOINTS, measure_seam

    joint = settings.vision.joint if settings.vision.joint in JOINTS else ""
    m = measure_seam(calib, views.left, views.right, views.det_left, views.det_right,
                     settings.seam.min_crossing_deg, joint=joint)
    try:
        return seampath.build(m, settings.seam, capture_pose.matrix() @ calib.tool_from_camera)
    except seampath.SeamPathError as exc:
        raise SeamGuideRefused("DOUBT", f"seam: {exc}") from None


def seam_fields(path: seampath.SeamPath) -> dict:
    """The SEAM reply's fields (protocols/plc.md)."""
    return dict(n=len(path.points), spacing=path.spacing_mm,
                poor=sum(p.poorly_determined for p in path.points),
                torch=path.torch.as_list(), travel=path.swp.travel, normal=path.swp.normal,
                faces=2 if path.stepped else 1)


def point_fields(path: seampath.SeamPath | None, index: float) -> dict:
    """A ``SEAM i`` reply's fields; SeamGuideRefused NODATA / SYNTAX for no seam or a bad index."""
    if path is None:
        raise SeamGuideRefused("NODATA", "no seam measured; send SEAM first")
    i = int(index)
    if i != index or not 1 <= i <= len(path.points):
        raise SeamGuideRefused("SYNTAX", f"SEAM: point index must be a whole number 1..{len(path.points)}")
    p = path.points[i - 1]
    return dict(i=i, pose=p.torch.as_list(), poor=int(p.poorly_determined))
