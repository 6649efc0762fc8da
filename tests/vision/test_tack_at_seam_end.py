"""A tack weld across the seam a few mm before the plates' edge: the SWP beyond it is located."""

import cv2
import numpy as np

from swpd.config import VisionSettings
from swpd.vision import swp as vswp
from swpd.vision import tack_end
from vision_synth import butt_joint

G = dict(size=(640, 480), swp=(420.3, 240.6), length=260, plate_width=110, gap=2.5, noise=1.0)


def _tacked(tack_from_px: float, tack_len_px: float, level: float = 140.0, half_across: float = 6.0):
    """The butt joint with a tack (a blurred blob of ``level``) over the gap from ``tack_from_px``
    to ``tack_from_px + tack_len_px`` inside the plates' edge."""
    img, truth = butt_joint(**G)
    x_swp, y = truth["swp"]
    mask = np.zeros(img.shape, np.float32)
    centre = (int(round(x_swp - tack_from_px - tack_len_px / 2)), int(round(y)))
    cv2.ellipse(mask, centre, (int(tack_len_px / 2), int(half_across)), 0, 0, 360, 1.0, -1)
    mask = cv2.GaussianBlur(mask, (0, 0), 1.0)
    out = img.astype(np.float32) * (1 - mask) + level * mask
    return np.clip(np.round(out), 0, 255).astype(np.uint8), truth


def test_seam_end_beyond_a_tack_is_located():
    img, truth = _tacked(tack_from_px=7.0, tack_len_px=16.0)
    det = vswp.analyse(img, VisionSettings()).detection
    assert det.ok, det.reason
    assert np.linalg.norm(np.subtract(det.swp_px, truth["swp"])) < 0.5


def test_no_bridge_where_the_plates_end():
    # the ridge ends at the boundary: walking on leaves the plates (the table beside), no tack -
    # even where a dark slot in the table runs on in line with the seam
    img, truth = butt_joint(**G)
    x_swp, y = int(round(truth["swp"][0])), int(round(truth["swp"][1]))
    img[y - 1 : y + 2, x_swp + 6 : x_swp + 60] = 20
    from swpd.vision.fit import fit_curve

    xs = np.arange(200.0, truth["swp"][0] - 1.0)
    pts = np.stack([xs, np.full_like(xs, truth["swp"][1])], axis=1)
    curve = fit_curve(pts, degree=1, direction=np.array([1.0, 0.0]), origin=pts[0])
    s_end = float(curve.to_frame(pts[-1:])[0][0])
    assert tack_end.bridge_tack(img, curve, s_end, 1.25) is None
