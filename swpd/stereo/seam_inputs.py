"""What :func:`swpd.stereo.seam_measure.measure_seam` checks of its inputs before measuring.

The pair and its two detections come from the detector, but SEAM, an oriented GUIDE and
``swpd detect --seam`` also take them from a file or another program: each check here is one
that, missing, let an input raise out of measure_seam, hang it, or measure something else than
the seam asked for (found sweeping the seam path over the outside rendered set, the nine scenes
and the dev random cells with their detections perturbed). Each gives the reason refused.
"""

from __future__ import annotations

import numpy as np

from .seam import START_DROP_PX

#: A seam line reaching further than this outside its image is refused (px): the detector's stay
#: within ~1 px of it on every pair swept, and the refinement's straight lead-in from the SWP
#: (a point every 2 px) to a point far outside grew without bound (it hung measure_seam).
MAX_SEAM_OUTSIDE_PX = 24.0


def input_doubt(calib, left_img, right_img, det_l, det_r) -> str:
    """Why the pair and its detections cannot be measured as they are ("" when they can)."""
    w, h = (int(v) for v in calib.image_size)
    for name, img, det in (("left", left_img, det_l), ("right", right_img, det_r)):
        if img.shape[:2] != (h, w):
            # the calibration's rectification would not fit them
            return f"the {name} image is {img.shape[1]}x{img.shape[0]} but the calibration is for {w}x{h}"
        doubt = _detection_doubt(det, w, h)
        if doubt:
            return f"the {name} image's {doubt}"
    return ""


def _detection_doubt(det, w: int, h: int) -> str:
    """Why one image's detection (with a seam line) cannot be measured ("" when it can)."""
    points = [det.swp_px, det.ewp_px, *det.seam_px, *(det.corners_px or [])]
    if det.swp_px is None or not all(p is None or np.all(np.isfinite(p)) for p in points):
        # (a NaN EWP anchor made numpy's lstsq raise)
        return "detection has no SWP or points that are not finite"
    for label, p in (("SWP", det.swp_px), ("EWP", det.ewp_px)):
        if p is not None and not (0 <= p[0] < w and 0 <= p[1] < h):
            return f"{label} {tuple(round(float(v), 1) for v in p)} is outside the image"
    seam = np.asarray(det.seam_px, float).reshape(-1, 2)
    if np.any(seam < -MAX_SEAM_OUTSIDE_PX) or np.any(seam >= np.array([w, h]) + MAX_SEAM_OUTSIDE_PX):
        return f"seam line reaches more than {MAX_SEAM_OUTSIDE_PX:g} px outside the image"
    # the detector's seam line starts at the SWP (within 15 px on every found pair swept); one
    # that starts elsewhere (reversed: from the EWP) was measured doubled back on itself
    gap = float(np.hypot(*np.subtract(seam[0], det.swp_px)))
    if gap > START_DROP_PX:
        return f"seam line starts {gap:.0f} px from its SWP (max {START_DROP_PX:g}): it is not the SWP's seam"
    return ""
