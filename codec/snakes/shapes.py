"""Synthetic test objects for snakes: anti-aliased images with a known boundary (§2.6 experiments).

What ``skimage.data`` is to scikit-image's gallery: the objects the tests, the thesis experiments
(tools/snake_experiments.py) and the benchmark (tools/bench_snakes.py) fit snakes to.  Each
:class:`Shape` renders a bright object (grey level 180) on a dark background (60) by 8x8
supersampling (so the true boundary is the 50 % iso-line of the image) and gives its exact
boundary as a dense polyline for measuring contour error.  Points are float64 (M, 2) arrays of
(x, y), pixel centres at integer coordinates.

Public API
----------
Shape.disk(cx, cy, r) / Shape.ellipse(cx, cy, a, b) / Shape.square(cx, cy, half) /
Shape.blob(cx, cy, r)       the shapes (blob: r(θ) = r (1 + 0.25 cos 3θ), a non-convex object)
Shape.render(width, height, noise_var=0, seed=0) -> (H, W) uint8
Shape.boundary(n) -> (n, 2)                      dense true boundary
Shape.distance(points) -> (M,)                   distance of points to the true boundary
circle(cx, cy, r, m) / ellipse_points(cx, cy, a, b, m) -> (m, 2)   initial contours

References
----------
.. [1] E. T. Akyüz, "Fitting active contour models to faces in videophone scenes", M.S. thesis,
   Electrical Engineering, Boğaziçi University, 1995, §2.6 (an artificial object, clean and with
   additive Gaussian noise of variance 10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Shape", "circle", "ellipse_points"]

#: Grey levels of the object and the background (set by hand: a clear step that stays inside
#: uint8 with the noise added).
FOREGROUND = 180.0
BACKGROUND = 60.0
#: Samples per pixel along each axis when rendering (coverage in steps of 1/64).
SUPERSAMPLING = 8
#: Depth of the blob's three lobes, r(θ) = r (1 + BLOB_LOBES cos 3θ): above 0.1 the outline is
#: not convex (its curvature changes sign between the lobes).
BLOB_LOBES = 0.25


def ellipse_points(cx: float, cy: float, a: float, b: float, m: int) -> np.ndarray:
    """``m`` points on an axis-aligned ellipse, counter-clockwise in (x, y) axes."""
    t = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
    return np.stack([cx + a * np.cos(t), cy + b * np.sin(t)], axis=1)


def circle(cx: float, cy: float, r: float, m: int) -> np.ndarray:
    """``m`` points on a circle."""
    return ellipse_points(cx, cy, r, r, m)


@dataclass(frozen=True)
class Shape:
    """A synthetic object: ``kind`` in {"disk", "ellipse", "square", "blob"} and its geometry."""

    kind: str
    cx: float
    cy: float
    a: float          # radius, semi-axis along x, or half side
    b: float          # semi-axis along y (= a for the others)

    @classmethod
    def disk(cls, cx, cy, r):
        return cls("disk", cx, cy, r, r)

    @classmethod
    def ellipse(cls, cx, cy, a, b):
        return cls("ellipse", cx, cy, a, b)

    @classmethod
    def square(cls, cx, cy, half):
        return cls("square", cx, cy, half, half)

    @classmethod
    def blob(cls, cx, cy, r):
        return cls("blob", cx, cy, r, r)

    def inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Boolean mask of the object at points (x, y)."""
        dx, dy = x - self.cx, y - self.cy
        if self.kind in ("disk", "ellipse"):
            return (dx / self.a) ** 2 + (dy / self.b) ** 2 <= 1.0
        if self.kind == "square":
            return (np.abs(dx) <= self.a) & (np.abs(dy) <= self.a)
        if self.kind == "blob":
            return np.hypot(dx, dy) <= self.a * (1 + BLOB_LOBES * np.cos(3 * np.arctan2(dy, dx)))
        raise ValueError(f"unknown shape {self.kind!r}")

    def render(self, width: int, height: int, noise_var: float = 0.0, seed: int = 0) -> np.ndarray:
        """Anti-aliased uint8 image; optional additive Gaussian noise of variance ``noise_var``."""
        ss = SUPERSAMPLING
        off = (np.arange(ss) + 0.5) / ss - 0.5
        x = (np.arange(width)[:, None] + off).ravel()
        y = (np.arange(height)[:, None] + off).ravel()
        cover = self.inside(x[None, :], y[:, None]).reshape(height, ss, width, ss).mean(axis=(1, 3))
        img = BACKGROUND + (FOREGROUND - BACKGROUND) * cover
        if noise_var > 0:
            img = img + np.random.default_rng(seed).normal(0.0, np.sqrt(noise_var), img.shape)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def boundary(self, n: int = 4000) -> np.ndarray:
        """``n`` points along the true boundary."""
        t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        if self.kind in ("disk", "ellipse"):
            return ellipse_points(self.cx, self.cy, self.a, self.b, n)
        if self.kind == "blob":
            r = self.a * (1 + BLOB_LOBES * np.cos(3 * t))
            return np.stack([self.cx + r * np.cos(t), self.cy + r * np.sin(t)], axis=1)
        s = np.linspace(-self.a, self.a, n // 4, endpoint=False)
        c = np.full_like(s, self.a)
        sides = [np.stack(p, axis=1) for p in ((s, -c), (c, s), (-s, c), (-c, -s))]
        return np.vstack(sides) + (self.cx, self.cy)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (pixels) from each point to the true boundary (dense polyline, ≤ 0.01 px error)."""
        ref = self.boundary(8000)
        pts = np.asarray(points, dtype=np.float64)
        d = np.full(len(pts), np.inf)
        for i in range(0, len(pts), 256):
            chunk = pts[i:i + 256]
            d2 = ((chunk[:, None, :] - ref[None, :, :]) ** 2).sum(axis=2)
            d[i:i + 256] = np.sqrt(d2.min(axis=1))
        return d
