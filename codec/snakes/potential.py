"""Potential field that pulls snakes onto image edges (thesis §2.4.2, Appendix C).

Pipeline, one function per step, composed by :func:`potential_field`::

    region of interest ─► upsample ─► Gaussian smoothing ─► edge operator + threshold
        ─► Euclidean distance transform ─► sigmoid Q (eq. 2.13-2.14) ─► P and its gradient

This is the thesis's field and the face tracker's.  :mod:`codec.snakes.nearest_edge` is the
other entry point: the same first steps, then P = d²/2 to sub-pixel edge points (faster fits).

Conventions: images are (H, W) planes (uint8 or float); points are float64 arrays shaped (M, 2)
holding (x, y) in pixels of the *frame* (pixel centres at integer coordinates).  The field may be
computed on an upsampled region of interest (the "grid", :mod:`codec.snakes.grid`);
:class:`PotentialField` converts between frame and grid coordinates so callers never see the
grid.  Distances, σ and forces are all in frame pixels, so snake parameters do not change with
the upsampling factor.

Public API
----------
potential_field(image, edge="sobel", ...) -> PotentialField
    The whole pipeline; the encoder's entry point.
PotentialField.sample(points) -> (forces (M, 2), potential (M,))
    Bilinear sampling of -∇P and P at sub-pixel points (one cv2.remap call).
.sample_grid(grid_points, potential=True)
    The same in grid coordinates and float32, for the snake's loop.
PotentialField.bounds, .critical_gain
    Frame area covered; the image-force weight k that settles a point on an edge in one step.
distance_to_edges(edges) / sigmoid_q(d, ...)
    The last steps, for tests, figures and experiments (the first: :mod:`codec.snakes.edges`).

Distance transform: Appendix C gives two-pass recursive chamfer operators (eq. C7-C8); with
Montanari's weights d1 = 1, d2 = √2 they are exact only along rows, columns and diagonals.
OpenCV's ``distanceTransform(..., DIST_L2, DIST_MASK_3)`` is that same two-pass 3x3 chamfer (with
Borgefors' weights 0.955 / 1.3693 instead of 1 / √2): ``distance="chamfer"``, the default, about
twice as fast as ``distance="exact"`` (``DIST_MASK_PRECISE``, the exact Euclidean transform the
chamfer approximates) and as accurate for snakes (the valley floor, where they settle, is the
same edge pixels; only the slope differs, by under 5 %).

References
----------
.. [1] E. T. Akyüz, "Fitting active contour models to faces in videophone scenes", M.S. thesis,
   Electrical Engineering, Boğaziçi University, 1995, §2.4.2 and Appendix C.
.. [2] M. Kass, A. Witkin and D. Terzopoulos, "Snakes: Active contour models", Int. J. Comput.
   Vision, 1(4):321-331, 1988 (the image energy a snake descends).
.. [3] U. Montanari, "A method for obtaining skeletons using a quasi-Euclidean distance",
   J. ACM, 15(4):600-624, 1968.
.. [4] G. Borgefors, "Distance transformations in digital images", Comput. Vision Graphics
   Image Process., 34(3):344-371, 1986.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from codec.errors import AnalysisError
from codec.snakes.edges import edge_map, smooth
from codec.snakes.grid import GridFrame, check_upsample, region_of_interest

__all__ = ["DISTANCES", "PotentialField", "distance_to_edges", "potential_field", "sigmoid_q"]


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


@dataclass(frozen=True)
class PotentialField(GridFrame):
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
) -> PotentialField:
    """Build the potential field P = Q(distance to edges) of a frame or a region of it.

    Parameters
    ----------
    image : (H, W) uint8 or float
        Frame plane (luma).
    edge, threshold, low_threshold, thin
        Edge operator and its threshold, see :func:`codec.snakes.edges.edge_map`.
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

    Returns
    -------
    PotentialField
        Raises AnalysisError when the region has no edge pixels.
    """
    if not (math.isfinite(q_sigma) and q_sigma > 0 and math.isfinite(i_max) and i_max > 0):
        raise ValueError(f"q_sigma and i_max (eq. 2.14) must be finite and positive, got {q_sigma}, {i_max}")
    upsample = check_upsample(upsample)
    region, origin = region_of_interest(image, roi)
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
    return PotentialField(potential=p, fields=fields, origin=origin, scale=upsample,
                          q_sigma=float(q_sigma), i_max=float(i_max), force_sigma=float(force_sigma))
