"""The plates' top-edge step (the jog) measured again along the coarse boundary's direction.

Each side's top edge line is fitted over ~12 px beside the seam band and extrapolated to the
seam's centre line; texture beside the edge tilts both sides' short fits the same way and the two
lines then cross the seam apart: a "step" of a flush butt joint (outside rendered case_001: 2.0
px, refused as a lap). Held parallel to the coarse boundary lines (given here: the truth), the
fits measure where each line is; two pieces of one line show no step, two parallel lines a
stagger apart keep it, and a side whose edge lies beyond the held fit's reach is not trusted.
"""

from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from swpd.vision import edge_slope, occlusion
from swpd.vision.end import STEP_JOG_PX, TOP_EDGE_ACROSS_PX, _TopEdgeFits
from vision_synth import butt_joint

SWP = np.array([400.3, 240.6])
U = np.array([1.0, 0.0])  # along the seam, outwards (the plates lie at x < SWP x)
NRM = np.array([0.0, 1.0])


@dataclass
class _Band:
    """The seam band's profile as the top-edge fits use it: its centre line and residual."""

    rms: float = 2.0

    def centre(self, s):
        return np.zeros_like(np.asarray(s, float))


def _flush_edge_with_smudges(depth: float, stagger: float = 0.0, seed: int = 0):
    """A horizontal butt seam ending at a vertical top edge; the lower plate ends ``stagger`` px
    short. Dark smudges on the plates along their edges, one near the seam above it and one far
    from it below: both sides' short edge fits tilt the same way."""
    kw = dict(size=(640, 480), swp=tuple(SWP), plate_width=80.0, length=220.0, gap=2.5, gap_level=30.0,
              table=200.0, blur=0.0)
    upper, _ = butt_joint(**kw, plate_a=150.0, plate_b=140.0)
    shorter = {**kw, "swp": (SWP[0] - stagger, SWP[1]), "length": 220.0 - stagger}
    lower, _ = butt_joint(**shorter, plate_a=150.0, plate_b=140.0)
    img = upper.astype(np.float64)
    split = int(round(SWP[1]))
    img[split + 1:] = lower[split + 1:]
    X, Y = np.meshgrid(np.arange(640.0), np.arange(480.0))
    for tc, end_x in ((-5.0, SWP[0]), (13.0, SWP[0] - stagger)):
        inside_by = end_x - X  # px inside that plate's end
        g = depth * np.exp(-(((Y - SWP[1]) - tc) / 3.0) ** 2) * np.exp(-np.clip(inside_by, 0, None) / 2.5)
        img = np.where((inside_by >= 0) & (np.abs(Y - SWP[1]) > 1.5), img - g, img)
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 0.7) + np.random.default_rng(seed).normal(0, 1.5, img.shape)
    return np.clip(np.round(img), 0, 255)


def _patch(img):
    ys, xs = np.mgrid[int(SWP[1]) - 26:int(SWP[1]) + 27, int(SWP[0]) - 26:int(SWP[0]) + 27]
    d = np.stack([xs.ravel() - SWP[0], ys.ravel() - SWP[1]], 1)
    return d @ U, d @ NRM, img[ys.ravel(), xs.ravel()].astype(np.float64)


def _fits(beta):
    return _TopEdgeFits(beta, _Band(), edges_off=3.0, light=False)


def _free_jog(fits, sg, tu, vals):
    res, _ = fits.fit(sg, tu, vals, TOP_EDGE_ACROSS_PX)
    return abs(res[1][0] - res[-1][0])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_line_tilted_by_texture_shows_no_step_at_the_coarse_slope(seed):
    sg, tu, vals = _patch(_flush_edge_with_smudges(60.0, seed=seed))
    fits = _fits({-1: (0.0, 0.0), 1: (0.0, 0.0)})  # the coarse lines: the true edge
    jog = _free_jog(fits, sg, tu, vals)
    assert jog > STEP_JOG_PX  # the short fits see a step the image does not have
    assert edge_slope.jog_at_coarse_slope(fits, sg, tu, vals, TOP_EDGE_ACROSS_PX, jog) < 0.6


def test_a_stagger_keeps_its_step_at_the_coarse_slope():
    sg, tu, vals = _patch(_flush_edge_with_smudges(60.0, stagger=3.0))
    fits = _fits({-1: (0.0, 0.0), 1: (-3.0, 0.0)})  # each side's own coarse line
    jog = _free_jog(fits, sg, tu, vals)
    assert edge_slope.jog_at_coarse_slope(fits, sg, tu, vals, TOP_EDGE_ACROSS_PX, jog) > 2.5


def test_a_stagger_is_not_erased_when_both_sides_have_one_sides_coarse_line():
    # one side's chain crossed the corridor, the other side uses its line: that side's own edge
    # lies stepped off the held fit's line and the step must not vanish
    sg, tu, vals = _patch(_flush_edge_with_smudges(0.0, stagger=5.0))
    fits = _fits({-1: (0.0, 0.0), 1: (0.0, 0.0)})
    jog = _free_jog(fits, sg, tu, vals)
    assert jog > STEP_JOG_PX
    assert edge_slope.jog_at_coarse_slope(fits, sg, tu, vals, TOP_EDGE_ACROSS_PX, jog) > STEP_JOG_PX


# --- the occlusion walk along the coarse boundary's direction ---------------------------------

WALK_SWP = (400.3, 300.6)
PLATE_W = 150.0


def _long_edge(occluder: bool):
    """Plates 150 px wide each side of the seam, their ends on a vertical line; with ``occluder``
    a bright object beyond that line from the upper plate's far corner on (its silhouette runs on
    along the line). Returns the image and the upper corner at the seam."""
    img, truth = butt_joint(size=(640, 600), swp=WALK_SWP, plate_width=PLATE_W, length=220.0, gap=2.5, gap_level=30.0,
                            table=200.0, plate_a=150.0, plate_b=140.0, noise=1.5, blur=0.7)
    img = img.astype(np.float64)
    if occluder:
        img[: int(WALK_SWP[1] - PLATE_W - 2), int(WALK_SWP[0]) + 1:] = 250.0
    return img, np.asarray(truth["corners"][0])


@pytest.fixture
def straight_walks(monkeypatch):
    # the straight walks only: the edge tracker is the other remedy for a drifting line
    monkeypatch.setattr(occlusion, "TRACK_EDGE", False)


def _drifted(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([np.sin(a), -np.cos(a)])  # up the edge, 2 deg off it towards the table


def _walks(img, corner, true_dir, u):
    return edge_slope.occlusion_walks(occlusion._boundary_ends_at_plate, img, corner, (_drifted(2.0), true_dir), u)


def test_a_walk_drifted_off_the_edge_is_walked_again_along_the_coarse_direction(straight_walks):
    img, corner = _long_edge(False)
    u, true_dir = np.array([1.0, 0.0]), np.array([0.0, -1.0])
    assert occlusion._boundary_ends_at_plate(img, corner, _drifted(2.0), u) < 0.5  # a "corner" mid-edge
    assert _walks(img, corner, true_dir, u) > 0.9


def test_an_occluder_past_the_corner_is_still_seen(straight_walks):
    img, corner = _long_edge(True)
    u, true_dir = np.array([1.0, 0.0]), np.array([0.0, -1.0])
    assert occlusion._boundary_ends_at_plate(img, corner, true_dir, u) < 0.1
    # the drifted walk's early "corner" and the coarse walk's occluder: not the more lenient one
    assert _walks(img, corner, true_dir, u) < 0.5
