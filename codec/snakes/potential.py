"""Potential field that pulls snakes onto image edges (thesis §2.4.2, Appendix C).

Pipeline, one function per step, composed by :func:`potential_field`::

    region of interest ─► upsample ─► Gaussian smoothing ─► edge operator + threshold
        ─► Euclidean distance transform ─► sigmoid Q (eq. 2.13-2.14) ─► P and its gradient

``profile="squared"`` replaces the last three steps for speed: the thin edge pixels are moved to
the magnitude's peak across the edge (sub-pixel, :func:`subpixel_edges`) and P = d²/2, d the
Euclidean distance to the nearest of these points, so that -∇P is exactly the vector to it: a
snake with k = 1 lands on the edge in one step, and edges are located to ~0.1 px without
upsampling (a few iterations per fit instead of tens; see tools/bench_snakes.py).  No distance
transform is computed: :class:`NearestEdgeField` finds the nearest edge point only where the snake
samples the field (the exact Euclidean distance of Appendix C, at those points only).  The sigmoid
profile stays the default (the thesis's, and the FaceTracker's).

Conventions: images are (H, W) planes (uint8 or float); points are float64 arrays shaped (M, 2)
holding (x, y) in pixels of the *frame* (pixel centres at integer coordinates).  The field may be
computed on an upsampled region of interest (the "grid"); :class:`PotentialField` converts between
frame and grid coordinates so callers never see the grid.  Distances, σ and forces are all in frame
pixels, so snake parameters do not change with the upsampling factor.

Public API
----------
potential_field(image, edge="sobel", ...) -> PotentialField | NearestEdgeField
    The whole pipeline; the encoder's entry point (the second type for ``profile="squared"``).
PotentialField.sample(points) -> (forces (M, 2), potential (M,))
    Bilinear sampling of -∇P and P at sub-pixel points (one cv2.remap call).
.sample_grid(grid_points, potential=True)
    The same in grid coordinates and float32, for the snake's loop.
PotentialField.bounds, .critical_gain
    Frame area covered; the image-force weight k that settles a point on an edge in one step.
NearestEdgeField(edge_points, grid_shape, origin, scale)
    The squared profile: the same interface (``potential`` and ``fields`` evaluated on demand).
smooth(image, sigma) / edge_map(image, edge, ...) / distance_to_edges(edges) / sigmoid_q(d, ...)
/ subpixel_edges(edges, gradient)
    The individual steps, for tests, figures and experiments.

Distance transform: Appendix C gives two-pass recursive chamfer operators (eq. C7-C8); with
Montanari's weights d1 = 1, d2 = √2 they are exact only along rows, columns and diagonals.
OpenCV's ``distanceTransform(..., DIST_L2, DIST_MASK_3)`` is that same two-pass 3x3 chamfer (with
Borgefors' weights 0.955 / 1.3693 instead of 1 / √2): ``distance="chamfer"``, the default, about
twice as fast as ``distance="exact"`` (``DIST_MASK_PRECISE``, the exact Euclidean transform the
chamfer approximates) and as accurate for snakes (the valley floor, where they settle, is the
same edge pixels; only the slope differs, by under 5 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import ClassVar

import cv2
import numpy as np

from codec.errors import AnalysisError

EDGE_OPERATORS = ("sobel", "horizontal", "canny")

__all__ = [
    "EDGE_OPERATORS",
    "PROFILES",
    "NearestEdgeField",
    "PotentialField",
    "distance_to_edges",
    "edge_map",
    "potential_field",
    "sigmoid_q",
    "smooth",
    "subpixel_edges",
]


def smooth(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing (§2.4.2: "first the image is smoothed"); returns float32.

    ``sigma`` is in pixels of ``image``; ``sigma <= 0`` returns a float32 copy.
    """
    img = np.asarray(image, dtype=np.float32)
    if sigma <= 0:
        return img.copy()
    return cv2.GaussianBlur(img, (0, 0), sigmaX=float(sigma), borderType=cv2.BORDER_REPLICATE)


def edge_map(
    image: np.ndarray,
    edge: str = "sobel",
    threshold: float = 0.25,
    low_threshold: float | None = None,
    thin: bool = True,
) -> np.ndarray:
    """Binary edge map (uint8, 255 on edges) of an already smoothed image.

    Parameters
    ----------
    image : (H, W) array
        Smoothed image plane.
    edge : {"sobel", "horizontal", "canny"}
        ``"sobel"``: gradient magnitude of 3x3 Sobel derivatives (the thesis's choice for eyes);
        ``"horizontal"``: magnitude of the vertical derivative only, i.e. horizontal edges (its
        choice for lips); ``"canny"``: Canny's hysteresis on the Sobel gradient (§2.7).
    threshold : float
        Edge threshold as a fraction of the largest gradient magnitude in the image (relative, so
        it does not depend on contrast or on the upsampling factor).
    low_threshold : float, optional
        Canny's lower hysteresis threshold (fraction of the maximum); default ``threshold / 2``.
        Ignored by the other operators.
    thin : bool
        Keep only local maxima of the magnitude across the edge (non-maximum suppression), giving
        one-pixel lines.  The thesis thresholds without thinning; §2.7 notes that thick edges
        create spurious forces, and thin lines locate the edge to half a grid pixel.
    """
    return _edges(image, edge, threshold, low_threshold, thin)[0]


def _edges(image, edge, threshold, low_threshold, thin):
    """(edge map, gradient) of :func:`edge_map`; the gradient as :func:`_sobel`'s, magnitude filled."""
    grad = _sobel(image)
    return _edge_pixels(grad, edge, threshold, low_threshold, thin), grad


def _sobel(image: np.ndarray) -> np.ndarray:
    """(3, H, W) float32: 3x3 Sobel gx, gy of ``image`` (replicated border); the third plane is
    left for the magnitude."""
    img = np.asarray(image, dtype=np.float32)
    grad = np.empty((3, *img.shape), np.float32)
    cv2.Sobel(img, cv2.CV_32F, 1, 0, grad[0], ksize=3, borderType=cv2.BORDER_REPLICATE)
    cv2.Sobel(img, cv2.CV_32F, 0, 1, grad[1], ksize=3, borderType=cv2.BORDER_REPLICATE)
    return grad


def _edge_pixels(grad, edge, threshold, low_threshold, thin):
    """Edge map (uint8, 255 on edges) of a gradient; see :func:`edge_map` for the parameters.

    ``grad`` is (3, H, W) float32 with the Sobel derivatives gx, gy in its first two planes; the
    third receives the magnitude |(gx, gy)| (and gx is zeroed for ``edge="horizontal"``).
    """
    if edge not in EDGE_OPERATORS:
        raise ValueError(f"edge must be one of {EDGE_OPERATORS}, got {edge!r}")
    gx, gy, mag = grad
    if edge == "horizontal":
        gx[:] = 0.0
    cv2.magnitude(gx, gy, mag)
    peak = cv2.minMaxLoc(mag)[1]
    if peak <= 0.0:
        return np.zeros(mag.shape, np.uint8)
    hi = threshold * peak
    lo = hi if edge != "canny" else (low_threshold if low_threshold is not None else threshold / 2) * peak
    if not thin and edge != "canny":
        return cv2.compare(mag, float(np.float32(hi)), cv2.CMP_GE)             # 255 where mag >= hi
    # cv2.Canny on given derivatives performs non-maximum suppression and hysteresis; with
    # lo == hi the hysteresis is a plain threshold.  Derivatives are rescaled to int16.
    scale = 16000.0 / peak
    dx, dy = np.round(grad[:2] * scale).astype(np.int16)
    return cv2.Canny(dx, dy, lo * scale, hi * scale, L2gradient=True)


DISTANCES = {"chamfer": cv2.DIST_MASK_3, "exact": cv2.DIST_MASK_PRECISE}


def distance_to_edges(edges: np.ndarray, distance: str = "chamfer") -> np.ndarray:
    """Euclidean distance (pixels, float32) from every pixel to the nearest edge pixel (App. C).

    ``edges`` is nonzero on edge pixels.  ``distance="exact"`` is the exact Euclidean transform;
    ``"chamfer"`` the two-pass 3x3 chamfer of eq. C7-C8 (OpenCV's weights 0.955 / 1.3693; about
    twice as fast, within a few per cent of the exact distance).  Without any edge pixel the
    distance is undefined and :class:`~codec.errors.AnalysisError` is raised.
    """
    if distance not in DISTANCES:
        raise ValueError(f"distance must be one of {tuple(DISTANCES)}, got {distance!r}")
    edges = np.asarray(edges)
    if not edges.any():
        raise AnalysisError("no edge pixels: the potential field is flat (lower the threshold)")
    background = np.where(edges != 0, 0, 255).astype(np.uint8)
    return cv2.distanceTransform(background, cv2.DIST_L2, DISTANCES[distance])


def sigmoid_q(d: np.ndarray, sigma: float = 4.0, i_max: float = 1.0) -> np.ndarray:
    """Sigmoid Q of eq. 2.14: ``Q(d) = 2 I_max (1 / (1 + exp(-d / σ)) - 1/2)``.

    Q(0) = 0, Q → I_max as d → ∞, slope I_max / (2σ) at d = 0, so P = Q(distance) (eq. 2.13)
    pulls hardest near edges and flattens far away.
    """
    d = np.asarray(d, dtype=np.float32)
    # 2 (1 / (1 + e^-x) - 1/2) = tanh(x / 2): one pass instead of four.
    return np.float32(i_max) * np.tanh(d * np.float32(0.5 / sigma))


class _GridFrame:
    """Frame <-> grid coordinates of a field on a (possibly upsampled) region of interest.

    Needs ``origin``, ``scale``, ``grid_shape`` and ``sample_grid`` from the class using it.
    """

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the frame area the field covers."""
        h, w = self.grid_shape
        x0, y0 = self.origin
        return (x0 - 0.5 + 0.5 / self.scale, y0 - 0.5 + 0.5 / self.scale,
                x0 - 0.5 + (w - 0.5) / self.scale, y0 - 0.5 + (h - 0.5) / self.scale)

    def to_grid(self, points: np.ndarray) -> np.ndarray:
        """Frame (x, y) -> grid (x, y); cv2.resize's pixel-centre convention."""
        x0, y0 = self.origin
        s = self.scale
        return (np.asarray(points, dtype=np.float64) - (x0 - 0.5, y0 - 0.5)) * s - 0.5

    def sample(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force -∇P (M, 2) and potential P (M,) at frame points (M, 2), float64."""
        forces, p = self.sample_grid(self.to_grid(points).astype(np.float32).reshape(-1, 2), True)
        return forces.astype(np.float64), p.astype(np.float64)


@dataclass(frozen=True)
class PotentialField(_GridFrame):
    """Potential P (eq. 2.13) and force -∇P of a frame region, sampled at frame coordinates.

    Attributes
    ----------
    potential : (h, w) float32
        P on the grid.
    fields : (h, w, 3) float32
        Channels (-∂P/∂x, -∂P/∂y, P) on the grid, derivatives per frame pixel.
    origin : (x0, y0)
        Frame coordinates of the region's top-left pixel centre.
    scale : int
        Grid pixels per frame pixel (upsampling factor).
    q_sigma, i_max, force_sigma : float
        The sigmoid's σ and I_max (eq. 2.14) and the force smoothing the field was built with.
    """

    potential: np.ndarray
    fields: np.ndarray
    origin: tuple[float, float]
    scale: int
    q_sigma: float = 4.0
    i_max: float = 1.0
    force_sigma: float = 0.0
    profile: str = "sigmoid"

    @property
    def critical_gain(self) -> float:
        """Image-force weight k (eq. 2.20) for which k x (slope of the force across an edge) ≈ 1.

        The force rises from 0 to Q'(0) = I_max / (2 q_sigma) (eq. 2.14) over about
        ``max(force_sigma, 1 / scale)`` pixels; with this k (and τ/γ = 1) a point near an edge
        lands on it in one step without overshoot.
        """
        return 2.0 * self.q_sigma * max(self.force_sigma, 1.0 / self.scale) / self.i_max

    @property
    def grid_shape(self) -> tuple[int, int]:
        """(h, w) of the grid."""
        return self.potential.shape

    def sample_grid(self, grid: np.ndarray, potential: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Bilinearly sampled force (M, 2) and P (M,), float32, at grid points (M, 2) float32.

        One cv2.remap call (P comes with it whatever ``potential``); points outside the grid are
        clamped to its border.
        """
        out = cv2.remap(self.fields, grid.reshape(1, -1, 2), None, cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE)[0]
        return out[:, :2], out[:, 2]


@dataclass(frozen=True)
class NearestEdgeField(_GridFrame):
    """``profile="squared"``: P = d²/2, d the distance to the nearest sub-pixel edge point.

    The force -∇P is the vector from a point to its nearest edge point, so ``critical_gain`` is 1:
    a snake point with k = 1 lands on an edge in one step from anywhere.  Instead of a labelled
    distance transform over the grid (App. C), the nearest edge point is looked up only where the
    snake samples the field, exactly (up to float32 rounding): argmin_j |g - e_j|² =
    argmin_j (|e_j|² - 2 g·e_j), one small matrix product per step.  ``potential`` and ``fields`` evaluate the same on every grid pixel.

    Attributes
    ----------
    edge_points : (N, 2) float32
        Sub-pixel edge points (x, y), grid coordinates; at least one.
    grid_shape : (h, w)
        Size of the grid they were found on.
    origin, scale
        As :class:`PotentialField`'s.
    """

    edge_points: np.ndarray
    grid_shape: tuple[int, int]
    origin: tuple[float, float]
    scale: int
    profile: ClassVar[str] = "squared"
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


PROFILES = ("sigmoid", "squared")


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
    gy = D_y R S_xᵀ), instead of OpenCV passes over the upsampled image.
    """
    h, w = region.shape
    if h + w / upsample > _MATRIX_GRADIENT_MAX:                     # OpenCV's passes are cheaper
        if upsample > 1:
            region = cv2.resize(region, None, fx=upsample, fy=upsample, interpolation=cv2.INTER_CUBIC)
        return _sobel(smooth(region, sigma))
    rows, cols = _axis_operators(h, upsample, sigma)[0], _axis_operators(w, upsample, sigma)[1]
    grad = np.empty((3, upsample * h, upsample * w), np.float32)
    np.matmul(rows, np.matmul(region, cols), out=grad[:2])
    return grad


def potential_field(
    image: np.ndarray,
    edge: str = "sobel",
    *,
    smooth_sigma: float = 1.0,
    threshold: float = 0.25,
    low_threshold: float | None = None,
    thin: bool = True,
    q_sigma: float = 4.0,
    i_max: float = 1.0,
    force_sigma: float = 0.0,
    distance: str = "chamfer",
    roi: tuple[int, int, int, int] | None = None,
    upsample: int = 1,
    profile: str = "sigmoid",
) -> PotentialField | NearestEdgeField:
    """Build the potential field P = Q(distance to edges) of a frame or a region of it.

    Parameters
    ----------
    image : (H, W) uint8 or float
        Frame plane (luma).
    edge, threshold, low_threshold, thin
        Edge operator and its threshold, see :func:`edge_map`.
    smooth_sigma : float
        Gaussian smoothing σ in frame pixels (applied at the grid scale).
    q_sigma, i_max : float
        σ (frame pixels) and I_max of the sigmoid Q, eq. 2.14.
    force_sigma : float
        If > 0, P is smoothed by a Gaussian of this σ (frame pixels) before differentiation.  The
        distance's V-shaped valley at an edge then has a rounded floor about ``force_sigma`` wide
        whatever the upsampling, so the force grows linearly across the edge and a snake may take
        steps of about a pixel without oscillating (a departure for speed; the valley floor stays
        on the edge).  The stored potential P is not smoothed.
    distance : {"exact", "chamfer"}
        Distance transform, see :func:`distance_to_edges`.
    roi : (x, y, w, h), optional
        Region of interest in frame pixels (clipped to the frame); default the whole frame.
    upsample : int
        Grid pixels per frame pixel; the region is enlarged by bicubic interpolation before
        smoothing so that edges are located to ``0.5 / upsample`` frame pixels (an eye at QCIF is
        ~10 px wide: use 4-8).
    profile : {"sigmoid", "squared"}
        ``"sigmoid"`` (default): P = Q(distance), eq. 2.13-2.14, on the edge pixels.
        ``"squared"``: P = d²/2 with d the distance to the nearest *sub-pixel* edge point (each
        thin edge pixel moved to the peak of the gradient magnitude across the edge), so the force
        -∇P is exactly the vector to that point and the field's ``critical_gain`` is 1: a snake
        point lands on the edge in one step from anywhere (a few iterations per fit instead of
        tens), and edges are located to a fraction of a pixel without upsampling.  ``q_sigma``,
        ``i_max``, ``force_sigma`` and ``distance`` are ignored (the nearest edge point is found
        exactly, where the field is sampled: :class:`NearestEdgeField`).

    Returns
    -------
    PotentialField, or NearestEdgeField for ``profile="squared"``
    """
    img = np.asarray(image)
    if img.ndim != 2 or img.size == 0:
        raise AnalysisError(f"potential field needs a non-empty (H, W) plane, got shape {img.shape}")
    if not (math.isfinite(q_sigma) and q_sigma > 0 and math.isfinite(i_max) and i_max > 0):
        raise ValueError(f"q_sigma and i_max (eq. 2.14) must be finite and positive, got {q_sigma}, {i_max}")
    if upsample < 1 or int(upsample) != upsample:
        raise ValueError(f"upsample must be a positive integer, got {upsample}")
    upsample = int(upsample)
    H, W = img.shape
    x, y, w, h = (0, 0, W, H) if roi is None else (int(v) for v in roi)
    x1, y1 = min(W, x + w), min(H, y + h)
    x, y = max(0, x), max(0, y)
    if x1 - x < 2 or y1 - y < 2:
        raise AnalysisError(f"region of interest {roi} leaves less than 2x2 pixels of a {W}x{H} frame")
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {PROFILES}, got {profile!r}")
    region = img[y:y1, x:x1].astype(np.float32)
    if profile == "squared":
        grad = _smoothed_gradient(region, upsample, smooth_sigma * upsample)
        # Thresholded only (Canny's own hysteresis thins): thinned in subpixel_edges instead.
        edges = _edge_pixels(grad, edge, threshold, low_threshold, thin=False)
        suppress = thin and edge != "canny"
        points = subpixel_edges(edges, grad, suppress)
        return NearestEdgeField(points, grad.shape[1:], (float(x), float(y)), upsample)
    if upsample > 1:
        region = cv2.resize(region, None, fx=upsample, fy=upsample, interpolation=cv2.INTER_CUBIC)
    smoothed = smooth(region, smooth_sigma * upsample)
    edges = edge_map(smoothed, edge, threshold, low_threshold, thin)
    dist = distance_to_edges(edges, distance) / upsample                        # frame pixels
    p = sigmoid_q(dist, q_sigma, i_max)                                 # eq. 2.13
    ps = smooth(p, force_sigma * upsample) if force_sigma > 0 else p
    # Central differences, per frame pixel.
    gx = cv2.Sobel(ps, cv2.CV_32F, 1, 0, ksize=1, scale=0.5 * upsample, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(ps, cv2.CV_32F, 0, 1, ksize=1, scale=0.5 * upsample, borderType=cv2.BORDER_REPLICATE)
    fields = cv2.merge([-gx, -gy, p])
    return PotentialField(potential=p, fields=fields, origin=(float(x), float(y)), scale=upsample,
                          q_sigma=float(q_sigma), i_max=float(i_max), force_sigma=float(force_sigma))
