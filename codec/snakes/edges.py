"""Smoothing and edge detection: the first steps of the potential field (thesis §2.4.2, §2.7).

The thesis smooths the image, applies an edge operator and thresholds it; §2.7 found the Sobel
operator best for the eye boundaries and the horizontal-edge operator best for the lips, and
tried Canny's.  Images are (H, W) planes, uint8 or float; edge maps are uint8, 255 on edges.

Public API
----------
smooth(image, sigma)                                    Gaussian smoothing, float32
edge_map(image, edge, threshold, low_threshold, thin)   binary edges of a smoothed image
sobel_gradient(image) -> (3, H, W)                      3x3 Sobel gx, gy (and room for |g|)
edge_pixels(gradient, edge, ...)                        binary edges of such a gradient

References
----------
.. [1] E. T. Akyüz, "Fitting active contour models to faces in videophone scenes", M.S. thesis,
   Electrical Engineering, Boğaziçi University, 1995, §2.4.2 and §2.7.
.. [2] J. Canny, "A computational approach to edge detection", IEEE Trans. Pattern Anal.
   Mach. Intell., 8(6):679-698, 1986.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["EDGE_OPERATORS", "edge_map", "edge_pixels", "smooth", "sobel_gradient"]

EDGE_OPERATORS = ("sobel", "horizontal", "canny")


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
    return edge_pixels(sobel_gradient(image), edge, threshold, low_threshold, thin)


def sobel_gradient(image: np.ndarray) -> np.ndarray:
    """(3, H, W) float32: 3x3 Sobel gx, gy of ``image`` (replicated border); the third plane is
    left for the magnitude."""
    img = np.asarray(image, dtype=np.float32)
    grad = np.empty((3, *img.shape), np.float32)
    cv2.Sobel(img, cv2.CV_32F, 1, 0, grad[0], ksize=3, borderType=cv2.BORDER_REPLICATE)
    cv2.Sobel(img, cv2.CV_32F, 0, 1, grad[1], ksize=3, borderType=cv2.BORDER_REPLICATE)
    return grad


def edge_pixels(grad: np.ndarray, edge: str = "sobel", threshold: float = 0.25,
                low_threshold: float | None = None, thin: bool = True) -> np.ndarray:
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
    # lo == hi the hysteresis is a plain threshold.  Derivatives are rescaled to int16, the peak
    # magnitude to 16000: about 14 bits kept, and no component near the int16 limit of 32767.
    scale = 16000.0 / peak
    dx, dy = np.round(grad[:2] * scale).astype(np.int16)
    return cv2.Canny(dx, dy, lo * scale, hi * scale, L2gradient=True)
