"""The hot path's stand-ins for numpy functions (swpd.vision.fit.vander, line_polyfit,
linspace) give numpy's own results bit for bit: they exist only to skip numpy's wrappers, and
a last-bit difference would move detections (the fingerprints of bench/fingerprint_detect.py)."""

import warnings

import numpy as np
import pytest

from swpd.vision import fit


def _cases(seed: int, n_cases: int = 400):
    rng = np.random.default_rng(seed)
    for i in range(n_cases):
        n = int(rng.integers(2, 40))
        x = rng.normal(size=n) * rng.uniform(0.1, 100)
        y = rng.normal(size=n) * 50
        if i % 3 == 0:  # whole and half pixels, signed zeros among them (LAPACK tells -0.0 apart)
            x = np.round(x / 10) * 0.5
            x[rng.integers(0, n)] = -0.0
        if i % 5 == 0:
            y = np.round(y / 30)
        yield x, y


def _bits(v) -> list[str]:
    return [repr(float(a)) for a in np.ravel(v)]


@pytest.mark.parametrize("seed", [1, 2])
def test_line_polyfit_is_np_polyfit(seed):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for x, y in _cases(seed):
            try:
                want = np.polyfit(x, y, 1)
            except np.linalg.LinAlgError:
                with pytest.raises(np.linalg.LinAlgError):
                    fit.line_polyfit(x, y)
                continue
            assert _bits(fit.line_polyfit(x, y)) == _bits(want)


def test_line_polyfit_warns_as_np_polyfit_on_a_rank_deficient_line():
    x = np.array([2.0, 2.0, 2.0])
    with pytest.warns(np.exceptions.RankWarning):
        fit.line_polyfit(x, np.array([1.0, 2.0, 3.0]))


def test_vander_is_np_vander():
    for x, _ in _cases(3, 100):
        for n in range(1, 6):
            got = fit.vander(x, n)
            assert got.dtype == np.float64 and got.flags.c_contiguous
            assert _bits(got) == _bits(np.vander(x, n))


@pytest.mark.parametrize("start, stop, num", [(0.0, 1.0, 2), (-3.25, 7.5, 23), (5.0, -2.0, 15), (1.0, 1.0, 4),
                                              (np.float64(-70.65), np.float64(58.7), 260), (0.0, 5e-324, 3)])
def test_linspace_is_np_linspace(start, stop, num):
    assert _bits(fit.linspace(start, stop, num)) == _bits(np.linspace(start, stop, num))
