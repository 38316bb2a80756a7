"""Rigid head motion and orthographic projection (thesis §3.2, eqs. 3.1-3.3).

Shared by encoder and decoder.  Model coordinates are those of :mod:`codec.face.model`
(x right, y down, z away from the camera); image points are (M, 2) float64 (x, y) pixels, y down.

A pose is five numbers ``(theta_x, theta_y, theta_z, t_x, t_y)``: rotations in radians about the
model axes, composed as R = Rx Ry Rz (eq. 3.2), and an image translation in pixels.  The
rotation acts about a pivot (the model centre, or the nose tip as in §3.5.1) and is relative to
the keyframe, whose view the :class:`View` records: a vertex X lands at

    p = scale * [R (X - pivot)]_xy + origin + t                (eq. 3.3, orthographic, eq. 3.4
                                                               with f_c -> infinity)

where ``origin`` is where the pivot appears in the keyframe.  The thesis adopts the orthographic
case for videophone scenes; T_z is dropped as in §3.5.1 and the scale is fixed by the keyframe.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codec.errors import ModelError


def rotation_matrix(theta) -> np.ndarray:
    """R = Rx(theta_x) Ry(theta_y) Rz(theta_z) (eqs. 3.1-3.2).

    Parameters
    ----------
    theta : array_like, shape (..., 3)
        Rotation angles in radians about x, y and z; leading axes are batch axes.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    theta = np.asarray(theta, dtype=np.float64)
    if theta.ndim == 1:  # one rotation: the same products on Python floats, without array overhead
        (ca, cb, cc), (sa, sb, sc) = np.cos(theta).tolist(), np.sin(theta).tolist()
        return np.array(_rxryrz(ca, cb, cc, sa, sb, sc))
    (ca, cb, cc), (sa, sb, sc) = np.moveaxis(np.cos(theta), -1, 0), np.moveaxis(np.sin(theta), -1, 0)
    R = np.empty(theta.shape[:-1] + (3, 3))
    R[..., 0, :], R[..., 1, :], R[..., 2, :] = (np.stack(row, axis=-1) for row in _rxryrz(ca, cb, cc, sa, sb, sc))
    return R


def _rxryrz(ca, cb, cc, sa, sb, sc):
    """The product Rx(a) Ry(b) Rz(c), written out, as three rows of three (floats or arrays)."""
    return ((cb * cc, -cb * sc, sb),
            (ca * sc + sa * sb * cc, ca * cc - sa * sb * sc, -sa * cb),
            (sa * sc - ca * sb * cc, sa * cc + ca * sb * sc, ca * cb))


#: Generators of the rotations about x, y and z: d/da Rx(a) = G[0] Rx(a), and likewise for y, z.
ROTATION_GENERATORS = np.array([[[0, 0, 0], [0, 0, -1], [0, 1, 0]],
                                [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
                                [[0, -1, 0], [1, 0, 0], [0, 0, 0]]], dtype=np.float64)


def rotation_jacobian(rel: np.ndarray, theta, scale: float) -> np.ndarray:
    """Derivatives of the projected points ``scale [R(theta) X]_xy`` by the three angles (eq. 3.3).

    With R = Rx Ry Rz (eq. 3.2): dR/dtheta_x = G_x R, dR/dtheta_y = Rx G_y Rx^T R and
    dR/dtheta_z = R G_z (:data:`ROTATION_GENERATORS`).

    Parameters
    ----------
    rel : ndarray, shape (N, 3)
        Points X about the pivot.
    theta : array_like, shape (3,)
        Rotation angles in radians.
    scale : float
        Pixels per unit of ``rel``.

    Returns
    -------
    ndarray, shape (2 N, 3)
        Row 2 i + c: d (x, y)[c] of point i; column j: by theta_j.
    """
    G = ROTATION_GENERATORS
    R = rotation_matrix(theta)
    rx = rotation_matrix([theta[0], 0.0, 0.0])
    derivs = (G[0] @ R, rx @ G[1] @ rx.T @ R, R @ G[2])
    return np.stack([scale * (rel @ dR[:2].T).ravel() for dR in derivs], axis=1)


def rotation_angles(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rotation_matrix`: (theta_x, theta_y, theta_z) with |theta_y| <= pi/2."""
    R = np.asarray(R, dtype=np.float64)
    ty = np.arcsin(np.clip(R[0, 2], -1.0, 1.0))
    tx = np.arctan2(-R[1, 2], R[2, 2])
    tz = np.arctan2(-R[0, 1], R[0, 0])
    return np.array([tx, ty, tz])


@dataclass(frozen=True)
class View:
    """The keyframe view: model-to-image scale and where the pivot lies.

    Attributes
    ----------
    scale : float
        Pixels per model unit (orthographic magnification).
    pivot : ndarray, shape (3,)
        Model point the rotation is about (the model centre, or the nose tip of §3.5.1).
    origin : ndarray, shape (2,)
        Image position (pixels) of the pivot in the keyframe.
    """

    scale: float
    pivot: np.ndarray
    origin: np.ndarray

    def __post_init__(self) -> None:
        pivot = np.asarray(self.pivot, dtype=np.float64).reshape(3)
        origin = np.asarray(self.origin, dtype=np.float64).reshape(2)
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ModelError(f"view scale must be positive and finite, got {self.scale}")
        if not (np.all(np.isfinite(pivot)) and np.all(np.isfinite(origin))):
            raise ModelError("view pivot and origin must be finite")
        object.__setattr__(self, "scale", float(self.scale))
        object.__setattr__(self, "pivot", pivot)
        object.__setattr__(self, "origin", origin)


def project(points3d: np.ndarray, pose, view: View) -> np.ndarray:
    """Orthographic image of model points under a pose (eq. 3.3, then X = x, Y = y).

    Parameters
    ----------
    points3d : ndarray, shape (N, 3) or (B, N, 3)
        Model points (e.g. ``FaceModel.vertices`` or ``FaceModel.feature_points()``).
    pose : array_like, shape (5,) or (B, 5)
        (theta_x, theta_y, theta_z) in radians, (t_x, t_y) in pixels.
    view : View
        Keyframe scale, pivot and origin.

    Returns
    -------
    ndarray, shape (N, 2) or (B, N, 2)
        Image points (x, y) in pixels.
    """
    pose = np.asarray(pose, dtype=np.float64)
    R = rotation_matrix(pose[..., :3])
    rel = np.asarray(points3d, dtype=np.float64) - view.pivot
    rotated = np.einsum("...ij,...nj->...ni", R[..., :2, :], rel)
    return view.scale * rotated + view.origin + pose[..., None, 3:5]


def fit_view(points2d: np.ndarray, points3d: np.ndarray, pivot: np.ndarray) -> View:
    """Least-squares keyframe view: scale and origin mapping frontal model points to the image.

    Solves min over (s, o) of sum_j |s (X_j - pivot)_xy + o - p_j|^2 with the keyframe taken as
    the reference pose (R = I), the thesis's initial frame of eqs. 3.13-3.14.
    """
    p = np.asarray(points2d, dtype=np.float64)
    q = np.asarray(points3d, dtype=np.float64)[:, :2] - np.asarray(pivot)[:2]
    if p.shape != q.shape or not np.all(np.isfinite(p)):
        raise ModelError(f"fit_view needs finite points shaped {q.shape}, got {p.shape}")
    qc, pc = q - q.mean(0), p - p.mean(0)
    scale = float(np.sum(qc * pc) / np.sum(qc * qc))
    return View(scale=scale, pivot=np.asarray(pivot), origin=p.mean(0) - scale * q.mean(0))
