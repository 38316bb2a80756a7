"""Head pose from five feature points (thesis §3.4-3.5.1).

The encoder tracks five feature points P1..P5 (Fig. 3.3) in every frame, always in this order:
right-eye centre, left-eye centre, nose tip, right mouth corner, left mouth corner ("right" is
the subject's right, image left).  Points are (5, 2) float64 (x, y) pixels, y down.  The pose of
frame k, relative to the keyframe (frame 0), is ``(theta_x, theta_y, theta_z, t_x, t_y)``:
radians, R = Rx Ry Rz about the model centre (the centroid of P1..P5 in the model), and the
image translation of that centre in pixels; see :mod:`codec.face.geometry`.

Three estimators share these inputs:

* :class:`PoseEstimator` — the network of §3.5: displacements from the keyframe (eqs. 3.13-3.14)
  normalised by the keyframe's inter-ocular distance, a sigmoid hidden layer (eq. B1) and linear
  outputs, run in numpy from the shipped weights (``pose_weights.npz``).
* :func:`pose_lsq` — analytic baseline: Gauss-Newton least squares on the orthographic model.
* :func:`pose_pnp` — OpenCV ``solvePnP`` baseline with a near-orthographic camera.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import cv2
import numpy as np

from codec.analysis.face_layout import NOSE_TIP
from codec.errors import AnalysisError, ModelError
from codec.face.geometry import (
    View,
    fit_view,
    project,
    rotation_angles,
    rotation_jacobian,
)
from codec.face.model import FaceModel, default_model

#: The points other than the nose tip, in order (the 8 -> 3 network's inputs, §3.5.1).
_NOT_NOSE = np.array([i for i in range(5) if i != NOSE_TIP])
#: Inter-ocular distance (pixels) of the QCIF clips, the scale the noise levels refer to.
IOD_QCIF = 27.0
DEFAULT_WEIGHTS = "pose_weights.npz"
#: SHA-256 of the shipped weights; the command that made them is stored inside the file.
WEIGHTS_SHA256 = "8b917b5907435a22a20fe881d3c8b7e64983f300175338cb5b8f37335a7d8e3b"


def check_points(points, name: str = "points") -> np.ndarray:
    """Return ``points`` as a finite (5, 2) float64 array, or raise AnalysisError."""
    try:
        p = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise AnalysisError(f"{name}: not numeric ({exc})") from exc
    if p.shape != (5, 2):
        raise AnalysisError(f"{name}: expected five (x, y) points shaped (5, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise AnalysisError(f"{name}: contains NaN or infinity")
    return p


def check_keyframe(points0) -> tuple[np.ndarray, float]:
    """Checked keyframe points and their inter-ocular distance; AnalysisError if it is zero."""
    p0 = check_points(points0, "keyframe points")
    iod = float(inter_ocular(p0))
    if not iod > 1e-6:
        raise AnalysisError("keyframe points: the two eye centres coincide (zero inter-ocular "
                            "distance)")
    return p0, iod


def inter_ocular(points0: np.ndarray) -> np.ndarray:
    """Distance between the eye centres P1 and P2 (pixels); shape (...,) for (..., 5, 2)."""
    return np.linalg.norm(points0[..., 0, :] - points0[..., 1, :], axis=-1)


def network_inputs(points0: np.ndarray, points: np.ndarray, variant: str) -> np.ndarray:
    """Normalised displacement inputs of the network (eqs. 3.13-3.14).

    Parameters
    ----------
    points0, points : ndarray, shape (..., 5, 2)
        Feature points of the keyframe and of frame k (already checked).
    variant : {"full", "nose"}
        "full": the ten displacements D_j = P_k^j - P_0^j (10 -> 5 network of §3.5).
        "nose": the eight displacements of P1, P2, P4, P5 relative to the nose's own
        (8 -> 3 network of §3.5.1), which do not depend on the translation.

    Returns
    -------
    ndarray, shape (..., 10) or (..., 8)
        Displacements divided by the keyframe's inter-ocular distance, so that the network
        does not depend on resolution.
    """
    d = (points - points0) / inter_ocular(points0)[..., None, None]
    if variant == "nose":
        d = d[..., _NOT_NOSE, :] - d[..., NOSE_TIP:NOSE_TIP + 1, :]
    elif variant != "full":
        raise ModelError(f"unknown network variant {variant!r}")
    return d.reshape(*d.shape[:-2], -1)


@dataclass(frozen=True)
class PoseNet:
    """A one-hidden-layer network, inference only (numpy).

    ``y = W2 sigmoid(W1 ((x - in_mean) / in_std) + b1) + b2``, scaled by ``out_scale``
    (eq. B1 hidden nodes; the outputs are linear, not sigmoid as in eq. B3, because the targets
    are signed regression values, not classes).  When ``noise_input`` is set, the last input is
    the expected landmark noise divided by the inter-ocular distance, which lets one network be
    exact on clean points and regularised on noisy ones.
    """

    variant: str
    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray
    in_mean: np.ndarray
    in_std: np.ndarray
    out_scale: np.ndarray
    noise_input: bool
    command: str

    def __post_init__(self) -> None:
        # Fold the input standardisation and the output scale into the weights, once.
        w1 = self.w1 / self.in_std[:, None]
        object.__setattr__(self, "_w1", w1)
        object.__setattr__(self, "_b1", self.b1 - self.in_mean @ w1)
        object.__setattr__(self, "_w2", self.w2 * self.out_scale)
        object.__setattr__(self, "_b2", self.b2 * self.out_scale)

    def __call__(self, features: np.ndarray, noise_rel: float | np.ndarray = 0.0) -> np.ndarray:
        """Outputs (..., 5) for "full" or (..., 3) for "nose" from (..., 10 | 8) features."""
        h = features @ self._w1[:features.shape[-1]] + self._b1
        if self.noise_input:
            h = h + np.asarray(noise_rel, dtype=np.float64)[..., None] * self._w1[-1]
        h = 1.0 / (1.0 + np.exp(-h))
        return h @ self._w2 + self._b2


def load_net(path: str | Path) -> PoseNet:
    """Load network weights from an .npz file written by tools/train_pose.py.

    Raises
    ------
    ModelError
        If the file is missing, not an .npz, lacks an array, or the shapes disagree.
    """
    keys = ("w1", "b1", "w2", "b2", "in_mean", "in_std", "out_scale")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.asarray(z[k], dtype=np.float64) for k in keys}
            variant, noise_input, command = str(z["variant"]), bool(z["noise_input"]), str(z["command"])
    except (OSError, ValueError, KeyError) as exc:
        raise ModelError(f"{path}: not a pose weights file ({exc})") from exc
    n_in = {"full": 10, "nose": 8}.get(variant, -1) + int(noise_input)
    n_out = {"full": 5, "nose": 3}.get(variant, -1)
    hidden = arrays["b1"].shape[0] if arrays["b1"].ndim == 1 else -1
    expect = {"w1": (n_in, hidden), "b1": (hidden,), "w2": (hidden, n_out), "b2": (n_out,),
              "in_mean": (n_in,), "in_std": (n_in,), "out_scale": (n_out,)}
    bad = [k for k, shape in expect.items() if arrays[k].shape != shape]
    if n_in < 0 or n_out < 0 or bad:
        raise ModelError(f"{path}: variant {variant!r} with malformed arrays {bad}")
    return PoseNet(variant=variant, noise_input=noise_input, command=command, **arrays)


@cache
def default_net() -> PoseNet:
    """The network shipped in the package (``codec/analysis/pose_weights.npz``).

    Raises
    ------
    ModelError
        If the file is missing or its SHA-256 is not :data:`WEIGHTS_SHA256`.
    """
    resource = resources.files("codec.analysis") / DEFAULT_WEIGHTS
    try:
        digest = hashlib.sha256(resource.read_bytes()).hexdigest()
    except OSError as exc:
        raise ModelError(f"pose weights {DEFAULT_WEIGHTS} missing from the package") from exc
    if digest != WEIGHTS_SHA256:
        raise ModelError(f"pose weights {DEFAULT_WEIGHTS} damaged: sha256 {digest}")
    with resources.as_file(resource) as path:
        return load_net(path)


class PoseEstimator:
    """Pose of each frame from its five feature points, relative to the keyframe (§3.5).

    Parameters
    ----------
    points0 : array_like, shape (5, 2)
        Feature points of the keyframe, taken as the reference pose.
    model : FaceModel, optional
        Face model whose :meth:`FaceModel.feature_points` give the depth of P1..P5; the
        shipped model by default.
    net : PoseNet, optional
        Network weights; the shipped ones by default.
    noise_px : float
        Expected landmark noise (pixels, standard deviation) of the tracker, fed to networks
        trained with a noise input; 0 treats the points as exact.

    Attributes
    ----------
    view : View
        The keyframe's scale and origin (pivot: the model centre), fitted to ``points0``:
        ``project(model.vertices, pose, view)`` is the mesh in frame k.
    iod : float
        Keyframe inter-ocular distance (pixels).
    """

    def __init__(self, points0, model: FaceModel | None = None, net: PoseNet | None = None,
                 noise_px: float = 0.0) -> None:
        self.points0, self.iod = check_keyframe(points0)
        if not (np.isfinite(noise_px) and noise_px >= 0):
            raise AnalysisError(f"noise_px must be a finite non-negative number, got {noise_px}")
        self.model = model or default_model()
        self.net = net or default_net()
        self.features3d = self.model.feature_points()
        self.view = fit_view(self.points0, self.features3d, np.zeros(3))
        self.noise_rel = noise_px / self.iod

    def estimate(self, points) -> np.ndarray:
        """Pose (theta_x, theta_y, theta_z, t_x, t_y) of a frame's five points.

        For the 8 -> 3 network the translation is not read from the nose alone (§3.5.1): about
        the model centre it is the least-squares fit over all five points, their mean
        displacement, whatever the rotation; this averages their noise.
        """
        p = check_points(points)
        out = self.net(network_inputs(self.points0, p, self.net.variant), self.noise_rel)
        if self.net.variant == "full":
            return np.concatenate([out[:3], out[3:] * self.iod])
        return np.concatenate([out, np.mean(p - self.points0, axis=0)])


def _jacobian(rel: np.ndarray, theta: np.ndarray, scale: float) -> np.ndarray:
    """d project / d pose, shape (2 N, 5), for the Gauss-Newton baseline: the rotation's
    :func:`~codec.face.geometry.rotation_jacobian`, then the image translation's."""
    n = len(rel)
    return np.column_stack([rotation_jacobian(rel, theta, scale), np.tile([1.0, 0.0], n),
                            np.tile([0.0, 1.0], n)])


def _targets(points0, points, features3d: np.ndarray) -> tuple[View, np.ndarray]:
    """Keyframe view and the baselines' target points: the frontal model image moved by the
    measured displacements P_k - P_0 (eqs. 3.13-3.14), the same inputs the network sees.

    Using displacements rather than the raw points makes frame 0 the reference pose even when
    the person's face is not shaped like the model, as for the network.
    """
    (p0, _), p = check_keyframe(points0), check_points(points)
    view = fit_view(p0, features3d, np.zeros(3))
    return view, project(features3d, np.zeros(5), view) + (p - p0)


def pose_lsq(points0, points, features3d: np.ndarray, iterations: int = 20) -> np.ndarray:
    """Least-squares orthographic pose (§3.4.1 in spirit, on the exact model of eq. 3.3).

    The keyframe fixes scale and origin (:func:`fit_view`, pivot at the model centre); then
    Gauss-Newton minimises sum_j |project(X_j, pose) - Q_j|^2 from the frontal pose, where Q
    are the displaced model points of :func:`_targets`.
    """
    view, q = _targets(points0, points, features3d)
    pose = np.zeros(5)
    for _ in range(iterations):
        r = (q - project(features3d, pose, view)).ravel()
        J = _jacobian(features3d - view.pivot, pose[:3], view.scale)
        step = np.linalg.solve(J.T @ J, J.T @ r)
        pose += step
        if np.max(np.abs(step)) < 1e-7:
            break
    return pose


def pose_pnp(points0, points, features3d: np.ndarray, depth: float = 1e4) -> np.ndarray:
    """OpenCV ``solvePnP`` pose with a camera ``depth`` model units away (near-orthographic).

    Same targets as :func:`pose_lsq`.  The focal length is set so the keyframe scale holds at
    that depth; the frontal pose is the initial guess, without which OpenCV refuses five
    non-coplanar points.
    """
    view, q = _targets(points0, points, features3d)
    f = view.scale * depth
    K = np.array([[f, 0.0, view.origin[0]], [0.0, f, view.origin[1]], [0.0, 0.0, 1.0]])
    rvec, tvec = np.zeros((3, 1)), np.array([[0.0], [0.0], [depth]])
    ok, rvec, tvec = cv2.solvePnP(features3d - view.pivot, q, K, None, rvec, tvec,
                                  useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise AnalysisError("solvePnP found no pose")
    angles = rotation_angles(cv2.Rodrigues(rvec)[0])
    return np.concatenate([angles, f * tvec[:2, 0] / tvec[2, 0]])
