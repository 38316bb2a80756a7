"""Rigid motion of the face region: a 2-D similarity, and the 3-D rotation out of the image plane.

Step 1 of :mod:`codec.analysis.face_tracker`.  Corner features of the keyframe's face region
(the anchors, :func:`codec.analysis.optical_flow.corner_features`) are followed from the
previous frame and re-matched against the keyframe (:func:`~codec.analysis.optical_flow.follow_points`);
a similarity keyframe -> frame is fitted to them with RANSAC (``cv2.estimateAffinePartial2D``).
The flow starts from the centre-of-gravity prediction of eq. 2.24 applied to the whole face
region: constant velocity of the transform.

The same features (all that pass the forward-backward checks: RANSAC's similarity rejects exactly
those whose parallax shows the turn), with their depth on the keyframe mesh (:func:`mesh_depth`),
give the face's 3-D rigid motion: orthographic (eq. 3.3), fitted by Gauss-Newton from the
similarity, refitted once without the worst residuals (:func:`fit_motion3d`); it predicts the five
points (:func:`predict_points`).

Points are float64 (M, 2) arrays of (x, y) frame pixels (anchors float32); sizes are fractions of
the keyframe's inter-ocular distance (iod).

References
----------
.. [1] E. T. Akyüz, "Fitting active contour models to faces in videophone scenes", M.S. thesis,
   Electrical Engineering, Boğaziçi University, 1995, §2.7 (eq. 2.24) and §3.2 (eq. 3.3).
.. [2] M. A. Fischler and R. C. Bolles, "Random sample consensus: a paradigm for model fitting
   with applications to image analysis and automated cartography", Commun. ACM, 24(6):381-395,
   1981.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from codec.analysis import affine
from codec.analysis.optical_flow import flow_settings, follow_points, forward_backward_tolerance
from codec.analysis.tracker_state import Keyframe, Motion
from codec.face.fit import KeyframeFit, keyframe_mesh
from codec.face.geometry import rotation_jacobian, rotation_matrix
from codec.face.model import FaceModel

__all__ = ["MIN_FEATURES", "RigidMotion", "anchor_depth", "anchor_flow", "fit_motion3d", "follow_face",
           "mesh_depth", "predict_points"]

#: Face features that must follow the face (fewer: the face is lost).
MIN_FEATURES = 8
# Lucas-Kanade settings of the anchors (tuned on the shared clips with tools/track_accuracy.py;
# the step tolerance set by hand, coarser than OpenCV's default 0.01 px).
FLOW_WINDOW = 0.45            # iod
FLOW_LEVELS = 3
FLOW_ITERATIONS = 20
FLOW_EPSILON = 0.03           # pixels
#: RANSAC's inlier distance for the similarity, iod (and 1 px at least; set by hand).
RANSAC_DISTANCE = 0.06
#: The 3-D refit keeps the features within this distance, iod (and 1 px), or within
#: REFIT_MEDIANS times the median residual, whichever is larger (set by hand).
REFIT_DISTANCE = 0.05
REFIT_MEDIANS = 2.5
#: Gauss-Newton iterations of the 3-D motion, and the step (radians, pixels) that ends them.
MOTION3D_ITERATIONS = 8
MOTION3D_STEP = 1e-6
#: Damping of the out-of-plane angles θx, θy (Levenberg style): this fraction of what their
#: diagonal of J^T J would be for the features all DAMPING_LEVER pixels from the model centre
#: (N (s lever)², s the scale) is added to it, so that near-planar features, whose depth signal is
#: weak, still give a solvable system (set by hand; the lever is in pixels, not scaled with the face).
TILT_DAMPING = 1e-3
DAMPING_LEVER = 10.0
#: A 3-D motion with an angle beyond this (radians) is ill-posed: none is used.
MAX_ROTATION = 1.0
#: Anchors within this distance of a mesh vertex, iod, but on no triangle (the eye and mouth holes)
#: take the nearest vertices' depth.
HOLE_DISTANCE = 0.15


@dataclass(frozen=True, eq=False)
class RigidMotion:
    """What the face features say about this frame.

    Attributes
    ----------
    similarity : (2, 3) or None
        Keyframe -> frame; None when fewer than :data:`MIN_FEATURES` features followed.
    inliers : int
        Features that followed (RANSAC inliers; when it failed, those that passed the checks).
    anchors : (A, 2) float32 or None
        The anchors in this frame; those that failed or disagree with the similarity re-seeded
        from it.
    motion3d : (2, 4) or None
        The orthographic map ``(x - o, y - o, z, 1) -> frame`` (o the model centre in the
        keyframe), or None when ill-posed or too few features have depth.
    rotation : (3,) or None
        Its rotation (θx, θy, θz), radians, keyframe -> frame.
    """

    similarity: np.ndarray | None
    inliers: int
    anchors: np.ndarray | None = None
    motion3d: np.ndarray | None = None
    rotation: np.ndarray | None = None


def anchor_flow(iod: float) -> dict:
    """Lucas-Kanade settings for the anchors of a face with this iod."""
    return flow_settings(iod, FLOW_WINDOW, FLOW_LEVELS, FLOW_ITERATIONS, FLOW_EPSILON)


def anchor_depth(model: FaceModel, fit: KeyframeFit, anchors: np.ndarray, iod: float) -> np.ndarray:
    """Depth of the anchors (corner features, then the five points) on the keyframe mesh, pixels
    about the model centre; the five points' from the model's feature points."""
    mesh = keyframe_mesh(model, fit)
    depth = mesh_depth(mesh[:, :2] + fit.origin, mesh[:, 2], model.triangles, anchors, HOLE_DISTANCE * iod)
    depth[-5:] = fit.scale * model.feature_points()[:, 2]
    return depth


def mesh_depth(xy: np.ndarray, z: np.ndarray, triangles: np.ndarray, pts: np.ndarray, hole: float) -> np.ndarray:
    """Mesh depth at ``pts``: linear within the mesh triangle holding each point, NaN outside the
    mesh (hair, background); in its holes, or within ``hole`` pixels of a vertex, the nearest
    vertices' depth (inverse-distance weighted)."""
    a, b, c = (xy[triangles[:, k]] for k in range(3))                 # (T, 2) each
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(det) > 1e-9                                           # not degenerate
    d = pts.astype(np.float64)[:, None, :] - a[None]                   # (P, T, 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (d[..., 0] * e2[:, 1] - d[..., 1] * e2[:, 0]) / det
        v = (e1[:, 0] * d[..., 1] - e1[:, 1] * d[..., 0]) / det
    inside = ok & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9)   # edges count as inside
    zt = z[triangles]
    out = np.full(len(pts), np.nan)
    dist = np.linalg.norm(pts.astype(np.float64)[:, None, :] - xy[None], axis=2)   # (P, N)
    for i in range(len(pts)):
        j = np.flatnonzero(inside[i])
        if len(j):
            t = j[0]
            out[i] = zt[t, 0] + u[i, t] * (zt[t, 1] - zt[t, 0]) + v[i, t] * (zt[t, 2] - zt[t, 0])
        elif dist[i].min() < hole:
            near = np.argsort(dist[i])[:3]
            w = 1.0 / (dist[i, near] + 1e-6)
            out[i] = float(w @ z[near] / w.sum())
    return out


def follow_face(key: Keyframe, motion: Motion, y: np.ndarray) -> RigidMotion:
    """The face region's rigid motion keyframe -> ``y`` (see the module docstring)."""
    a0 = key.anchors
    # eq. 2.24 on the face region: constant-velocity guess of the transform
    step = affine.relative(motion.similarity, motion.previous_similarity)
    guess = affine.apply(step, motion.anchors).astype(np.float32)
    cur, ok = follow_points(motion.y, y, key.y, motion.anchors, guess, a0, key.face_flow,
                            forward_backward_tolerance(key.iod))
    if ok.sum() < MIN_FEATURES:
        return RigidMotion(None, int(ok.sum()))
    m, inl = cv2.estimateAffinePartial2D(a0[ok], cur[ok], method=cv2.RANSAC,
                                         ransacReprojThreshold=max(1.0, RANSAC_DISTANCE * key.iod))
    n = 0 if inl is None else int(inl.sum())
    if m is None or n < MIN_FEATURES:
        return RigidMotion(None, n)
    good = np.zeros(len(a0), bool)
    good[np.flatnonzero(ok)[inl.ravel() == 1]] = True
    anchors = np.where(good[:, None], cur, affine.apply(m, a0)).astype(np.float32)
    z = key.depth
    use = ok & np.isfinite(z)
    use[-5:] = False                 # the feature points themselves are measured separately
    if use.sum() < MIN_FEATURES:
        return RigidMotion(m, n, anchors)
    src, dst = a0.astype(np.float64), cur.astype(np.float64)
    o = key.fit.origin
    for _ in range(2):
        fitted = fit_motion3d(src[use], z[use], dst[use], m, o, motion.rotation)
        if fitted is None:
            break
        res = np.linalg.norm(np.column_stack([src - o, z, np.ones(len(z))]) @ fitted[0].T - dst, axis=1)
        keep = use & (res < max(1.0, REFIT_DISTANCE * key.iod, REFIT_MEDIANS * np.median(res[use])))
        if keep.sum() < MIN_FEATURES or keep.sum() == use.sum():
            break
        use = keep
    if fitted is None:
        return RigidMotion(m, n, anchors)
    return RigidMotion(m, n, anchors, *fitted)


def fit_motion3d(src: np.ndarray, z: np.ndarray, dst: np.ndarray, m: np.ndarray, origin: np.ndarray,
                 rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Orthographic rigid motion keyframe -> frame of points with depth (eq. 3.3).

    Fits ``dst ≈ s [R (x - o, y - o, z)]_xy + t + o`` by Gauss-Newton, from the similarity ``m``
    (scale, roll, translation) and the last ``rotation`` (θx, θy); ``o`` is ``origin``, the model
    centre in the keyframe.

    Returns
    -------
    (motion3d, theta) or None
        The (2, 4) map ``[s R[:2], t + o]`` and θ (3,), or None when the fit is ill-posed.
    """
    o = origin
    X = np.column_stack([src - o, z])
    s, ang = affine.scale_and_angle(m)
    th = rotation.copy()
    th[2] = ang
    t = affine.apply(m, o[None])[0] - o
    for _ in range(MOTION3D_ITERATIONS):
        proj = X @ rotation_matrix(th)[:2].T
        r = (dst - o - t - s * proj).ravel()
        J = np.column_stack([rotation_jacobian(X, th, s), proj.ravel(), np.tile([1.0, 0.0], len(X)),
                             np.tile([0.0, 1.0], len(X))])
        JtJ = J.T @ J + np.diag([TILT_DAMPING, TILT_DAMPING, 0, 0, 0, 0]) * len(X) * s * s * DAMPING_LEVER ** 2
        try:
            step = np.linalg.solve(JtJ, J.T @ r)
        except np.linalg.LinAlgError:
            return None
        th += step[:3]
        s += step[3]
        t = t + step[4:]
        if np.abs(step).max() < MOTION3D_STEP:
            break
    if not np.all(np.isfinite(th)) or np.abs(th).max() > MAX_ROTATION:
        return None
    return np.hstack([s * rotation_matrix(th)[:2], (t + o)[:, None]]), th


def predict_points(key: Keyframe, motion3d: np.ndarray) -> np.ndarray:
    """The keyframe's five points (5, 2) moved by the 3-D motion (their depth from the model)."""
    o = key.fit.origin
    X = np.column_stack([key.points - o, key.depth[-5:], np.ones(5)])
    return X @ motion3d.T
