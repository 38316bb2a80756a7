"""Bjøntegaard deltas on synthetic curves with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from codec.bench.bdrate import METHODS, _pchip_integral, bd_all, bd_psnr, bd_rate

# A plausible concave RD curve: kbit/s and dB.
ANCHOR = [(10.0, 24.0), (16.0, 26.5), (28.0, 29.2), (50.0, 32.0), (90.0, 34.6)]


def scaled(curve, rate=1.0, db=0.0):
    return [(r * rate, p + db) for r, p in curve]


@pytest.mark.parametrize("method", METHODS)
def test_identical_curves_give_zero(method):
    assert bd_rate(ANCHOR, ANCHOR, method).value == pytest.approx(0.0, abs=1e-9)
    assert bd_psnr(ANCHOR, ANCHOR, method).value == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_half_the_rate_at_equal_psnr_is_minus_fifty_percent(method):
    res = bd_rate(ANCHOR, scaled(ANCHOR, rate=0.5), method)
    assert res.overlap
    assert res.value == pytest.approx(-50.0, abs=1e-6)
    assert bd_rate(ANCHOR, scaled(ANCHOR, rate=2.0), method).value == pytest.approx(100.0, abs=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_one_db_more_at_equal_rate_is_plus_one_db(method):
    res = bd_psnr(ANCHOR, scaled(ANCHOR, db=1.0), method)
    assert res.overlap
    assert res.value == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_disjoint_curves_are_not_a_number(method):
    low = [(1.0, 15.0), (2.0, 16.0), (3.0, 16.5)]  # far below ANCHOR in rate and in PSNR
    for res in (bd_rate(ANCHOR, low, method), bd_psnr(ANCHOR, low, method)):
        assert not res.overlap
        assert res.value is None
        assert "do not overlap" in res.note
        assert res.text().startswith("n/a")


def test_point_order_does_not_matter():
    shuffled = [ANCHOR[i] for i in (3, 0, 4, 2, 1)]
    test = scaled(ANCHOR, rate=0.8, db=0.3)
    for method in METHODS:
        assert bd_rate(ANCHOR, test, method).value == pytest.approx(bd_rate(shuffled, test, method).value)


def test_partial_overlap_integrates_the_shared_interval():
    # The test curve covers only the upper part of the anchor's PSNR range.
    test = scaled(ANCHOR[2:], rate=0.5)
    res = bd_rate(ANCHOR, test, "pchip")
    assert res.interval == pytest.approx((29.2, 34.6))
    assert res.value < 0


def test_pchip_integral_matches_scipy():
    interpolate = pytest.importorskip("scipy.interpolate")
    x = np.log10([r for r, _ in ANCHOR])
    y = np.array([p for _, p in ANCHOR])
    ref = interpolate.PchipInterpolator(x, y).integrate(x[1] + 0.01, x[-1] - 0.02)
    assert _pchip_integral(x, y, x[1] + 0.01, x[-1] - 0.02) == pytest.approx(ref, rel=1e-12)


def test_bd_all_is_json_ready():
    out = bd_all(ANCHOR, scaled(ANCHOR, rate=0.5))
    assert set(out) == {"bd_rate_cubic", "bd_psnr_cubic", "bd_rate_pchip", "bd_psnr_pchip"}
    assert out["bd_rate_cubic"]["value"] == pytest.approx(-50.0)
    assert out["bd_psnr_pchip"]["value"] > 0


def test_a_single_point_gives_no_number():
    for res in (bd_rate([(12.0, 27.0)], ANCHOR), bd_psnr(ANCHOR, [(12.0, 27.0), (12.0, 27.0)])):
        assert not res.overlap and res.value is None and "fewer than two" in res.note


def test_bad_values_are_an_error():
    with pytest.raises(ValueError):
        bd_rate([(0.0, 20.0), (1.0, 21.0)], ANCHOR)
