"""The five feature points in a tracked frame (step 2 of :mod:`codec.analysis.face_tracker`).

Each point is followed on its own patch (:func:`codec.analysis.optical_flow.follow_points`), its
keyframe match tried from the frame-to-frame result and from the rigid prediction (which recovers
a point that drifted), and accepted within :data:`RADIUS` of the rigid prediction.  Then the
initialisation's own detectors are re-run near the points and averaged in where they agree with
the point or with its rigid prediction, which stops slow drift and brings back a point that
drifted off: the eye centres (dark region, :func:`~codec.analysis.face_init.eye_centres`),
the mouth corners (ends of the dark line between the lips near the tracked corners' line,
:func:`~codec.analysis.face_init.mouth_corners`) and, last, the eye centres of dlib's 5-point
model on the whole face (:func:`~codec.analysis.eye_anchor.predicted_eyes`).  What each detector
says on the keyframe itself is subtracted (:func:`detector_bias`; the 5-point model's turned and
scaled with the face), so a still face gives exactly the keyframe's points.

Points are float64 (5, 2) arrays of (x, y) frame pixels in the order of
:data:`codec.face.model.FEATURE_GROUPS`; sizes are fractions of the keyframe's inter-ocular
distance (iod).  Settings tuned on the shared clips with tools/track_accuracy.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codec.analysis import affine
from codec.analysis.eye_anchor import predicted_eyes
from codec.analysis.face_init import eye_centres, mouth_corners
from codec.analysis.face_layout import EYES, MOUTH_CORNERS, POINTS_FROM_3D
from codec.analysis.optical_flow import flow_settings, follow_points, forward_backward_tolerance
from codec.analysis.tracker_state import Keyframe, Motion

__all__ = ["ANCHOR_GATE", "ANCHOR_WEIGHT", "CORNER_GATE", "CORNER_WEIGHT", "EYE_GATE", "EYE_WEIGHT", "RADIUS",
           "TrackedPoints", "anchor_bias", "detector_bias", "follow_feature_points", "point_flow"]

#: Per point, iod: how far a followed point may lie from the rigid prediction (eyes, nose tip,
#: mouth corners).
RADIUS = (0.15, 0.15, 0.35, 0.25, 0.25)
#: An eye re-detection is averaged in within this distance, iod, of the point or of its rigid
#: prediction, with this weight.
EYE_GATE = 0.06
EYE_WEIGHT = 0.5
#: A mouth-corner re-detection is averaged in within this distance, iod, of the point or of its
#: rigid prediction, with this weight.
CORNER_GATE = 0.12
CORNER_WEIGHT = 0.5
#: The 5-point model's eye centres are averaged in within this distance, iod: the distance an eye
#: followed by the flow may lie from the rigid prediction (:data:`RADIUS`); further, it is not
#: the same eye.  Weight a half: per frame they lie about as far from the references as the
#: tracked eyes do (0.03-0.06 against 0.03-0.07 iod on the shared clips).
ANCHOR_GATE = RADIUS[0]
ANCHOR_WEIGHT = 0.5
# Lucas-Kanade settings of the feature points: a window this wide (iod), two pyramid levels, and
# OpenCV's default stop (30 iterations or a 0.01 px step).
FLOW_WINDOW = 0.4
FLOW_LEVELS = 2
FLOW_ITERATIONS = 30
FLOW_EPSILON = 0.01


@dataclass(frozen=True, eq=False)
class TrackedPoints:
    """The frame's five points, and the five the pose network is given.

    ``pose_points`` are ``points`` with :data:`~codec.analysis.face_layout.POINTS_FROM_3D` taken
    from the 3-D rigid prediction where there is one: the nose tip's patch changes with the
    rotation (its surroundings lie deeper), so its match lags the tip out of the image plane.
    Their eyes are those before the 5-point model's are averaged in: with the anchored ones
    the pose search (:mod:`codec.encoding.pose_search`) coded a pose further from the truth.
    """

    points: np.ndarray
    pose_points: np.ndarray


def point_flow(iod: float) -> dict:
    """Lucas-Kanade settings for the feature points of a face with this iod."""
    return flow_settings(iod, FLOW_WINDOW, FLOW_LEVELS, FLOW_ITERATIONS, FLOW_EPSILON)


def detector_bias(y: np.ndarray, points5: np.ndarray, cr: np.ndarray | None = None) -> np.ndarray:
    """What the re-detections find on the keyframe ``y`` (with its Cr samples ``cr``) less its
    points (5, 2); zero for the nose tip and where a detector finds nothing."""
    bias = np.zeros((5, 2))
    eyes = eye_centres(y, points5[EYES])
    corners = mouth_corners(y, points5[EYES], points5[MOUTH_CORNERS], cr)
    if eyes is not None:
        bias[EYES] = eyes - points5[EYES]
    if corners is not None:
        bias[MOUTH_CORNERS] = corners - points5[MOUTH_CORNERS]
    return bias


def anchor_bias(y: np.ndarray, points5: np.ndarray) -> np.ndarray:
    """What the 5-point model finds for the eyes on the keyframe ``y`` less its eye points (2, 2)."""
    return predicted_eyes(y, points5[EYES]) - points5[EYES]


def follow_feature_points(key: Keyframe, motion: Motion, y: np.ndarray, pred: np.ndarray, m: np.ndarray,
                          predicted_in_3d: bool, cr: np.ndarray | None = None) -> TrackedPoints:
    """The five points in ``y`` (see the module docstring); ``cr``, the frame's Cr samples at
    ``y``'s size, lets the mouth's re-detection tell an open mouth (:func:`mouth_corners`).

    ``pred`` is the rigid prediction of the points (from the 3-D motion when
    ``predicted_in_3d``, else from the similarity ``m``, keyframe -> frame).
    """
    prev = motion.points.astype(np.float32)
    # guess: last position moved with the face (the rigid step of this frame)
    guess = affine.apply(affine.relative(m, motion.similarity), prev).astype(np.float32)
    cur, ok = follow_points(motion.y, y, key.y, prev, guess, key.points.astype(np.float32), key.point_flow,
                            forward_backward_tolerance(key.iod), pred=pred)
    radius = key.iod * np.array(RADIUS)
    out = pred.copy()
    for i in range(5):
        if ok[i] and np.hypot(*(cur[i] - pred[i])) < radius[i]:
            out[i] = cur[i]
        else:   # keep the point's last offset from the rigid prediction
            out[i] = pred[i] + np.clip(motion.points[i] - affine.apply(motion.similarity, key.points[i:i + 1])[0],
                                       -radius[i], radius[i])
    _average_in(out, pred, EYES, _less(eye_centres(y, out[EYES]), key.detector_bias[EYES]), key.iod, EYE_GATE,
                EYE_WEIGHT)
    corners = mouth_corners(y, out[EYES], out[MOUTH_CORNERS], cr)
    _average_in(out, pred, MOUTH_CORNERS, _less(corners, key.detector_bias[MOUTH_CORNERS]), key.iod, CORNER_GATE,
                CORNER_WEIGHT)
    pose_points = out.copy()        # the eyes before the 5-point model's (see TrackedPoints)
    # the 5-point model's bias turns and scales with the face (the similarity's linear part)
    _average_in(out, pred, EYES, predicted_eyes(y, out[EYES]) - key.anchor_bias @ m[:, :2].T, key.iod,
                ANCHOR_GATE, ANCHOR_WEIGHT)
    if predicted_in_3d:
        sel = list(POINTS_FROM_3D)
        pose_points[sel] = pred[sel]
    return TrackedPoints(out, pose_points)


def _less(found: np.ndarray | None, bias: np.ndarray) -> np.ndarray | None:
    """A re-detection less its keyframe bias (None stays None)."""
    return None if found is None else found - bias


def _average_in(out: np.ndarray, pred: np.ndarray, which: slice, found: np.ndarray | None, iod: float, gate: float,
                weight: float) -> None:
    """Move ``out[which]`` by ``weight`` towards a re-detection ``found`` (its keyframe bias
    already taken off) where it lies within ``gate`` iod (of ``iod`` pixels) of the point or of
    its rigid prediction ``pred[which]``; in place.

    Near the point, the re-detection stops a slow drift; near the prediction, it brings back a
    point that has drifted off (as the keyframe match is also tried from the prediction)."""
    if found is None:
        return
    near = ((np.linalg.norm(found - out[which], axis=1) < gate * iod)
            | (np.linalg.norm(found - pred[which], axis=1) < gate * iod))
    out[which][near] += weight * (found[near] - out[which][near])
