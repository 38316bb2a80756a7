"""The face tracker's state: what it keeps of the keyframe, and what it carries between frames.

Both are immutable: each tracked frame makes a new :class:`Motion`.  Points are float64 (M, 2)
arrays of (x, y) frame pixels (the anchors float32, as OpenCV's optical flow takes them); maps
are 2x3 similarity matrices (:mod:`codec.analysis.affine`); sizes scale with the keyframe's
inter-ocular distance (iod).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codec.analysis import affine
from codec.analysis.face_layout import FaceLayout
from codec.analysis.features import FeatureSnakes
from codec.analysis.pose import PoseEstimator
from codec.face.fit import KeyframeFit

__all__ = ["Keyframe", "Motion"]


@dataclass(frozen=True, eq=False)
class Keyframe:
    """The keyframe's analysis, against which every later frame is measured.

    Attributes
    ----------
    y : (H, W) uint8
        The keyframe's luma plane.
    points : (5, 2)
        Its five feature points.
    contours, shapes : dict of str to (n_g, 2)
        Per tracked group: the contour fitted on the keyframe, and the snake's start shape there
        (the model contour placed on the points), which later frames start from.
    iod : float
        Inter-ocular distance, pixels.
    box : (x0, y0, x1, y1)
        The face region (:func:`codec.analysis.face_region.face_box`).
    template : (h, w) float32
        The face region's standardised image.
    anchors : (A, 2) float32
        Corner features of the face region, then the five points.
    depth : (A,)
        Depth of each anchor on the keyframe mesh, pixels about the model centre (NaN off the
        mesh); the five points' from the model's feature points.
    detector_bias : (5, 2)
        What the per-frame re-detections say on the keyframe itself, less its points (zero for
        the nose tip, and where a detector found nothing).
    anchor_bias : (2, 2)
        What dlib's 5-point model says for the eye centres on the keyframe, less its eye points
        (:func:`codec.analysis.feature_points.anchor_bias`).
    fit : KeyframeFit
        The face model fitted to the keyframe.
    layout : FaceLayout
        The mouth corners' positions in the lip contours.
    snakes : FeatureSnakes
        Potential fields and snakes sized for this face.
    estimator : PoseEstimator
        The pose network, relative to the keyframe's points.
    face_flow, point_flow : dict
        Lucas-Kanade settings (``cv2.calcOpticalFlowPyrLK`` keywords) for the face region's
        anchors and for the feature points.
    """

    y: np.ndarray
    points: np.ndarray
    contours: dict[str, np.ndarray]
    shapes: dict[str, np.ndarray]
    iod: float
    box: tuple[int, int, int, int]
    template: np.ndarray
    anchors: np.ndarray
    depth: np.ndarray
    detector_bias: np.ndarray
    anchor_bias: np.ndarray
    fit: KeyframeFit
    layout: FaceLayout
    snakes: FeatureSnakes
    estimator: PoseEstimator
    face_flow: dict
    point_flow: dict


@dataclass(frozen=True, eq=False)
class Motion:
    """What the tracker carries from the last tracked frame to the next.

    Attributes
    ----------
    y : (H, W) uint8
        The last frame's luma plane.
    patch : (h, w) float32
        Its face region in keyframe geometry, standardised.
    similarity, previous_similarity : (2, 3)
        Keyframe -> last frame, and keyframe -> the frame before it.
    rotation : (3,)
        Keyframe -> last frame 3-D rotation (θx, θy, θz), radians.
    points : (5, 2)
        The last frame's five points.
    anchors : (A, 2) float32
        Where the keyframe's anchors are in the last frame.
    """

    y: np.ndarray
    patch: np.ndarray
    similarity: np.ndarray
    previous_similarity: np.ndarray
    rotation: np.ndarray
    points: np.ndarray
    anchors: np.ndarray

    @classmethod
    def at_keyframe(cls, key: Keyframe) -> "Motion":
        """The state on the keyframe itself: no motion yet."""
        return cls(y=key.y, patch=key.template, similarity=affine.IDENTITY,
                   previous_similarity=affine.IDENTITY, rotation=np.zeros(3),
                   points=key.points.copy(), anchors=key.anchors.copy())
