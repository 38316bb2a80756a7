"""The squared-profile field: the force is the vector to the nearest sub-pixel edge point.

A library entry point beside the thesis's sigmoid field (:mod:`codec.snakes.potential`), made for
speed and accuracy on synthetic objects (tools/bench_snakes.py measures it against
scikit-image's ``active_contour``); the face tracker uses the sigmoid field.

Pipeline, composed by :func:`nearest_edge_field`::

    region of interest ─► upsample ─► Gaussian smoothing ─► Sobel gradient + threshold
        ─► sub-pixel edge points (non-maximum suppression along the gradient) ─► P = d²/2

The thin edge pixels are moved to the gradient magnitude's peak across the edge (sub-pixel,
:func:`subpixel_edges`) and P = d²/2, d the Euclidean distance to the nearest of these points,
so that -∇P is exactly the vector to it: a snake with k = 1 lands on the edge in one step, and
edges are located to ~0.1 px without upsampling (a few iterations per fit instead of tens).  No
distance transform is computed: :class:`NearestEdgeField` finds the nearest edge point only where
the snake samples the field (the exact Euclidean distance of Appendix C, at those points only).

Conventions as in :mod:`codec.snakes.potential`: images are (H, W) planes; points are float64
(M, 2) arrays of (x, y) frame pixels; distances and σ in frame pixels.

Public API
----------
nearest_edge_field(image, edge="sobel", ...) -> NearestEdgeField
    The whole pipeline.
NearestEdgeField(edge_points, grid_shape, origin, scale)
    ``sample`` / ``sample_grid`` as :class:`~codec.snakes.potential.PotentialField`'s;
    ``potential`` and ``fields`` evaluated on demand; ``critical_gain`` 1.
subpixel_edges(edges, gradient, suppress=False) -> (N, 2)
    Sub-pixel edge points of an edge map.

References
----------
.. [1] J. Canny, "A computational approach to edge detection", IEEE Trans. Pattern Anal. Mach.
   Intell., 8(6):679-698, 1986 (non-maximum suppression).
.. [2] F. Devernay, "A non-maxima suppression method for edge detection with sub-pixel
   accuracy", INRIA Research Report RR-2724, 1995 (the parabola through the magnitude across
   the edge).
.. [3] E. T. Akyüz, "Fitting active contour models to faces in videophone scenes", M.S. thesis,
   Electrical Engineering, Boğaziçi University, 1995, Appendix C (Euclidean distance to edges).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import ClassVar

import cv2
import numpy as np

from codec.errors import AnalysisError
from codec.snakes.edges import edge_pixels, smooth, sobel_gradient
from codec.snakes.grid import GridFrame, check_upsample, region_of_interest

__all__ = ["NearestEdgeField", "nearest_edge_field", "subpixel_edges"]


def nearest_edge_field(image: np.ndarray, edge: str = "sobel", *, smooth_sigma: float = 1.0, threshold: float = 0.25,
                       low_threshold: float | None = None, thin: bool = True,
                       roi: tuple[int, int, int, int] | None = None, upsample: int = 1) -> "NearestEdgeField":
    """Build the squared-profile field P = d²/2 of a frame or a region of it.

    Parameters
    ----------
    image : (H, W) uint8 or float
        Frame plane (luma).
    edge, threshold, low_threshold, thin
        Edge operator and its threshold, see :func:`codec.snakes.edges.edge_map`; with ``thin``
        the edges are thinned along the exact gradient direction (:func:`subpixel_edges`), not by
        OpenCV's four directions.
    smooth_sigma : float
        Gaussian smoothing σ in frame pixels (applied at the grid scale).
    roi : (x, y, w, h), optional
        Region of interest in frame pixels (clipped to the frame); default the whole frame.
    upsample : int
        Grid pixels per frame pixel (bicubic enlargement before smoothing).

    Returns
    -------
    NearestEdgeField
        Raises AnalysisError when the region has no edge pixels.
    """
    upsample = check_upsample(upsample)
    region, origin = region_of_interest(image, roi)
    grad = _smoothed_gradient(region, upsample, smooth_sigma * upsample)
    # Thresholded only (Canny's own hysteresis thins): thinned in subpixel_edges instead.
    edges = edge_pixels(grad, edge, threshold, low_threshold, thin=False)
    suppress = thin and edge != "canny"
    points = subpixel_edges(edges, grad, suppress)
    return NearestEdgeField(points, grad.shape[1:], origin, upsample)


@dataclass(frozen=True)
class NearestEdgeField(GridFrame):
    """P = d²/2, d the distance to the nearest sub-pixel edge point (the squared profile).

    The force -∇P is the vector from a point to its nearest edge point, so ``critical_gain`` is 1:
    a snake point with k = 1 lands on an edge in one step from anywhere.  Instead of a labelled
    distance transform over the grid (App. C), the nearest edge point is looked up only where the
    snake samples the field, exactly (up to float32 rounding): argmin_j |g - e_j|² =
    argmin_j (|e_j|² - 2 g·e_j), one small matrix product per step.  ``potential`` and ``fields``
    evaluate the same on every grid pixel.

    Attributes
    ----------
    edge_points : (N, 2) float32
        Sub-pixel edge points (x, y), grid coordinates; at least one.
    grid_shape : (h, w)
        Size of the grid they were found on.
    origin, scale
        As :class:`~codec.snakes.potential.PotentialField`'s.
    """

    edge_points: np.ndarray
    grid_shape: tuple[int, int]
    origin: tuple[float, float]
    scale: int
    critical_gain: ClassVar[float] = 1.0

    def __post_init__(self) -> None:
        e = np.ascontiguousarray(self.edge_points, dtype=np.float32).reshape(-1, 2)
        if len(e) == 0:
            raise AnalysisError("no edge pixels: the potential field is flat (lower the threshold)")
        object.__setattr__(self, "edge_points", e)
        object.__setattr__(self, "_minus_2e", np.multiply(e.T, np.float32(-2.0), order="C"))   # (2, N)
        object.__setattr__(self, "_e2", (e * e).dot(np.ones(2, np.float32)))                 # |e|², (N,)

    def sample_grid(self, grid: np.ndarray, potential: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Force (M, 2) in frame pixels, the vector to the nearest edge point, and P (M,) (None
        unless ``potential``), float32, at grid points (M, 2) float32."""
        d = grid.dot(self._minus_2e)
        d += self._e2                                               # |g - e|² - |g|²
        forces = self.edge_points.take(d.argmin(axis=1), axis=0)
        forces -= grid
        forces *= np.float32(1.0 / self.scale)
        return forces, np.float32(0.5) * (forces * forces).sum(axis=1) if potential else None

    @cached_property
    def fields(self) -> np.ndarray:
        """(h, w, 3) float32 channels (-∂P/∂x, -∂P/∂y, P) on every grid pixel."""
        grid = _pixel_centres(*self.grid_shape).T.copy()
        parts = np.array_split(grid, -(-len(grid) // 4096))               # bounded (M, N) products
        out = np.concatenate([np.column_stack(self.sample_grid(part)) for part in parts])
        return out.reshape(*self.grid_shape, 3)

    @cached_property
    def potential(self) -> np.ndarray:
        """(h, w) float32 P on every grid pixel."""
        return np.ascontiguousarray(self.fields[..., 2])


@lru_cache(maxsize=32)
def _pixel_centres(h: int, w: int) -> np.ndarray:
    """(2, h w) float32 x and y of every pixel of an (h, w) grid in row-major order (read-only)."""
    xy = np.indices((h, w), dtype=np.float32)[::-1].reshape(2, -1)
    xy.flags.writeable = False
    return xy


def subpixel_edges(edges: np.ndarray, grad: np.ndarray, suppress: bool = False) -> np.ndarray:
    """(N, 2) float32 sub-pixel (x, y) of the N edge pixels, in ``np.nonzero`` (row-major) order.

    ``grad`` is the (3, H, W) gradient (gx, gy, magnitude) the edges were found on.  Each edge
    pixel p is moved along its unit gradient direction n to the vertex of the parabola through the
    magnitude at p - n, p, p + n (bilinear samples), by at most half a pixel.  ``suppress``: the
    edges are thick (thresholded only) and only the pixels where the magnitude peaks across the
    edge, m(p) >= m(p ± n), are kept: non-maximum suppression along the exact gradient direction
    (Canny's, which ``cv2.Canny`` approximates with four directions), the vertex then lying within
    half a pixel by construction.
    """
    idx = edges.ravel().nonzero()[0]                                    # row-major
    if len(idx) == 0:
        return np.zeros((0, 2), np.float32)
    g = grad.reshape(3, -1).take(idx, axis=1)                           # gx, gy, |(gx, gy)|
    n = g[:2] * (np.float32(1.0) / np.maximum(g[2], np.float32(1e-12)))  # unit normal (2, N)
    p = _pixel_centres(*edges.shape).take(idx, axis=1)                  # (2, N)
    probes = n[:, None] * _PROBES                                       # (2, 3, N): -n, 0, +n
    probes += p[:, None]
    m = cv2.remap(grad[2], probes[0], probes[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    half_slope, curvature = _PARABOLA.dot(m)                            # of m(p - n), m(p), m(p + n)
    off = half_slope / np.minimum(curvature, np.float32(-1e-12))
    if not suppress:
        off *= curvature < 0               # vertex only where the magnitude peaks across the edge
        np.minimum(off, np.float32(0.5), out=off)
        np.maximum(off, np.float32(-0.5), out=off)
    n *= off
    p += n
    if suppress:
        keep = np.abs(half_slope) <= np.float32(-0.5) * curvature       # m(p) >= m(p ± n)
        keep &= curvature < 0                                          # not a plateau
        p = p.compress(keep, axis=1)
    return p.T


_PROBES = np.array([-1.0, 0.0, 1.0], np.float32).reshape(3, 1)
#: Rows: half the slope (m_- - m_+) / 2 and the curvature m_- - 2 m_0 + m_+ of three samples; the
#: parabola through them peaks at offset half_slope / curvature.
_PARABOLA = np.array([[0.5, 0.0, -0.5], [1.0, -2.0, 1.0]], np.float32)

#: Regions with h + w / upsample above this get their gradient from OpenCV's filters instead of
#: :func:`_axis_operators`' matrix products (these cost ~2 (h + w / upsample) multiply-adds per
#: grid pixel; measured crossover on the bench's machine: h = w = 60, upsample 1).
_MATRIX_GRADIENT_MAX = 96


@lru_cache(maxsize=64)
def _axis_operators(n: int, upsample: int, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Along one axis of n pixels: bicubic upsampling, Gaussian smoothing (σ in grid pixels) and
    the Sobel kernel's smoothing [1 2 1] and derivative [-1 0 1] parts, as (upsample n, n) matrices.

    They are built by running those same OpenCV operations (replicated borders) on the columns of
    the identity, so ``S R Dᵀ`` is the Sobel x-derivative of the upsampled, smoothed region R (up to
    float32 rounding).  Returns ((S, D), (Dᵀ, Sᵀ)) stacked, float32, for :func:`_smoothed_gradient`.
    """
    up = cv2.resize(np.eye(n, dtype=np.float32), (n, upsample * n), interpolation=cv2.INTER_CUBIC) \
        if upsample > 1 else np.eye(n, dtype=np.float32)
    columns = np.column_stack([smooth(up[:, j:j + 1], sigma)[:, 0] for j in range(n)])   # (N, 1) images
    smoothing, derivative = cv2.getDerivKernels(0, 1, 3, ktype=cv2.CV_32F)
    one = np.ones((1, 1), np.float32)
    s, d = (cv2.sepFilter2D(columns, cv2.CV_32F, one, k, borderType=cv2.BORDER_REPLICATE)
            for k in (smoothing, derivative))
    ops = np.stack([s, d]), np.stack([d.T, s.T])
    for op in ops:
        op.flags.writeable = False
    return ops


def _smoothed_gradient(region: np.ndarray, upsample: int, sigma: float) -> np.ndarray:
    """(3, H, W) float32: 3x3 Sobel gx, gy of the region upsampled (bicubic) and smoothed (σ in
    grid pixels); the third plane is left for the magnitude.

    Small regions: two matrix products with :func:`_axis_operators` (gx = S_y R D_xᵀ,
    gy = D_y R S_xᵀ), instead of OpenCV passes over the upsampled image; larger ones: OpenCV's
    resize, Gaussian blur and Sobel passes themselves.
    """
    h, w = region.shape
    if h + w / upsample > _MATRIX_GRADIENT_MAX:                     # OpenCV's passes are cheaper
        if upsample > 1:
            region = cv2.resize(region, None, fx=upsample, fy=upsample, interpolation=cv2.INTER_CUBIC)
        return sobel_gradient(smooth(region, sigma))
    rows, cols = _axis_operators(h, upsample, sigma)[0], _axis_operators(w, upsample, sigma)[1]
    grad = np.empty((3, upsample * h, upsample * w), np.float32)
    np.matmul(rows, np.matmul(region, cols), out=grad[:2])
    return grad
