"""Fit the face model to a keyframe: position, scale, in-plane rotation and 2-D vertex offsets.

Given the keyframe's five feature points and tracked contours (frame pixels, (x, y)), the
:class:`~codec.face.fit.KeyframeFit` is found in two steps:

1. **Rigid**: the similarity (scale, roll, origin) that maps the model's five feature points
   (x, y; the model centre is their centroid) onto the image points in the least-squares sense
   (Procrustes / Umeyama, no reflection).
2. **Per-vertex adaptation**: the vertices of the tracked contours (eyes, lips), the nose tip and
   the mouth corners are moved exactly onto the measured points; every other vertex gets a
   Gaussian-weighted average of those anchors' offsets (σ = half the inter-ocular distance),
   fading to zero far from them, so the cheeks, nose ridge and brows follow smoothly while the
   face outline keeps the model's shape.

References
----------
.. [1] S. Umeyama, "Least-squares estimation of transformation parameters between two point
   patterns", IEEE Trans. Pattern Anal. Mach. Intell., 13(4):376-380, 1991.
"""

from __future__ import annotations

import numpy as np

from codec.errors import AnalysisError
from codec.face.fit import TRACKED_GROUPS, KeyframeFit, keyframe_points
from codec.face.model import FaceModel

__all__ = ["fit_keyframe", "similarity"]


def similarity(src: np.ndarray, dst: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Least-squares (scale, angle, translation) with dst ≈ s R(angle) src + t (no reflection)."""
    src, dst = np.asarray(src, np.float64), np.asarray(dst, np.float64)
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    # complex-number form of 2-D Procrustes: b ≈ z a
    za = a[:, 0] + 1j * a[:, 1]
    zb = b[:, 0] + 1j * b[:, 1]
    denom = float((np.abs(za) ** 2).sum())
    if denom <= 1e-12:
        raise AnalysisError("degenerate feature points (all coincide)")
    z = (np.conj(za) * zb).sum() / denom
    s, ang = float(abs(z)), float(np.angle(z))
    c, sn = np.cos(ang), np.sin(ang)
    t = md - s * np.array([[c, -sn], [sn, c]]) @ ms
    return s, ang, t


def fit_keyframe(model: FaceModel, points5: np.ndarray, contours: dict[str, np.ndarray]) -> KeyframeFit:
    """The :class:`KeyframeFit` placing ``model`` on a keyframe (see the module docstring).

    ``contours[g]`` for g in TRACKED_GROUPS is (n_g, 2), vertex for vertex with the group.
    """
    p = np.asarray(points5, np.float64)
    feat = model.feature_points()[:, :2]
    scale, roll, origin = similarity(feat, p)
    rigid = KeyframeFit.rigid(model, scale, roll, origin)
    base = keyframe_points(model, rigid)
    targets: dict[int, np.ndarray] = {}
    for g in TRACKED_GROUPS:
        if g in contours:
            for v, q in zip(model.groups[g], np.asarray(contours[g], np.float64)):
                targets[int(v)] = q
    for g, q in (("nose_tip", p[2]), ("right_mouth_corner", p[3]), ("left_mouth_corner", p[4])):
        for v in model.groups.get(g, []):
            targets[int(v)] = q
    offsets = np.zeros((len(model.vertices), 2))
    if targets:
        ids = np.array(sorted(targets))
        d = np.array([targets[i] for i in ids]) - base[ids]
        offsets[ids] = d
        others = np.setdiff1d(np.arange(len(model.vertices)), ids)
        sigma = 0.5 * float(np.hypot(*(p[1] - p[0])))
        r2 = ((base[others, None, :] - base[None, ids, :]) ** 2).sum(-1)
        w = np.exp(-r2 / (2 * sigma * sigma))
        offsets[others] = (w @ d) / (w.sum(1) + 1.0)[:, None]
    return KeyframeFit(scale, roll, origin, offsets)
