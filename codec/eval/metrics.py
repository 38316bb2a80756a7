"""Picture quality measures: PSNR and SSIM of 8-bit planes."""

from __future__ import annotations

import cv2
import numpy as np

#: PSNR reported for identical planes (the true value is infinite), in dB.
PSNR_CAP = 100.0


def mse(a: np.ndarray, b: np.ndarray) -> float:
    """Mean squared error of two planes of the same shape."""
    if a.shape != b.shape:
        raise ValueError(f"planes differ in shape: {a.shape} vs {b.shape}")
    d = a.astype(np.float64) - b.astype(np.float64)
    return float(np.mean(d * d))


def psnr_from_mse(err: float) -> float:
    """PSNR in dB for peak 255, capped at :data:`PSNR_CAP` for a zero error."""
    return PSNR_CAP if err <= 0 else min(PSNR_CAP, 10.0 * np.log10(255.0**2 / err))


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """PSNR in dB of two 8-bit planes."""
    return psnr_from_mse(mse(a, b))


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    """Mean SSIM of two 8-bit planes (Wang et al. 2004).

    An 11-tap Gaussian window of sigma 1.5, K1 = 0.01, K2 = 0.03, population covariances, and
    the mean taken over pixels at least 5 from the border: the settings of scikit-image's
    ``structural_similarity(gaussian_weights=True, sigma=1.5, use_sample_covariance=False)``.
    """
    if a.shape != b.shape:
        raise ValueError(f"planes differ in shape: {a.shape} vs {b.shape}")
    x, y = a.astype(np.float64), b.astype(np.float64)

    def blur(img: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(img, (11, 11), 1.5, borderType=cv2.BORDER_REFLECT)

    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
    pad = 5
    return float(s[pad:-pad, pad:-pad].mean()) if min(s.shape) > 2 * pad else float(s.mean())
