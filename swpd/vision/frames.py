"""Local frames and pixel boxes: the small geometry every stage of the end step shares."""

from __future__ import annotations

import numpy as np



def _local(xy: np.ndarray, o: np.ndarray, u: np.ndarray, nrm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.asarray(xy, np.float64).reshape(-1, 2) - o
    return d @ u, d @ nrm


def _pixels_box(shape, centre, half: float):
    h, w = shape[:2]
    x0 = max(0, int(np.floor(centre[0] - half)))
    x1 = min(w, int(np.ceil(centre[0] + half)) + 1)
    y0 = max(0, int(np.floor(centre[1] - half)))
    y1 = min(h, int(np.ceil(centre[1] + half)) + 1)
    if x1 <= x0 or y1 <= y0:
        return None
    # = np.mgrid[y0:y1, x0:x1] raveled, as float64
    xx = np.arange(x0, x1, dtype=np.float64)[None, :].repeat(y1 - y0, axis=0).reshape(-1)  # = np.tile
    yy = np.repeat(np.arange(y0, y1, dtype=np.float64), x1 - x0)
    return x0, y0, x1, y1, xx, yy
