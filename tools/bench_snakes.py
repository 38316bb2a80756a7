"""Benchmark facecodec's snake against scikit-image's ``active_contour`` on synthetic objects.

Cases: a disk (r = 25), an eye-sized ellipse (10 x 5 px) and a square (40 px), each clean and with
additive Gaussian noise of variance 10; both implementations get the same uint8 image and the same
initial contour (15 px outside the disk and square, >= 4 px outside the ellipse).  Accuracy is the
distance from the converged contour (its polygon, 8 samples per segment) to the true boundary.

``ms`` is the best wall time of ``--repeat`` runs of one whole fit from the uint8 image, the two
implementations taking turns in blocks of 5 runs so that both see the same machine load:

* facecodec: the region of interest (the initial contour's bounding box grown by the case's
  margin, as the FaceTracker does), the squared-profile field on that region
  (:func:`codec.snakes.nearest_edge.nearest_edge_field`:
  upsampling where set, Gaussian smoothing, Sobel, non-maximum suppression, sub-pixel edge
  points) and the snake iterations (each looks up every point's nearest edge point);
* scikit-image: Gaussian smoothing of the full image and ``active_contour`` on it (its own
  Sobel edge image, spline set-up and iterations), with the most accurate settings of a
  parameter sweep per case (printed), unchanged.

facecodec rows add ``fit_ms``, the snake alone on a ready field (the encoder builds one field per
feature region and frame).  The machine may be shared: compare the two sides of one run only.

Usage::

    python tools/bench_snakes.py            # table
    python tools/bench_snakes.py --json     # {"cases": [...], "iteration_us": {...}, ...}

scikit-image works in (row, col); points are converted at its call only.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from codec.snakes.nearest_edge import nearest_edge_field
from codec.snakes.shapes import Shape, circle, ellipse_points
from codec.snakes.snake import Snake, SnakeParams

NOISE_VAR = 10.0


@dataclass(frozen=True)
class Case:
    name: str
    shape: Shape
    size: tuple[int, int]           # (width, height)
    init: np.ndarray
    field: dict                     # facecodec nearest_edge_field settings
    smooth: tuple[float, float]     # facecodec Gaussian σ (px) for the clean and the noisy image
    snake: dict                     # facecodec SnakeParams settings
    sk_sigmas: tuple[float, ...]    # Gaussian σ values in scikit-image's sweep
    margin: float                   # facecodec region of interest: the initial contour's box + margin (px)


BIG_FIELD = dict(edge="sobel", upsample=1)
CASES = [
    Case("disk", Shape.disk(50.3, 49.6, 25.0), (100, 100), circle(50.3, 49.6, 40.0, 64),
         BIG_FIELD, (1.0, 1.5), dict(alpha=0.02, beta=0.02, tol=0.1, check_every=1), (1.0, 2.0, 3.0), 3.0),
    Case("ellipse", Shape.ellipse(16.2, 11.8, 5.0, 2.5), (32, 24), ellipse_points(16.2, 11.8, 9.5, 7.0, 32),
         dict(edge="sobel", upsample=2), (0.5, 0.5),
         dict(alpha=0.01, beta=5.0, tol=0.05, check_every=1),
         (0.5, 1.0, 2.0), 2.0),
    Case("square", Shape.square(50.4, 49.7, 20.0), (100, 100), circle(50.4, 49.7, 45.0, 64),
         BIG_FIELD, (1.0, 1.5), dict(alpha=0.02, beta=0.02, tol=0.2, check_every=1), (1.0, 2.0, 3.0), 3.0),
]
SK_ALPHA = (0.005, 0.015, 0.05)
SK_BETA = (0.1, 1.0, 10.0)
SK_GAMMA = (0.001, 0.01)


def contour_error(shape: Shape, points: np.ndarray) -> tuple[float, float]:
    """(mean, max) distance of the closed polygon through ``points`` to the true boundary."""
    t = np.arange(8)[:, None, None] / 8.0
    dense = (points[None] * (1 - t) + np.roll(points, -1, axis=0)[None] * t).reshape(-1, 2)
    d = shape.distance(dense)
    return float(d.mean()), float(d.max())


def best_ms(fns, repeat: int, block: int = 5) -> list[float]:
    """Fastest of ``repeat`` runs of each function, in ms.

    The machine is shared: the minimum is the least noisy, and the functions take turns, ``block``
    consecutive runs at a time (warm caches, as in a loop of fits), so that each sees the same load
    (timed one after the other, a quiet spell during one side's runs alone skews the ratio).
    """
    best = [np.inf] * len(fns)
    for start in range(0, repeat, block):
        for i, fn in enumerate(fns):
            for _ in range(min(block, repeat - start)):
                t0 = time.perf_counter()
                fn()
                best[i] = min(best[i], time.perf_counter() - t0)
    return [1e3 * t for t in best]


def roi_around(points: np.ndarray, margin: float) -> tuple[int, int, int, int]:
    """(x, y, w, h) of the box around ``points`` grown by ``margin`` px (as the FaceTracker does)."""
    (x0, y0), (x1, y1) = points.min(axis=0).tolist(), points.max(axis=0).tolist()
    x0, y0 = math.floor(x0 - margin), math.floor(y0 - margin)
    return x0, y0, math.ceil(x1 + margin) - x0 + 1, math.ceil(y1 + margin) - y0 + 1


def run_fc(case: Case, image: np.ndarray, noisy: bool, repeat: int):
    """(row without ``ms``, the timed whole fit)."""
    snake = Snake(SnakeParams(record_energy=False, **case.snake))
    smooth_sigma = case.smooth[noisy]

    def fit():
        roi = roi_around(case.init, case.margin)
        return snake.fit(nearest_edge_field(image, smooth_sigma=smooth_sigma, roi=roi, **case.field), case.init)

    result = fit()
    mean_px, max_px = contour_error(case.shape, result.points)
    field = nearest_edge_field(image, smooth_sigma=smooth_sigma, roi=roi_around(case.init, case.margin), **case.field)
    row = dict(case=case.name, noisy=noisy, impl="fc", mean_px=mean_px, max_px=max_px,
               iterations=result.iterations, fit_ms=best_ms([lambda: snake.fit(field, case.init)], repeat)[0])
    return row, fit


class _CountingSpline:
    """Wraps scikit-image's spline class to count its evaluations (two per iteration)."""

    calls = 0

    def __init__(self, module):
        self.module, self.original = module, module.RectBivariateSpline
        counter = self

        class Counting(self.original):
            def __call__(self, *args, **kwargs):
                counter.calls += 1
                return super().__call__(*args, **kwargs)

        self.counting = Counting

    def __enter__(self):
        self.calls = 0
        self.module.RectBivariateSpline = self.counting
        return self

    def __exit__(self, *exc):
        self.module.RectBivariateSpline = self.original


def run_skimage(case: Case, image: np.ndarray, noisy: bool):
    """(row without ``ms``, best setting of the sweep, the timed fit at that setting)."""
    import skimage.segmentation.active_contour_model as acm
    from skimage.filters import gaussian
    from skimage.segmentation import active_contour

    init_rc = case.init[:, ::-1].copy()

    def fit(sigma, alpha, beta, gamma):
        smoothed = gaussian(image, sigma=sigma, preserve_range=False)
        rc = active_contour(smoothed, init_rc, alpha=alpha, beta=beta, gamma=gamma, w_line=0.0, w_edge=1.0,
                            max_px_move=1.0, max_num_iter=2500, convergence=0.1,
                            boundary_condition="periodic")
        return rc[:, ::-1]

    best = None
    for setting in itertools.product(case.sk_sigmas, SK_ALPHA, SK_BETA, SK_GAMMA):
        err = contour_error(case.shape, fit(*setting))
        if best is None or err[0] < best[0][0]:
            best = (err, setting)
    (mean_px, max_px), setting = best
    with _CountingSpline(acm) as counter:
        fit(*setting)
    row = dict(case=case.name, noisy=noisy, impl="skimage", mean_px=mean_px, max_px=max_px,
               iterations=counter.calls // 2)
    return row, dict(zip(("sigma", "alpha", "beta", "gamma"), setting)), lambda: fit(*setting)


def iteration_us(points: int = 64, repeat: int = 100) -> dict:
    """Best-of-``repeat`` time per iteration of 200-iteration fits of a ``points``-point snake.

    Many short runs: on a shared machine their minimum is the least disturbed.
    """
    case = CASES[0]
    field = nearest_edge_field(case.shape.render(*case.size), **case.field)
    init = circle(case.shape.cx, case.shape.cy, 40.0, points)
    out = {"points": points}
    for key, record in (("no_energy", False), ("with_energy", True)):
        snake = Snake(SnakeParams(tol=-1.0, max_iter=200, record_energy=record))
        best = np.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            res = snake.fit(field, init)
            best = min(best, (time.perf_counter() - t0) / res.iterations)
        out[key] = 1e6 * best
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--repeat", type=int, default=50, help="timed repetitions per fit, both sides (best is reported)")
    args = ap.parse_args(argv)

    rows, sweep = [], {}
    for case in CASES:
        for noisy in (False, True):
            image = case.shape.render(*case.size, noise_var=NOISE_VAR if noisy else 0.0, seed=7)
            fc_row, fc_fit = run_fc(case, image, noisy, args.repeat)
            sk_row, setting, sk_fit = run_skimage(case, image, noisy)
            fc_row["ms"], sk_row["ms"] = best_ms([fc_fit, sk_fit], args.repeat)
            rows += [fc_row, sk_row]
            sweep[f"{case.name}{'-noisy' if noisy else ''}"] = setting
    it = iteration_us()
    report = {"cases": rows, "iteration_us": it, "skimage_best_settings": sweep,
              "fc_settings": {c.name: {**c.field, "smooth_sigma": c.smooth, **c.snake} for c in CASES},
              "skimage_sweep": {"sigma": "per case " + ", ".join(f"{c.name} {c.sk_sigmas}" for c in CASES),
                                "alpha": SK_ALPHA, "beta": SK_BETA, "gamma": SK_GAMMA,
                                "fixed": "w_line=0 w_edge=1 max_px_move=1 max_num_iter=2500 convergence=0.1"}}
    if args.json:
        json.dump(report, sys.stdout, indent=1)
        print()
        return 0
    print(f"{'case':8s} {'noisy':5s} {'impl':7s} {'mean_px':>8s} {'max_px':>7s} {'iters':>6s} {'ms':>8s} "
          f"{'speedup':>8s} {'fit_ms':>7s}")
    for fc, sk in zip(rows[::2], rows[1::2]):
        for r in (fc, sk):
            speed = f"{sk['ms'] / fc['ms']:7.1f}x" if r is fc else ""
            fit_ms = f"{r['fit_ms']:7.2f}" if r is fc else ""
            print(f"{r['case']:8s} {str(r['noisy']):5s} {r['impl']:7s} {r['mean_px']:8.3f} {r['max_px']:7.3f} "
                  f"{r['iterations']:6d} {r['ms']:8.2f} {speed:>8s} {fit_ms:>7s}")
    print(f"\none iteration, {it['points']} points: {it['no_energy']:.1f} us "
          f"({it['with_energy']:.1f} us recording energies)")
    print("ms = whole fit from the uint8 image; fc: ROI box + potential field on it + snake; "
          "skimage: full-image Gaussian + active_contour")
    print("scikit-image settings (best of sweep):",
          "; ".join(f"{k}: " + " ".join(f"{n}={v}" for n, v in s.items()) for k, s in sweep.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
