"""Faces and their eye centres and nose base in a luma plane: dlib's HOG detector and 5-point model.

The detector is dlib's frontal face detector (histograms of oriented gradients and a linear
SVM, [1]_) and the landmarks its 5-point shape predictor (an ensemble of regression trees, [2]_;
model file ``shape_predictor_5_face_landmarks.dat`` beside this module, CC0, see
``NOTICE.dlib-models.txt``).  The detector ships beside it as ``frontal_face_detector.svm``,
what dlib's ``get_frontal_face_detector().save()`` writes: loading that file takes a millisecond,
building the detector from the copy compiled into dlib a third of a second, a tenth of a QCIF
call's encode.  The five dlib points are two corners of each eye and the base of
the nose (the point under the nose tip where the septum meets the lip); an eye centre is the
midpoint of its two corners.

Chosen over OpenCV's Haar cascades because its eyes were the more accurate on the shared clips
and their variants (``python tools/init_accuracy.py``; figures in docs/experiments.md).

The HOG detector alone misses small faces in dim, low-contrast light.  Where it finds fewer faces
than wanted, OpenCV's frontal-face Haar cascade (shipped in the opencv wheel) proposes more on
the histogram-equalised picture; each proposal's box is carried to where the HOG detector would
have put it, given to the same 5-point model, and kept only if the five points have a face's
layout (:func:`plausible_layout`).  The keyframe fit then checks it again by its snakes' energies
(:mod:`codec.analysis.face_init`).

Points are float64 (M, 2) arrays of (x, y) frame pixels, pixel centres at integer coordinates;
eyes are in the codec's order (the subject's right eye, on the image left, first).

References
----------
.. [1] N. Dalal and B. Triggs, "Histograms of oriented gradients for human detection", Proc.
   IEEE Conf. Computer Vision and Pattern Recognition (CVPR), 886-893, 2005.
.. [2] V. Kazemi and J. Sullivan, "One millisecond face alignment with an ensemble of regression
   trees", Proc. IEEE Conf. Computer Vision and Pattern Recognition (CVPR), 1867-1874, 2014.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from codec.errors import AnalysisError

__all__ = ["SAME_FACE_IODS", "DetectedFace", "find_faces", "landmarks_in_box", "nearest_face", "plausible_layout"]

#: The 5-point model file, shipped in the package beside this module.
PREDICTOR_PATH = Path(__file__).with_name("shape_predictor_5_face_landmarks.dat")
#: dlib's frontal face detector, serialised (module docstring).
DETECTOR_PATH = Path(__file__).with_name("frontal_face_detector.svm")
#: How many times the picture may be doubled for the detector, tried in turn until a face is
#: found.  The HOG window is 80 x 80 pixels and a face box about 2.6 iod wide, so unscaled the
#: smallest face found has an iod of about 31 px; doubled twice, about 8 px: the smallest face
#: the codec aims to fit.  Each doubling costs four times the time.
MAX_UPSAMPLING = 2
#: OpenCV's frontal-face cascade, the second detector.
CASCADE_FILE = "haarcascade_frontalface_default.xml"
#: A cascade box carried to the HOG detector's: the HOG box is this fraction of the cascade box's
#: width, its centre this many cascade widths lower: medians of 120 boxes of the shared clips
#: where both detectors found the face (no sideways offset: a face is left-right symmetric).
CASCADE_TO_HOG_WIDTH, CASCADE_TO_HOG_DROP = 0.84, 0.076
#: Smallest cascade box, pixels: a face of 8 px iod (the smallest the codec aims to fit, as
#: MAX_UPSAMPLING) has a HOG box of about 2.6 iod, so a cascade box of 2.6 x 8 / 0.84 = 25 px.
MIN_CASCADE_BOX = 24
#: A face's layout in its five points, iod units: the nose base lies below the eyes' midpoint by
#: 0.5-1.2 iod (about 0.8 on a frontal face; a tilt or turn shortens it) and the eye line is
#: within 45 degrees of level.
NOSE_DROP_RANGE = (0.5, 1.2)
#: A detected face is the same person as one seen before when its eyes' midpoint lies within this
#: many of its iod of the other's (faces side by side are 2 iod apart or more; a head moves well
#: under one iod between a track check, or a restart, and the frame before it).
SAME_FACE_IODS = 1.0
#: dlib's 5-point indices: the subject's left eye's two corners, the right eye's, the nose base.
_EYE_A, _EYE_B, _NOSE_BASE = (0, 1), (2, 3), 4


@dataclass(frozen=True)
class DetectedFace:
    """One face the detector found.

    Attributes
    ----------
    box : (x, y, w, h)
        The detector's face box, frame pixels.
    eyes : (2, 2) float64
        Eye centres, the subject's right eye first.
    nose_base : (2,) float64
        The base of the nose (below its tip).
    """

    box: tuple[float, float, float, float]
    eyes: np.ndarray
    nose_base: np.ndarray

    @property
    def iod(self) -> float:
        """Inter-ocular distance, pixels."""
        return float(np.hypot(*(self.eyes[1] - self.eyes[0])))


@cache
def _detector():
    import dlib

    if not DETECTOR_PATH.is_file():  # pragma: no cover - broken install
        raise AnalysisError(f"the face detector {DETECTOR_PATH} is missing; reinstall facecodec")
    return dlib.fhog_object_detector(str(DETECTOR_PATH))


@cache
def _predictor():
    import dlib

    if not PREDICTOR_PATH.is_file():  # pragma: no cover - broken install
        raise AnalysisError(f"the face landmark model {PREDICTOR_PATH} is missing; reinstall facecodec")
    return dlib.shape_predictor(str(PREDICTOR_PATH))


@cache
def _cascade():
    import cv2

    return cv2.CascadeClassifier(cv2.data.haarcascades + CASCADE_FILE)


def nearest_face(faces: list[DetectedFace], point: np.ndarray) -> DetectedFace | None:
    """The face whose eyes' midpoint lies nearest ``point`` (frame pixels), if within
    :data:`SAME_FACE_IODS` of its iod; None otherwise, or for no faces."""
    if not faces:
        return None
    distance = [float(np.linalg.norm(f.eyes.mean(0) - point)) / max(f.iod, 1e-6) for f in faces]
    best = int(np.argmin(distance))
    return faces[best] if distance[best] <= SAME_FACE_IODS else None


def plausible_layout(face: DetectedFace) -> bool:
    """Whether the five points have a face's layout: the eye line within 45 degrees of level and
    the nose base below the eyes' midpoint by :data:`NOSE_DROP_RANGE` iod."""
    across = face.eyes[1] - face.eyes[0]
    iod = float(np.hypot(*across))
    if iod <= 0 or abs(across[1]) > abs(across[0]):
        return False
    down = np.array([-across[1], across[0]]) / iod  # perpendicular to the eye line, into the face
    drop = float(np.dot(face.nose_base - face.eyes.mean(0), down)) / iod
    return NOSE_DROP_RANGE[0] <= drop <= NOSE_DROP_RANGE[1]


def _cascade_rects(y: np.ndarray, found: list):
    """dlib rectangles of the cascade's faces, placed as the HOG detector places its boxes, that
    are not faces ``found`` already holds (their centres within half a box of each other)."""
    import cv2
    import dlib

    rects = []
    for x, top, w, h in _cascade().detectMultiScale(cv2.equalizeHist(y), 1.1, 3, minSize=(MIN_CASCADE_BOX,) * 2):
        cx, cy, side = x + w / 2, top + h / 2 + CASCADE_TO_HOG_DROP * w, CASCADE_TO_HOG_WIDTH * w
        if any(abs(cx - r.center().x) < r.width() / 2 and abs(cy - r.center().y) < r.height() / 2 for r in found):
            continue
        rects.append(dlib.rectangle(int(round(cx - side / 2)), int(round(cy - side / 2)),
                                    int(round(cx + side / 2)), int(round(cy + side / 2))))
    return rects


def landmarks_in_box(y: np.ndarray, box: tuple[int, int, int, int]) -> DetectedFace:
    """The 5-point model's eyes and nose base for a face in the box (x0, y0, x1, y1), whole
    pixels of the luma plane ``y`` (the predictor alone, without the detector: the box is placed
    as the detector would have placed it)."""
    import dlib

    return _landmarks(np.ascontiguousarray(y), dlib.rectangle(*(int(v) for v in box)))


def _landmarks(y: np.ndarray, rect) -> DetectedFace:
    shape = _predictor()(y, rect)
    p = np.array([[shape.part(i).x, shape.part(i).y] for i in range(5)], dtype=np.float64)
    a, b = p[list(_EYE_A)].mean(0), p[list(_EYE_B)].mean(0)
    eyes = np.array([b, a]) if b[0] <= a[0] else np.array([a, b])
    box = (float(rect.left()), float(rect.top()), float(rect.width()), float(rect.height()))
    return DetectedFace(box, eyes, p[_NOSE_BASE].copy())


def find_faces(y: np.ndarray, wanted: int = 1) -> list[DetectedFace]:
    """Frontal faces in the luma plane ``y``, largest (by box area) first; [] for none.

    The HOG detector's faces come first, then, if it found fewer than ``wanted``, the cascade's
    that have a face's layout (module docstring).  The picture is doubled for the HOG detector
    (up to :data:`MAX_UPSAMPLING` times) only while fewer than ``wanted`` faces are found: a
    doubled picture's search covers every size the smaller one did, and smaller faces too, so a
    frame with one large face costs one unscaled pass, and asking for the second face looks for
    smaller ones.
    """
    y = np.ascontiguousarray(y)
    if y.ndim != 2 or y.dtype != np.uint8:
        raise AnalysisError(f"expected a uint8 luma plane, got {y.dtype} {y.shape}")
    rects = []
    for upsampling in range(MAX_UPSAMPLING + 1):
        rects = list(_detector()(y, upsampling))
        if len(rects) >= wanted:
            break
    rects.sort(key=lambda r: r.area(), reverse=True)
    faces = [_landmarks(y, r) for r in rects]
    if len(faces) < wanted:  # the cascade's proposals, checked by the 5-point model
        extra = [_landmarks(y, r) for r in sorted(_cascade_rects(y, rects), key=lambda r: r.area(), reverse=True)]
        faces += [f for f in extra if plausible_layout(f)]
    return faces
