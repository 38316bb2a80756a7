"""The grid a field is computed on: a region of interest of the frame, possibly upsampled.

A field covers the frame region whose top-left pixel centre is ``origin`` (x0, y0), at ``scale``
grid pixels per frame pixel; :class:`GridFrame` converts between frame and grid coordinates
(cv2.resize's pixel-centre convention), so callers never see the grid.  Points are float64 (M, 2)
arrays of (x, y) frame pixels, pixel centres at integer coordinates.
"""

from __future__ import annotations

import numpy as np

from codec.errors import AnalysisError

__all__ = ["GridFrame", "check_upsample", "region_of_interest"]


def check_upsample(upsample) -> int:
    """``upsample`` as an int, or ValueError unless it is a positive whole number."""
    if upsample < 1 or int(upsample) != upsample:
        raise ValueError(f"upsample must be a positive integer, got {upsample}")
    return int(upsample)


def region_of_interest(image: np.ndarray,
                       roi: tuple[int, int, int, int] | None) -> tuple[np.ndarray, tuple[float, float]]:
    """The float32 region (x, y, w, h) of a frame plane, clipped to the frame, and its origin (x, y).

    ``roi`` None is the whole frame.  AnalysisError for an empty plane or a region of less than
    2 x 2 pixels inside the frame.
    """
    img = np.asarray(image)
    if img.ndim != 2 or img.size == 0:
        raise AnalysisError(f"potential field needs a non-empty (H, W) plane, got shape {img.shape}")
    H, W = img.shape
    x, y, w, h = (0, 0, W, H) if roi is None else (int(v) for v in roi)
    x1, y1 = min(W, x + w), min(H, y + h)
    x, y = max(0, x), max(0, y)
    if x1 - x < 2 or y1 - y < 2:
        raise AnalysisError(f"region of interest {roi} leaves less than 2x2 pixels of a {W}x{H} frame")
    return img[y:y1, x:x1].astype(np.float32), (float(x), float(y))


class GridFrame:
    """Frame <-> grid coordinates of a field on a (possibly upsampled) region of interest.

    Needs ``origin`` (x0, y0), ``scale`` (grid pixels per frame pixel), ``grid_shape`` (h, w) and
    ``sample_grid(grid_points, potential)`` from the class using it.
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
