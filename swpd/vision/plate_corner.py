"""A small plate's boundary at the seam end: the straight piece of an edge chain that bends round a corner.

The coarse step looks for the workpiece boundary in a corridor beside the seam end, up to 30 px
across it (:func:`.end._boundary_candidates`), and takes an edge chain for the boundary when
its points there lie on one straight line crossing the seam. A plate that is small in the image
(a short plate far off, 640x480 sensors) has its corner inside that corridor: the boundary's
chain turns the corner and runs back along the plate's side edge, and the chain as a whole is
no line - no boundary is found at a seam end that is plainly there.

Here the chain is cut at its corners (OpenCV's polygon approximation, which keeps a straight
edge in one piece) and the piece that starts at the seam is tested as the whole chain was. Only
the boundary's own straight piece from the seam outwards is kept: a piece that does not reach
the seam is some other edge (the plate's side, clutter) and never becomes the boundary.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

#: The polygon approximation's tolerance (px): a plate edge's pixels lie within ~1 px of its
#: line, a corner moves the chain off it by more
CORNER_TOLERANCE_PX = 2.0
#: A piece is the boundary's only when its corridor points start this close (px) to the
#: corridor's inner side (the seam's band; a rounded joint of the seam's edge and the boundary is a
#: piece of its own, a few px long)
NEAR_SEAM_PX = 8.0


def corner_pieces(chain: np.ndarray) -> list[np.ndarray]:
    """``chain`` (N, 2, in walking order) cut at its corners: the runs between the vertices of
    its polygon approximation (each shares its end points with its neighbours)."""
    pts = np.round(chain).astype(np.int32)
    poly = cv2.approxPolyDP(pts.reshape(-1, 1, 2), CORNER_TOLERANCE_PX, False).reshape(-1, 2)
    index = {}
    for i, (x, y) in enumerate(pts.tolist()):
        index.setdefault((x, y), i)
    cuts = sorted({index[(int(x), int(y))] for x, y in poly if (int(x), int(y)) in index} | {0, len(chain) - 1})
    return [chain[a : b + 1] for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]


def piece_from_seam(chain: np.ndarray, crossing: Callable, tau_of: Callable, hw: float):
    """The crossing (``crossing``'s answer: sigma at the seam, points) of the piece of ``chain``
    that starts at the seam's band, ``tau_of`` giving its points' distance (px) from the seam's
    centre line on the side looked at; None when no piece is one."""
    best, best_tau = None, np.inf
    for piece in corner_pieces(chain):
        found = crossing(piece)
        if not isinstance(found, tuple):
            continue
        tau_in = float(np.min(tau_of(found[1])))
        if tau_in <= hw + 1.0 + NEAR_SEAM_PX and tau_in < best_tau:
            best, best_tau = found, tau_in
    return best


#: The two sides' pieces must meet the seam this close (px along it) to each other: the plates'
#: ends flush, as at a butt joint's end (a lap's upper plate ends a step's height away; an edge
#: of clutter meets the seam anywhere)
SIDES_AGREE_PX = 2.0


def agreeing_sides(candidates: dict) -> dict:
    """From ``candidates`` (side -> [(sigma at the seam, points)]), each side's nearest (the
    lowest sigma, as for straight chains) when both sides have one and the two meet the seam
    within SIDES_AGREE_PX; else {} (no boundary)."""
    nearest = {side: min(c, key=lambda c: c[0]) for side, c in candidates.items() if c}
    if len(nearest) < 2 or abs(nearest[-1][0] - nearest[1][0]) > SIDES_AGREE_PX:
        return {}
    return nearest
