"""The face region: its box on the keyframe and its appearance check from frame to frame.

The box holds the five feature points with margins in inter-ocular distances (iod); its corner
features are what the rigid motion follows (:mod:`codec.analysis.rigid_motion`), and its
standardised image, warped back into keyframe geometry, is compared with the previous frame's by
normalised cross-correlation (NCC) to tell a face from a blank, covered or vanished one.
Points are float64 (M, 2) arrays of (x, y) frame pixels; planes are (H, W) uint8 luma.
"""

from __future__ import annotations

import cv2
import numpy as np

from codec.analysis import affine

__all__ = ["BOX_MARGIN", "BOX_MARGIN_BELOW", "MIN_CONTRAST", "face_box", "ncc", "region_template",
           "warped_region"]

#: Margin of the face box beside the outermost points and above the eyes, iod: takes in the
#: brows and the cheeks beside the eyes (set by hand).
BOX_MARGIN = 0.45
#: Margin below the mouth corners, iod: the lower lip and the top of the chin (set by hand).
BOX_MARGIN_BELOW = 0.35
#: Standard deviation (grey levels) below which a warped face region counts as blank.
MIN_CONTRAST = 2.0


def face_box(points5: np.ndarray, iod: float, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1), whole pixels within a frame of ``shape`` (H, W), of the face region."""
    x0 = points5[:, 0].min() - BOX_MARGIN * iod
    x1 = points5[:, 0].max() + BOX_MARGIN * iod
    y0 = points5[:2, 1].min() - BOX_MARGIN * iod
    y1 = points5[3:, 1].max() + BOX_MARGIN_BELOW * iod
    h, w = shape
    return (max(0, int(x0)), max(0, int(y0)), min(w, int(np.ceil(x1))), min(h, int(np.ceil(y1))))


def region_template(y: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """The keyframe's face region, float32, standardised to zero mean and unit deviation."""
    x0, y0, x1, y1 = box
    t = y[y0:y1, x0:x1].astype(np.float32)
    return (t - t.mean()) / max(float(t.std()), 1e-3)        # a flat region stays flat, finite


def warped_region(y: np.ndarray, m: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray | None:
    """The frame's face region warped back into keyframe geometry by the similarity ``m``
    (keyframe -> frame), standardised; None when its contrast is below :data:`MIN_CONTRAST`."""
    x0, y0, x1, y1 = box
    shift = np.array([[1, 0, x0], [0, 1, y0]], np.float64)
    patch = cv2.warpAffine(y, affine.compose(m, shift), (x1 - x0, y1 - y0),
                           flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(np.float32)
    sd = float(patch.std())
    if sd < MIN_CONTRAST:
        return None
    return (patch - patch.mean()) / sd


def ncc(patch: np.ndarray | None, previous: np.ndarray) -> float:
    """Normalised cross-correlation of two standardised regions (0 when ``patch`` is None)."""
    if patch is None:
        return 0.0
    return float((patch * previous).mean())
