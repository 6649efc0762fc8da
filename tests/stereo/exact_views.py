"""Ground truth for the stereo tests: the example calibration and OpenCV's own projection."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

EXAMPLE = Path(__file__).resolve().parents[2] / "config" / "calibration.example.yaml"


def project(calib, points) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3, left camera frame, mm) into both raw (distorted) images, (N, 2) each."""
    pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    ul, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), calib.K1, calib.D1)
    ur, _ = cv2.projectPoints(pts, cv2.Rodrigues(calib.R)[0], calib.T, calib.K2, calib.D2)
    return ul.reshape(-1, 2), ur.reshape(-1, 2)
