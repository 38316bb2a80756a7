"""2-D similarity maps of image points, as OpenCV's 2x3 matrices.

A map ``m`` (2, 3) float64 takes (M, 2) float64 (x, y) pixel points p to
``p @ m[:, :2].T + m[:, 2]``; a similarity is ``s R(angle)`` in the first two columns (y down:
a positive angle turns x towards y) and a translation in the third.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["IDENTITY", "apply", "compose", "relative", "scale_and_angle", "similarity_matrix"]

#: The identity map (read-only).
IDENTITY = np.hstack([np.eye(2), np.zeros((2, 1))])
IDENTITY.flags.writeable = False


def similarity_matrix(scale: float, angle: float, t: np.ndarray) -> np.ndarray:
    """The 2x3 map ``p -> scale R(angle) p + t``."""
    c, sn = scale * np.cos(angle), scale * np.sin(angle)
    return np.array([[c, -sn, t[0]], [sn, c, t[1]]])


def apply(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """The points (M, 2) mapped by ``m``."""
    return pts @ m[:, :2].T + m[:, 2]


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a ∘ b (apply b, then a)."""
    return np.hstack([a[:, :2] @ b[:, :2], (a[:, :2] @ b[:, 2] + a[:, 2])[:, None]])


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a ∘ b⁻¹: from where ``b`` takes a point to where ``a`` takes it."""
    return compose(a, cv2.invertAffineTransform(b))


def scale_and_angle(m: np.ndarray) -> tuple[float, float]:
    """(scale, rotation in radians) of a similarity."""
    return float(np.hypot(m[0, 0], m[1, 0])), float(np.arctan2(m[1, 0], m[0, 0]))
