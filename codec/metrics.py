"""Picture quality measures of 8-bit planes: PSNR, SSIM and multi-scale SSIM."""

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


#: SSIM's constants (Wang et al. 2004): C1 = (K1 L)^2, C2 = (K2 L)^2 with K1 = 0.01, K2 = 0.03, L = 255.
C1, C2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
#: SSIM's window: 11 taps of a Gaussian of sigma 1.5 (Wang et al. 2004); the statistics are kept
#: where the window lies inside the plane, :data:`WINDOW_RADIUS` from the border.
WINDOW, SIGMA, WINDOW_RADIUS = 11, 1.5, 5
#: MS-SSIM's weights of scales 1 (full size) to 5 (Wang, Simoncelli & Bovik 2003, Table 1 / eq. 7).
MS_SSIM_WEIGHTS = (0.0448, 0.2856, 0.3001, 0.2363, 0.1333)


def _blur(img: np.ndarray) -> np.ndarray:
    return cv2.GaussianBlur(img, (WINDOW, WINDOW), SIGMA, borderType=cv2.BORDER_REFLECT)


def _local_stats(x: np.ndarray, y: np.ndarray):
    """Local means, variances and covariance of two float planes under the SSIM window."""
    mx, my = _blur(x), _blur(y)
    return mx, my, _blur(x * x) - mx * mx, _blur(y * y) - my * my, _blur(x * y) - mx * my


def _interior_mean(m: np.ndarray) -> float:
    pad = WINDOW_RADIUS
    return float(m[pad:-pad, pad:-pad].mean()) if min(m.shape) > 2 * pad else float(m.mean())


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    """Mean SSIM of two 8-bit planes (Wang et al. 2004).

    An 11-tap Gaussian window of sigma 1.5, K1 = 0.01, K2 = 0.03, population covariances, and
    the mean taken over pixels at least 5 from the border: the settings of scikit-image's
    ``structural_similarity(gaussian_weights=True, sigma=1.5, use_sample_covariance=False)``.
    """
    if a.shape != b.shape:
        raise ValueError(f"planes differ in shape: {a.shape} vs {b.shape}")
    mx, my, vx, vy, cxy = _local_stats(a.astype(np.float64), b.astype(np.float64))
    s = ((2 * mx * my + C1) * (2 * cxy + C2)) / ((mx * mx + my * my + C1) * (vx + vy + C2))
    return _interior_mean(s)


def similarity_db(value: float) -> float:
    """An SSIM or MS-SSIM value in dB, -10 log10(1 - value), as BD-rate on MS-SSIM is usually taken;
    identical planes (1 - value = 0) give 100 dB, as :data:`PSNR_CAP`."""
    return PSNR_CAP if value >= 1 else min(PSNR_CAP, -10.0 * float(np.log10(1.0 - value)))


def ms_ssim_scales(height: int, width: int) -> int:
    """How many of MS-SSIM's five scales a ``height`` x ``width`` plane holds: scale k (1-based)
    is the plane halved k - 1 times, and it counts while its smaller side holds one window."""
    scales = 1
    while scales < len(MS_SSIM_WEIGHTS) and min(height, width) >> scales >= WINDOW:
        scales += 1
    return scales


def ms_ssim(a: np.ndarray, b: np.ndarray) -> float:
    """Multi-scale SSIM of two 8-bit planes (Wang, Simoncelli & Bovik 2003, eq. 7).

    MS-SSIM = l_M^w_M * prod_j cs_j^w_j over scales j = 1..M: the contrast-structure term of
    every scale and the luminance term of the coarsest, each the mean over the window's valid
    positions (the same window and constants as :func:`ssim`), negative terms clipped to 0. Each
    scale is the previous one cropped to even size and averaged over 2x2 blocks. Planes of at
    least 176 px (11 * 2^4) have the paper's five scales and weights, and give
    ``pytorch_msssim.ms_ssim``'s value; on smaller planes (a QCIF frame, a face box) the scales
    that no longer hold one window are left out (:func:`ms_ssim_scales`) and the remaining
    weights rescaled to the five weights' sum (1.0001 as published).
    """
    if a.shape != b.shape:
        raise ValueError(f"planes differ in shape: {a.shape} vs {b.shape}")
    scales = ms_ssim_scales(*a.shape)
    weights = np.array(MS_SSIM_WEIGHTS[:scales]) * (sum(MS_SSIM_WEIGHTS) / sum(MS_SSIM_WEIGHTS[:scales]))
    x, y = a.astype(np.float64), b.astype(np.float64)
    terms = []
    for k in range(scales):
        mx, my, vx, vy, cxy = _local_stats(x, y)
        cs = (2 * cxy + C2) / (vx + vy + C2)
        if k == scales - 1:
            terms.append(_interior_mean(cs * (2 * mx * my + C1) / (mx * mx + my * my + C1)))
        else:
            terms.append(_interior_mean(cs))
            h, w = (x.shape[0] // 2) * 2, (x.shape[1] // 2) * 2
            x = x[:h, :w].reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3))
            y = y[:h, :w].reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3))
    return float(np.prod(np.maximum(terms, 0.0) ** weights))
