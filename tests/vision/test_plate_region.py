"""Plate regions (:mod:`swpd.vision.plate_region`): areas of the closing that differ from the table."""

import numpy as np

from swpd.vision import plate_region


def _table(shape=(240, 320), level=120.0, noise=2.0, seed=1):
    rng = np.random.default_rng(seed)
    return np.full(shape, level, np.float32) + rng.normal(0, noise, shape).astype(np.float32)


def _u8(a):
    return np.clip(np.round(a), 0, 255).astype(np.uint8)


def test_a_dark_and_a_bright_plate_are_regions_the_table_is_not():
    img = _table()
    img[40:90, 40:120] = 50.0     # dark on the table
    img[140:200, 180:280] = 220.0  # bright on the table
    pr = plate_region.plate_regions(_u8(img))
    assert abs(pr.table_level - 120) <= 2
    levels = sorted(round(r.level) for r in pr.regions)
    assert len(levels) == 2 and abs(levels[0] - 50) <= 3 and abs(levels[1] - 220) <= 3
    for r in pr.regions:
        ys, xs = np.nonzero(r.mask)
        assert r.border_share == 0.0
        # the region is the plate (the median filter rounds its corners by a px or two)
        assert abs(r.area - (50 * 80 if r.level < 120 else 60 * 100)) < 0.05 * r.area
        assert ys.min() >= 38 and (xs.max() <= 122 or xs.min() >= 178)


def test_a_slow_change_of_the_tables_level_is_no_region():
    # vignetting: the table 15 % darker at the border than in the middle
    h, w = 240, 320
    yy, xx = np.mgrid[0:h, 0:w]
    r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
    img = _table() * (1.0 - 0.075 * r2)
    assert plate_region.plate_regions(_u8(img)).regions == []


def test_a_plate_filling_most_of_the_view_is_not_told_from_the_table():
    img = _table(level=60.0)
    img[10:230, 10:310] = 200.0
    pr = plate_region.plate_regions(_u8(img))
    assert all(r.area < plate_region.TABLE_AREA_SHARE * img.size for r in pr.regions)
    assert all(r.level < 150 for r in pr.regions)   # (the plate itself is not among them)
