"""A tee's web face is told by its width beside the crevice, in pixels of a small or far view too."""

from types import SimpleNamespace

import numpy as np

from swpd.vision import stepped


def _tee_view(face_px: int):
    """A horizontal crevice (rows 99-101) ending at x = 150; the flange below it (level 180), above
    it a web face ``face_px`` rows high (level 90), then the web's bright top (250)."""
    img = np.full((200, 200), 60, np.uint8)
    img[102:160, 20:151] = 180
    img[99:102, 20:151] = 40
    img[99 - face_px : 99, 20:151] = 90
    img[60 : 99 - face_px, 20:151] = 250
    prof = SimpleNamespace(centre=lambda s: np.zeros_like(np.asarray(s, float)), width=2.0)
    geo = SimpleNamespace(prof=prof, res={1: (0.0, 0.0, None), -1: (0.0, 0.0, None)},
                          o=np.array([150.0, 100.0]), u=np.array([1.0, 0.0]), nrm=np.array([0.0, 1.0]))
    return img, geo


def test_a_nine_pixel_web_face_is_a_web_face():
    # (a 768x576 view at 800 mm: the web's face ~9 px beside the crevice)
    img, geo = _tee_view(9)
    assert stepped._web_face_beside(img, geo, lower=1)


def test_a_face_a_few_pixels_wide_is_not_a_web():
    # a lap's step face or a V-groove's bevel beside the band
    img, geo = _tee_view(4)
    assert not stepped._web_face_beside(img, geo, lower=1)
