"""One image's dark-line maps (swpd.vision.seam.LineMaps): made once, the same seams found.

A detection searches one image for its seam several times (the first pass, the retried ranks of
:mod:`swpd.vision.seam_retry`, the lap and tee analyses of auto mode, the other view's joint in a
pair); the ridge map and its components depend only on the image and the scale.
"""

import numpy as np

from swpd.config import VisionSettings
from swpd.vision import seam
from swpd.vision import swp as vswp
from vision_synth import butt_joint
from test_slot_under_plate import _slotted

S = VisionSettings()


def _count_maps(monkeypatch) -> list:
    made = []
    real = seam._line_map

    def counting(grey, settings, scale):
        made.append(scale)
        return real(grey, settings, scale)

    monkeypatch.setattr(seam, "_line_map", counting)
    return made


def test_ranked_searches_share_one_map_and_find_the_same_lines(monkeypatch):
    img, _ = _slotted(seam=True, slot_x=380.0)
    alone = [seam._find_seam_at(img, S, 2, seam.FIRST_PASS_DEPTH_MAD, rank)[0] for rank in range(3)]
    made = _count_maps(monkeypatch)
    maps = seam.LineMaps(img)
    shared = [seam._find_seam_at(img, S, 2, seam.FIRST_PASS_DEPTH_MAD, rank, maps)[0] for rank in range(3)]
    assert made == [2]
    for a, b in zip(alone, shared, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            assert np.array_equal(a.points, b.points) and a.s_lo == b.s_lo and a.s_hi == b.s_hi


def test_another_image_gets_its_own_map(monkeypatch):
    img, _ = butt_joint(size=(640, 480), swp=(400.0, 240.0), length=220)
    other = img.copy()
    maps = seam.LineMaps(img)
    made = _count_maps(monkeypatch)
    seam._find_seam(img, S, maps)
    seam._find_seam(other, S, maps)
    seam._find_seam(img, S, maps)
    assert made == [2, 2]


def test_a_detection_makes_each_scale_once_whatever_it_retries(monkeypatch):
    img, _ = _slotted(seam=True, slot_x=380.0)
    made = _count_maps(monkeypatch)
    vswp.detect_swp(img, S)
    assert sorted(made) == sorted(set(made)), made
