"""The occlusion walk past a plate's corner: a table's broad shading along the boundary line is
not an occluder's silhouette; a crisp edge there still is.

Synthetic butt joints with exact truth: two bright plates on a darker table whose brightness
ramps across the plates' end line (a brushed table's broad streak, a shading gradient lying along
the boundary, as in the outside rendered pairs). Past the plates' corners that ramp lies on the
boundary line; the walk used to read it as an occluder's edge running on over the table and
refused a clear SWP. A crisp step of the same height at the same place (an object's silhouette)
must still refuse it.
"""

import numpy as np
import pytest

from swpd.config import VisionSettings
from swpd.vision import detect_swp
from swpd.vision import silhouette
from vision_synth import butt_joint

SWP = (420.3, 290.6)
SCENE = dict(size=(768, 576), swp=SWP, plate_width=90.0, length=260.0, gap=2.5, gap_level=40.0,
             plate_a=175.0, plate_b=165.0)


def _on_table(table: np.ndarray, noise: float = 1.5, blur: float = 0.7, seed: int = 3):
    """The butt joint's plates laid on ``table`` (a float image), blurred and noisy."""
    import cv2

    plates, truth = butt_joint(**SCENE, table=0.0, blur=0.0)
    mask, _ = butt_joint(**{**SCENE, "plate_a": 255.0, "plate_b": 255.0, "gap_level": 255.0}, table=0.0, blur=0.0)
    m = mask.astype(np.float64) / 255.0
    img = m * plates + (1.0 - m) * table
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), blur)
    img = img + np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8), np.asarray(truth["swp"])


def _table_across_end_line(scale_px: float, amplitude: float = 25.0, level: float = 60.0) -> np.ndarray:
    """A table brighter on the plates' side of their end line (x = SWP x) than beyond it: a tanh
    ramp of ``scale_px`` (broad shading) or a crisp step (scale ~0.5 px). Past the corner the
    table on the plates' side stays darker than midway between plate and table beyond (the walk
    sees the corner there) and the step is a third of the plate's contrast."""
    w, h = SCENE["size"]
    x = np.arange(w, dtype=np.float64)[None, :].repeat(h, 0)
    return level + amplitude * np.tanh((SWP[0] - x) / scale_px)


def test_broad_shading_along_the_boundary_past_the_corner_is_not_an_occluder():
    img, truth = _on_table(_table_across_end_line(5.0))
    det = detect_swp(img, VisionSettings())
    assert det.ok, (det.reason, det.factors)
    assert det.factors["occlusion"] >= 0.8
    # (the table's ramp right beyond the plates' edge biases the top-edge fits a little)
    assert np.linalg.norm(np.subtract(det.swp_px, truth)) < 0.6


def test_a_crisp_edge_on_the_boundary_past_the_corner_still_refuses():
    # the same height of step, crisp: an object's silhouette running on along the line
    img, _ = _on_table(_table_across_end_line(0.5))
    det = detect_swp(img, VisionSettings())
    assert not det.ok
    assert det.factors.get("occlusion", 1.0) < 0.5, det.factors


@pytest.mark.parametrize("scale_px, crisp", [(0.5, True), (1.0, True), (8.0, False), (12.0, False)])
def test_crisp_step_tells_a_silhouette_from_a_ramp(scale_px, crisp):
    # an across profile of the tail: a step of 40 grey, crisp or a broad ramp, and pixel noise
    h, w = 60, 80
    x = np.arange(w, dtype=np.float64)[None, :].repeat(h, 0)
    grey = 100.0 + 20.0 * np.tanh((x - 40.0) / scale_px) + np.random.default_rng(1).normal(0, 2.0, (h, w))
    tail = np.stack([np.full(15, 40.0), np.arange(10.0, 40.0, 2.0)], 1)
    edge = silhouette.crisp_step(grey, tail, np.array([1.0, 0.0]), 1.0)
    if crisp:
        assert edge.crisp > 0.4 * 40.0 and abs(edge.offset_px) <= 1
    else:
        assert edge.crisp < 0.12 * 40.0

