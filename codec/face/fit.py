"""The face model fitted to the keyframe, and the contour-delta basis both sides share.

The encoder sends a :class:`KeyframeFit` in the KEYFRAME packet; encoder and decoder derive the
same keyframe mesh from it with :func:`keyframe_mesh`.  Coordinates follow
:mod:`codec.face.geometry`: image points are (x, y) pixels, y down; model axes x right, y down,
z away from the camera.

The keyframe mesh ``K`` (N, 3) is in pixels, centred on the model centre::

    K = scale * Rz(roll) X  +  [offsets, 0]          (X: model vertices about the model centre)

and a frame with pose (theta_x, theta_y, theta_z, t_x, t_y) shows vertex k at

    p_k = [R (K_k + d_k)]_xy + origin + t            (eq. 3.3, orthographic; R = Rx Ry Rz)

where ``d_k`` is the local contour displacement of the tracked groups (zero elsewhere).  With
``roll`` 0 and no offsets this is :func:`codec.face.geometry.project` of the model itself.

Contour deltas are coded per tracked group as four coefficients (c_dx, c_dy, c_sx, c_sy) in
pixels: the group's vertices move by ``Rz(roll) (c_dx + c_sx u_i, c_dy + c_sy v_i)``, where
(u_i, v_i) are the vertex's model-frame offsets from the group centroid divided by the group's
half-width and half-height.  c_sx and c_sy are thus the change of the contour's half-width and
half-height (eye and mouth opening, mouth width); c_dx, c_dy its shift within the face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codec.errors import ModelError
from codec.face.geometry import rotation_matrix
from codec.face.model import FaceModel

#: The contour groups whose local deltas every MODEL-mode frame carries, in bitstream order.
TRACKED_GROUPS = ("right_eye", "left_eye", "outer_lips", "inner_lips")

#: Coefficients per tracked group: shift x, shift y, half-width change, half-height change.
COEFFS_PER_GROUP = 4


def rotation_2d(angle: float) -> np.ndarray:
    """The 2x2 rotation by ``angle`` radians (y down: positive turns x towards y)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True, eq=False)
class KeyframeFit:
    """Where the face model lies in the keyframe.

    Attributes
    ----------
    scale : float
        Pixels per model unit.
    roll : float
        In-plane rotation of the face in the keyframe, radians.
    origin : ndarray, shape (2,)
        Image position of the model centre, pixels.
    offsets : ndarray, shape (N, 2)
        Per-vertex 2-D adaptation of the model to this face, pixels.
    """

    scale: float
    roll: float
    origin: np.ndarray
    offsets: np.ndarray

    def __post_init__(self) -> None:
        origin = np.asarray(self.origin, dtype=np.float64).reshape(2)
        offsets = np.asarray(self.offsets, dtype=np.float64)
        if not (np.isfinite(self.scale) and self.scale > 0 and np.isfinite(self.roll)):
            raise ModelError(f"keyframe fit: scale {self.scale} and roll {self.roll} must be finite, scale positive")
        if (offsets.ndim != 2 or offsets.shape[1] != 2 or not np.all(np.isfinite(offsets))
                or not np.all(np.isfinite(origin))):
            raise ModelError("keyframe fit: origin (2,) and offsets (N, 2) must be finite")
        object.__setattr__(self, "scale", float(self.scale))
        object.__setattr__(self, "roll", float(self.roll))
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "offsets", offsets)

    @classmethod
    def rigid(cls, model: FaceModel, scale: float, roll: float, origin) -> "KeyframeFit":
        """A fit with no per-vertex adaptation."""
        return cls(scale, roll, origin, np.zeros((len(model.vertices), 2)))


def keyframe_mesh(model: FaceModel, fit: KeyframeFit) -> np.ndarray:
    """The keyframe mesh ``K`` (N, 3) in pixels about the model centre (see module docstring)."""
    if len(fit.offsets) != len(model.vertices):
        raise ModelError(f"keyframe fit has {len(fit.offsets)} offsets for a {len(model.vertices)}-vertex model")
    K = fit.scale * model.vertices @ rotation_matrix([0.0, 0.0, fit.roll]).T
    K[:, :2] += fit.offsets
    return K


def keyframe_points(model: FaceModel, fit: KeyframeFit) -> np.ndarray:
    """Image positions (N, 2) of the vertices in the keyframe."""
    return keyframe_mesh(model, fit)[:, :2] + fit.origin


def pose_points(mesh: np.ndarray, pose, origin: np.ndarray) -> np.ndarray:
    """Image positions (..., N, 2) of keyframe-mesh points (N, 3) under ``pose`` (..., 5)
    (eq. 3.3, orthographic); leading axes of ``pose`` are batch axes."""
    pose = np.asarray(pose, dtype=np.float64)
    R = rotation_matrix(pose[..., :3])
    return mesh @ np.swapaxes(R[..., :2, :], -1, -2) + origin + pose[..., None, 3:5]


def contour_basis(model: FaceModel, group: str) -> np.ndarray:
    """The (n, 2, 4) displacement basis of ``group`` in model axes (see module docstring)."""
    xy = model.vertices[model.groups[group], :2]
    rel = xy - xy.mean(axis=0)
    half = np.maximum(np.abs(rel).max(axis=0), 1e-9)
    u, v = rel[:, 0] / half[0], rel[:, 1] / half[1]
    basis = np.zeros((len(xy), 2, COEFFS_PER_GROUP))
    basis[:, 0, 0] = 1.0
    basis[:, 1, 1] = 1.0
    basis[:, 0, 2] = u
    basis[:, 1, 3] = v
    return basis


def contour_displacements(model: FaceModel, fit: KeyframeFit, coeffs: np.ndarray) -> np.ndarray:
    """Per-vertex displacements d (N, 3) of the keyframe mesh for ``coeffs`` (G, 4)."""
    coeffs = np.asarray(coeffs, dtype=np.float64).reshape(len(TRACKED_GROUPS), COEFFS_PER_GROUP)
    d = np.zeros((len(model.vertices), 3))
    turn = rotation_2d(fit.roll)
    for group, c in zip(TRACKED_GROUPS, coeffs):
        d[model.groups[group], :2] += (contour_basis(model, group) @ c) @ turn.T
    return d


def contour_coefficients(model: FaceModel, fit: KeyframeFit, pose, contours: dict[str, np.ndarray]) -> np.ndarray:
    """Least-squares coefficients (G, 4) of tracked image contours against the posed model.

    ``contours[group]`` is the tracked (n, 2) image contour of each tracked group, vertex for
    vertex with the model's group.  The image-plane delta from the rigidly posed keyframe
    contour is taken back to the face's frame through the in-plane part of R and the
    keyframe roll, then projected onto :func:`contour_basis`.
    """
    mesh = keyframe_mesh(model, fit)
    pose = np.asarray(pose, dtype=np.float64)
    A = rotation_matrix(pose[:3])[:2, :2] @ rotation_2d(fit.roll)
    out = np.zeros((len(TRACKED_GROUPS), COEFFS_PER_GROUP))
    for g, group in enumerate(TRACKED_GROUPS):
        ids = model.groups[group]
        tracked = np.asarray(contours[group], dtype=np.float64)
        if tracked.shape != (len(ids), 2) or not np.all(np.isfinite(tracked)):
            raise ModelError(f"tracked contour {group!r} must be finite ({len(ids)}, 2)")
        delta_img = tracked - pose_points(mesh[ids], pose, fit.origin)
        delta_model = np.linalg.solve(A, delta_img.T).T
        basis = contour_basis(model, group).reshape(-1, COEFFS_PER_GROUP)
        out[g] = np.linalg.lstsq(basis, delta_model.reshape(-1), rcond=None)[0]
    return out
