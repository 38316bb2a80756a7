"""Bjøntegaard delta rate and delta PSNR between two rate-distortion curves.

A curve is a list of ``(rate, psnr)`` points (any rate unit, PSNR in dB), in any order.

* **BD-rate** (VCEG-M33, Bjøntegaard 2001): fit log10(rate) as a function of PSNR for each
  curve, integrate both fits over the PSNR interval the two curves share, and turn the mean
  difference back into a rate ratio: ``(10**mean_diff - 1) * 100`` %, the average rate change
  of the *test* curve against the *anchor* at equal quality. Negative is better (fewer bits).
* **BD-PSNR**: the same with the roles swapped: PSNR as a function of log10(rate), integrated
  over the shared log-rate interval; the mean PSNR gain of the test curve at equal rate, in dB.

Two interpolations are offered:

* ``"cubic"``: a least-squares polynomial of degree 3 through the points (degree ``n - 1``
  for fewer than four points), as in VCEG-M33 and its widely used ``bjontegaard2`` script;
* ``"pchip"``: piecewise cubic Hermite interpolation (Fritsch-Carlson slopes, as in
  ``scipy.interpolate.PchipInterpolator``), the refinement of VCEG-AL22 (Bjøntegaard 2008) that
  JCT-VC common test conditions use; it passes through every point and never overshoots.

Where the curves share no interval (one lives entirely below the other's lowest rate, say), or
a curve has fewer than two distinct points, the result has ``overlap=False`` and
``value=None``, with a ``note`` saying why: a number would be an extrapolation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

METHODS = ("cubic", "pchip")

Curve = Sequence[tuple[float, float]]


@dataclass
class BDResult:
    """One Bjøntegaard delta: ``value`` (% for BD-rate, dB for BD-PSNR) or None without overlap.

    ``interval`` is the shared interval integrated over (PSNR in dB for BD-rate, log10 rate for
    BD-PSNR), or the two curves' disjoint ranges when they do not overlap; ``note`` says why a
    value is missing.
    """

    metric: str
    method: str
    overlap: bool
    value: float | None
    interval: tuple[float, float] | None
    note: str = ""

    def to_dict(self) -> dict:
        return asdict(self)

    def text(self, digits: int = 1) -> str:
        if self.value is None:
            return f"n/a ({self.note})"
        unit = " %" if self.metric == "bd_rate" else " dB"
        return f"{self.value:+.{digits}f}{unit}"


def _points(curve: Curve, name: str) -> tuple[np.ndarray, np.ndarray]:
    arr = np.asarray(list(curve), dtype=np.float64).reshape(-1, 2) if len(curve) else np.zeros((0, 2))
    rate, psnr = arr[:, 0], arr[:, 1]
    if np.any(rate <= 0) or not np.all(np.isfinite(arr)):
        raise ValueError(f"the {name} curve has a non-positive or non-finite value")
    return np.log10(rate), psnr


def _unique_sorted(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sort by x; points sharing an x are averaged (an interpolant needs distinct abscissae)."""
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    ux, inverse = np.unique(x, return_inverse=True)
    uy = np.bincount(inverse, weights=y) / np.bincount(inverse)
    return ux, uy


def _pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Fritsch-Carlson derivatives at the knots (scipy's PchipInterpolator rule)."""
    h = np.diff(x)
    delta = np.diff(y) / h
    n = len(x)
    d = np.zeros(n)
    if n == 2:
        d[:] = delta[0]
        return d
    for k in range(1, n - 1):
        if delta[k - 1] * delta[k] > 0:
            w1, w2 = 2 * h[k] + h[k - 1], h[k] + 2 * h[k - 1]
            d[k] = (w1 + w2) / (w1 / delta[k - 1] + w2 / delta[k])

    def end(h0: float, h1: float, m0: float, m1: float) -> float:
        s = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        if np.sign(s) != np.sign(m0):
            return 0.0
        if np.sign(m0) != np.sign(m1) and abs(s) > 3 * abs(m0):
            return 3 * m0
        return s

    d[0] = end(h[0], h[1], delta[0], delta[1])
    d[-1] = end(h[-1], h[-2], delta[-1], delta[-2])
    return d


def _pchip_integral(x: np.ndarray, y: np.ndarray, lo: float, hi: float) -> float:
    """Exact integral over [lo, hi] (inside [x0, xn]) of the PCHIP interpolant of (x, y)."""
    d = _pchip_slopes(x, y)
    total = 0.0
    for k in range(len(x) - 1):
        a, b = max(lo, x[k]), min(hi, x[k + 1])
        if b <= a:
            continue
        h = x[k + 1] - x[k]
        # Hermite cubic on [x_k, x_k+1] in t = (x - x_k): c0 + c1 t + c2 t^2 + c3 t^3.
        m0, m1 = d[k], d[k + 1]
        slope = (y[k + 1] - y[k]) / h
        c0, c1 = y[k], m0
        c2 = (3 * slope - 2 * m0 - m1) / h
        c3 = (m0 + m1 - 2 * slope) / (h * h)
        poly = np.polynomial.Polynomial([c0, c1, c2, c3]).integ()
        total += poly(b - x[k]) - poly(a - x[k])
    return float(total)


def _integral(x: np.ndarray, y: np.ndarray, lo: float, hi: float, method: str) -> float:
    if method == "cubic":
        degree = min(3, len(x) - 1)
        coeffs = np.polyfit(x, y, degree)
        p = np.polyint(coeffs)
        return float(np.polyval(p, hi) - np.polyval(p, lo))
    if method == "pchip":
        return _pchip_integral(x, y, lo, hi)
    raise ValueError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")


def _delta(xa, ya, xt, yt, metric: str, method: str, what: str) -> BDResult:
    xa, ya = _unique_sorted(xa, ya)
    xt, yt = _unique_sorted(xt, yt)
    if len(xa) < 2 or len(xt) < 2:
        return BDResult(metric, method, False, None, None, f"a curve has fewer than two distinct {what} values")
    lo, hi = max(xa[0], xt[0]), min(xa[-1], xt[-1])
    if hi <= lo:
        return BDResult(
            metric,
            method,
            False,
            None,
            None,
            f"the curves do not overlap in {what}: anchor {xa[0]:.3g}..{xa[-1]:.3g}, test {xt[0]:.3g}..{xt[-1]:.3g}",
        )
    diff = (_integral(xt, yt, lo, hi, method) - _integral(xa, ya, lo, hi, method)) / (hi - lo)
    return BDResult(metric, method, True, float(diff), (float(lo), float(hi)))


def bd_rate(anchor: Curve, test: Curve, method: str = "cubic") -> BDResult:
    """Average rate difference (%) of ``test`` against ``anchor`` at equal PSNR."""
    la, pa = _points(anchor, "anchor")
    lt, pt = _points(test, "test")
    res = _delta(pa, la, pt, lt, "bd_rate", method, "PSNR (dB)")
    if res.value is not None:
        res.value = float((10.0**res.value - 1.0) * 100.0)
    return res


def bd_psnr(anchor: Curve, test: Curve, method: str = "cubic") -> BDResult:
    """Average PSNR difference (dB) of ``test`` against ``anchor`` at equal rate."""
    la, pa = _points(anchor, "anchor")
    lt, pt = _points(test, "test")
    res = _delta(la, pa, lt, pt, "bd_psnr", method, "rate")
    if "do not overlap" in res.note:
        # Say it in rate units, not log10.
        res.note = (
            f"the curves do not overlap in rate: anchor {10 ** la.min():.3g}..{10 ** la.max():.3g}, "
            f"test {10 ** lt.min():.3g}..{10 ** lt.max():.3g}"
        )
    return res


def bd_all(anchor: Curve, test: Curve) -> dict[str, dict]:
    """BD-rate and BD-PSNR by both methods, as a JSON-ready dict keyed ``bd_rate_cubic`` etc."""
    out = {}
    for method in METHODS:
        out[f"bd_rate_{method}"] = bd_rate(anchor, test, method).to_dict()
        out[f"bd_psnr_{method}"] = bd_psnr(anchor, test, method).to_dict()
    return out
