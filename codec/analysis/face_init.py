"""Automatic initialisation on a keyframe: face, eyes, nose tip and mouth corners.

The thesis placed its first snakes by hand (§2.7).  Here the first frame is analysed
automatically:

1. **Face**: OpenCV's Haar cascade ``haarcascade_frontalface_default`` (``alt2`` as a fallback)
   on the luma plane, upsampled to about :data:`DETECTION_WIDTH` pixels wide (4x QCIF, 2x CIF),
   histogram-equalised.  The largest detection wins.  None: :class:`AnalysisError`.
2. **Eyes**: ``haarcascade_eye`` inside the upper half of the face box; a detection is accepted
   only near where a face box puts an eye, otherwise the box's prior is used.  Each eye is then
   refined to the centre of its dark region (lashes, iris, lid shadow) in a roll- and
   scale-normalised ("canonical") face image.
3. **Nose tip and mouth corners**, in the canonical image (eyes horizontal, 64 px apart): the
   mouth is the darkest horizontal valley (the slit between the lips) below the nose, its
   corners the ends of that valley; the nose tip is found from the two nostrils (the darkest
   blobs between eyes and mouth), slightly above their midpoint.

Every step falls back on face proportions where the image gives no clear answer, so the
result is always five points in a plausible arrangement once a face box is found.  The eye
centre is the average of the cascade's box centre and the dark region's centre, moved down by
0.02 of the eye distance (the darkest part, the upper lashes, lies above the centre of the lid
contour that the reference eye centre is the mean of; the offset had the same sign on all three
shared clips).  The constants were tuned on frames 0, 10, 30, 70, 90 of the shared clips;
``tools/face_init_stats.py`` measures the face-box proportions they rest on.

Sizes on the face are fractions of the face box (the detector's (x, y, w, h)) or canonical
pixels, 1/64 of the inter-ocular distance (iod; :data:`CANON_IOD`).

:func:`eye_centres` and :func:`mouth_corners` re-run the eye and mouth steps near given points;
the tracker uses them every frame against drift.

Points are float64 (M, 2) arrays of (x, y) frame pixels, pixel centres at integer coordinates,
in the order of :data:`codec.face.model.FEATURE_GROUPS`: right-eye centre, left-eye centre, nose
tip, right mouth corner, left mouth corner (the subject's right is the image left).

A user's init file (:mod:`codec.analysis.init_file`) replaces this detection on the first
keyframe.

References
----------
.. [1] P. Viola and M. Jones, "Rapid object detection using a boosted cascade of simple
   features", Proc. IEEE Conf. Computer Vision and Pattern Recognition (CVPR), I-511-518, 2001.
.. [2] R. Lienhart and J. Maydt, "An extended set of Haar-like features for rapid object
   detection", Proc. IEEE Int. Conf. Image Processing (ICIP), I-900-903, 2002.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import cv2
import numpy as np

from codec.errors import AnalysisError

__all__ = ["Canonical", "FaceDetection", "detect_face", "eye_centres", "initial_points", "mouth_corners"]

#: Tuned on frames 0, 10, 30, 70, 90 of the shared clips (fractions of the canonical image).
MOUTH_LEVEL = 0.45          # mouth line: darker than this between its darkest value and skin
EYE_DARK_FRACTION = 0.08    # eye: the darkest fraction of its window
NOSE_ABOVE_NOSTRILS = 3.0   # nose tip above the nostrils' midpoint, canonical px (iod = 64)
EYE_DROP = 0.02            # eye centre: moved this much of the iod down, towards the lid contour's centre
EYE_CASCADE_WEIGHT = 0.5    # eye centre: this much of the cascade box centre, the rest dark-region centre

# Canonical face image: eyes at (-32, 0) and (+32, 0), x right, y down (pixels of that image).
CANON_IOD = 64.0
CANON_X = (-96, 96)
CANON_Y = (-64, 128)

# Face detection.  "Measured": with tools/face_init_stats.py (every tenth frame of the three
# shared clips, the reference landmarks against the detected boxes).
#: Width (pixels) the frame is upsampled to, by a whole factor, for the face cascades (4x QCIF,
#: 2x CIF).  Measured: on suzie the cascades find a face in 8 of the 12 frames at the clip's own
#: 176 px, in 9 at 352 and at 704 px; on foreman and akiyo in every frame at all three.
DETECTION_WIDTH = 704
#: The face cascades, tried in turn, and their minNeighbors (OpenCV's default is 3; tuned).
FACE_CASCADES = (("haarcascade_frontalface_default.xml", 5), ("haarcascade_frontalface_alt2.xml", 3))
#: detectMultiScale's scale step for faces (OpenCV's default).
FACE_SCALE_STEP = 1.1
#: Smallest face searched for, pixels of the upsampled frame: the default cascade's 24 x 24
#: training window ...
FACE_MIN_WINDOW = 24
#: ... or the frame's shorter side over this (whole pixels), whichever is larger: a videophone
#: subject's face is larger than a sixth of the frame.
FACE_MIN_DIVISOR = 6
#: Eye centres a frontal-face box implies, fractions of its width (right eye, left eye) and
#: height.  Measured: the reference eye centres lie at median x = 0.31 and 0.66 and y = 0.41 and
#: 0.38 of the boxes; 0.69 mirrors 0.31 about the box's centre line.
BOX_EYE_X = (0.31, 0.69)
BOX_EYE_Y = 0.40
#: The eye search band, fractions of the face box height: from above the brows to the bottom of
#: the largest eye box (EYE_SIZE; the box is square) centred on the eyes' row (BOX_EYE_Y), above
#: the nostrils and the mouth.
EYE_BAND = (0.1, 0.62)
#: Face box width (pixels) the eye search band is upsampled to at least, so that the smallest eye
#: searched for (EYE_SIZE[0] of it, 29 px) is larger than the eye cascade's 20 x 20 window.
EYE_SEARCH_WIDTH = 240.0
#: Smallest and largest eye box searched for, fractions of the face box width.  Measured: the
#: reference iod is 0.35 of the box width (median), so these are 0.34 and 1.1 iod.
EYE_SIZE = (0.12, 0.4)
#: An eye detection counts only this near its face-box prior, fraction of the box width (0.4 iod,
#: short of halfway to the other eye, so neither eye's detection can be taken for the other).
EYE_ACCEPT = 0.14
#: detectMultiScale's scale step and minNeighbors for eyes: finer steps than for faces (an eye
#: is a small target), OpenCV's default neighbours.
EYE_SCALE_STEP = 1.05
EYE_NEIGHBOURS = 3
#: The eye distance the found eyes must have, fractions of the face box width (measured:
#: 0.33-0.58); outside it the eyes are placed from the box prior.
EYE_DISTANCE_RANGE = (0.2, 0.7)


@cache
def _cascade(name: str) -> cv2.CascadeClassifier:
    path = cv2.data.haarcascades + name
    c = cv2.CascadeClassifier(path)
    if c.empty():  # pragma: no cover - broken OpenCV install
        raise AnalysisError(f"OpenCV Haar cascade {name} could not be loaded from {path}")
    return c


@dataclass(frozen=True)
class FaceDetection:
    """Result of :func:`initial_points`.

    Attributes
    ----------
    points5 : (5, 2) float64
        The five feature points (frame pixels).
    face_box : (x, y, w, h)
        The face detector's box, frame pixels (the points' bounding box grown when the points
        were given by hand).
    eye_found : (2,) bool
        Whether the eye cascade confirmed each eye (else the face box prior was refined).
    """

    points5: np.ndarray
    face_box: tuple[float, float, float, float]
    eye_found: tuple[bool, bool]


def detect_face(y: np.ndarray, detection_width: int = DETECTION_WIDTH) -> tuple[float, float, float, float] | None:
    """Largest frontal face (x, y, w, h) in frame pixels, or None.

    The frame is upsampled by the whole factor (at least 1) that brings its width nearest to
    ``detection_width`` (tools/face_init_stats.py compares widths).
    """
    y = _check_plane(y)
    up = max(1, int(round(detection_width / max(y.shape[1], 1))))
    big = cv2.resize(y, None, fx=up, fy=up, interpolation=cv2.INTER_CUBIC) if up > 1 else y
    big = cv2.equalizeHist(big)
    min_side = max(FACE_MIN_WINDOW, min(big.shape) // FACE_MIN_DIVISOR)
    for name, neighbours in FACE_CASCADES:
        faces = _cascade(name).detectMultiScale(big, FACE_SCALE_STEP, neighbours, minSize=(min_side, min_side))
        if len(faces):
            x, yy, w, h = max(faces, key=lambda f: f[2] * f[3])
            return (x / up, yy / up, w / up, h / up)
    return None


def _check_plane(y) -> np.ndarray:
    y = np.asarray(y)
    if y.ndim != 2 or y.dtype != np.uint8 or min(y.shape) < 16:
        raise AnalysisError(f"expected a uint8 luma plane of at least 16x16, got {y.dtype} {y.shape}")
    return y


def _eyes_from_box(box) -> np.ndarray:
    """Eye centres (2, 2) a frontal-face box (x, y, w, h) implies (:data:`BOX_EYE_X`, :data:`BOX_EYE_Y`)."""
    x, y, w, h = box
    return np.array([[x + BOX_EYE_X[0] * w, y + BOX_EYE_Y * h], [x + BOX_EYE_X[1] * w, y + BOX_EYE_Y * h]])


def _cascade_eyes(y: np.ndarray, box) -> tuple[np.ndarray, list[bool]]:
    """Eye centres from the eye cascade, each kept only if near its face-box prior."""
    prior = _eyes_from_box(box)
    x, yy, w, h = box
    up = max(1.0, EYE_SEARCH_WIDTH / w)
    x0, y0 = int(max(0, x)), int(max(0, yy + EYE_BAND[0] * h))
    x1, y1 = int(min(y.shape[1], x + w)), int(min(y.shape[0], yy + EYE_BAND[1] * h))
    roi = cv2.resize(y[y0:y1, x0:x1], None, fx=up, fy=up, interpolation=cv2.INTER_CUBIC)
    roi = cv2.equalizeHist(roi)
    size = int(EYE_SIZE[0] * w * up)
    found = _cascade("haarcascade_eye.xml").detectMultiScale(roi, EYE_SCALE_STEP, EYE_NEIGHBOURS,
                                                             minSize=(size, size),
                                                             maxSize=(int(EYE_SIZE[1] * w * up),) * 2)
    eyes, ok = prior.copy(), [False, False]
    best = [np.inf, np.inf]
    for ex, ey, ew, eh in found:
        c = np.array([x0 + (ex + ew / 2) / up - 0.5 * (1 - 1 / up), y0 + (ey + eh / 2) / up - 0.5 * (1 - 1 / up)])
        for i in range(2):
            d = np.linalg.norm(c - prior[i])
            if d < EYE_ACCEPT * w and d < best[i]:
                best[i], eyes[i], ok[i] = d, c, True
    return eyes, ok


@dataclass(frozen=True)
class Canonical:
    """A face image normalised for roll and scale: eyes at (-32, 0), (32, 0).

    ``image`` is float32, covering canonical x in [x0, x1), y in [y0, y1) of ``region``
    (default CANON_X, CANON_Y; pixel (0, 0) at (x0, y0)).  ``to_frame`` maps canonical points
    back to frame pixels.
    """

    image: np.ndarray
    matrix: np.ndarray      # 2x3: frame -> canvas pixels
    inverse: np.ndarray     # 2x3: canvas pixels -> frame
    origin: tuple[int, int] = (CANON_X[0], CANON_Y[0])

    @classmethod
    def from_eyes(cls, y: np.ndarray, eyes: np.ndarray, region=None) -> "Canonical":
        x0, x1, y0, y1 = region if region is not None else (*CANON_X, *CANON_Y)
        e0, e1 = np.asarray(eyes, dtype=np.float64)
        d = e1 - e0
        s = CANON_IOD / max(np.hypot(*d), 1e-6)
        a = -np.arctan2(d[1], d[0])
        c, sn = s * np.cos(a), s * np.sin(a)
        mid = (e0 + e1) / 2
        lin = np.array([[c, -sn], [sn, c]])
        t = -lin @ mid - np.array([x0, y0])
        m = np.hstack([lin, t[:, None]])
        img = cv2.warpAffine(y.astype(np.float32), m, (int(x1 - x0), int(y1 - y0)), flags=cv2.INTER_CUBIC,
                             borderMode=cv2.BORDER_REPLICATE)
        return cls(img, m, cv2.invertAffineTransform(m), (int(x0), int(y0)))

    def to_frame(self, pts) -> np.ndarray:
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 2) - self.origin
        return p @ self.inverse[:, :2].T + self.inverse[:, 2]

    def crop(self, x0, x1, y0, y1) -> tuple[np.ndarray, tuple[int, int]]:
        """Canvas window for canonical x in [x0, x1), y in [y0, y1) and its canonical origin."""
        cx0, cy0 = int(x0 - self.origin[0]), int(y0 - self.origin[1])
        if cx0 < 0 or cy0 < 0:
            raise ValueError("crop outside the canonical region")
        return self.image[cy0:cy0 + int(y1 - y0), cx0:cx0 + int(x1 - x0)], (int(x0), int(y0))


# Canonical regions and windows below are in canonical pixels (1/64 iod), tuned with the
# constants above.
#: Canonical regions the per-frame refinements need (eyes; mouth), x0, x1, y0, y1.
EYE_REGION = (-52, 52, -12, 12)
MOUTH_REGION = (-56, 56, 44, 100)
#: The slit between the lips is the darkest row within this half-width of the face's midline
#: (0.25 iod: the mouth's middle, clear of its corners).
MOUTH_MIDDLE = 16


def _dark_centroid(win: np.ndarray, frac: float | None = None) -> tuple[np.ndarray, float] | None:
    """Darkness-weighted centroid (x, y) of the darkest ``frac`` of a window and its contrast."""
    w = cv2.GaussianBlur(win, (0, 0), 2.0)
    thr = np.quantile(w, EYE_DARK_FRACTION if frac is None else frac)
    wt = np.clip(thr - w, 0, None)
    if wt.sum() <= 0:
        return None
    # keep the connected dark component holding the minimum (not eyebrow or hair)
    mask = (wt > 0).astype(np.uint8)
    n, lab = cv2.connectedComponents(mask)
    if n > 2:
        j, i = np.unravel_index(np.argmin(w), w.shape)
        wt = np.where(lab == lab[j, i], wt, 0)
    ys, xs = np.mgrid[:w.shape[0], :w.shape[1]]
    s = wt.sum()
    return np.array([(wt * xs).sum() / s, (wt * ys).sum() / s]), float(np.median(w) - w.min())


def _refine_eyes(y: np.ndarray, eyes: np.ndarray, rounds: int = 2) -> np.ndarray:
    eyes = eyes.copy()
    for _ in range(rounds):
        can = Canonical.from_eyes(y, eyes, EYE_REGION)
        new = []
        for cx in (-32, 32):
            win, (ox, oy) = can.crop(cx - 20, cx + 20, -12, 12)
            r = _dark_centroid(win)
            new.append((cx, 0) if r is None else (ox + r[0][0], oy + r[0][1]))
        new = np.array(new, dtype=np.float64)
        # the refinement may not move an eye further than a quarter of the eye distance
        shift = np.clip(new - [[-32, 0], [32, 0]], -16, 16)
        eyes = can.to_frame(np.array([[-32, 0], [32, 0]]) + shift)
    return eyes


def _find_mouth(can: Canonical) -> tuple[np.ndarray, float]:
    """Mouth corners (2, 2) in canonical coordinates and the mouth line's y."""
    win, (ox, oy) = can.crop(*MOUTH_REGION)
    sm = cv2.GaussianBlur(win, (0, 0), 1.5)
    midline = -MOUTH_REGION[0]                  # column of canonical x = 0, between the eyes
    # the slit between the lips: darkest row of the mouth's middle
    centre = sm[:, midline - MOUTH_MIDDLE:midline + MOUTH_MIDDLE]
    rows = centre.mean(axis=1)
    r = int(np.argmin(rows))
    lo, hi = max(0, r - 4), min(sm.shape[0], r + 5)
    # per column, the darkest value near the mouth line (the line may bend at the corners)
    band = sm[lo:hi]
    col_min = band.min(axis=0)
    skin = np.quantile(sm, 0.6)
    dark = float(rows[r])
    level = dark + MOUTH_LEVEL * (skin - dark)
    inside = col_min < level
    left = midline
    while left > 1 and (inside[left - 1] or inside[left - 2]):
        left -= 1
    right = midline
    while right < len(inside) - 2 and (inside[right + 1] or inside[right + 2]):
        right += 1
    corners = []
    for c in (left, right):
        c0, c1 = max(0, c - 2), min(sm.shape[1], c + 3)
        rr = lo + np.argmin(band[:, c0:c1].min(axis=1))
        corners.append((ox + c, oy + rr))
    return np.array(corners, dtype=np.float64), oy + r


def _find_nose(can: Canonical, mouth_y: float) -> np.ndarray:
    """Nose tip in canonical coordinates, from the two nostrils above the mouth.

    Nostrils are compact dark spots: local darkness ``blur(8) - blur(1.5)`` peaks.  The pair
    (one either side of the eyes' midline, similar height, 12-40 px apart) with the largest
    summed darkness wins; the nose tip lies a little above their midpoint.
    """
    top, bot = 22, int(max(34, mouth_y - 6))
    win, (ox, oy) = can.crop(-32, 32, top, bot)
    fine = cv2.GaussianBlur(win, (0, 0), 1.5)
    dark = cv2.GaussianBlur(win, (0, 0), 8.0) - fine
    peaks = (dark == cv2.dilate(dark, np.ones((7, 7), np.uint8))) & (dark > 2.0)
    ys, xs = np.nonzero(peaks)
    cand = [(ox + x, oy + y, dark[y, x]) for y, x in zip(ys, xs)]
    best, score = None, -np.inf
    for xl, yl, dl in cand:
        for xr, yr, dr in cand:
            gap = xr - xl
            if not (12 <= gap <= 40 and abs(yl - yr) <= 8 and xl < 6 and xr > -6 and abs(xl + xr) < 24):
                continue
            sc = dl + dr - 0.2 * abs(yl - yr)
            if sc > score:
                best, score = ((xl + xr) / 2, (yl + yr) / 2), sc
    if best is None:
        return np.array([0.0, 0.62 * mouth_y])
    return np.array([best[0], best[1] - NOSE_ABOVE_NOSTRILS])


def eye_centres(y: np.ndarray, eyes: np.ndarray) -> np.ndarray | None:
    """Eye centres (2, 2), frame pixels, re-found near the given ones (or None)."""
    d = np.asarray(eyes[1], np.float64) - eyes[0]
    if not np.hypot(*d) > 4:
        return None
    return _refine_eyes(y, np.asarray(eyes, np.float64), rounds=1) + EYE_DROP * np.array([-d[1], d[0]])


def mouth_corners(y: np.ndarray, eyes: np.ndarray) -> np.ndarray | None:
    """Mouth corners (2, 2), frame pixels, found below the given eye centres (or None)."""
    if not np.hypot(*(eyes[1] - eyes[0])) > 4:
        return None
    can = Canonical.from_eyes(y, eyes, MOUTH_REGION)
    return can.to_frame(_find_mouth(can)[0])


def initial_points(y: np.ndarray) -> FaceDetection:
    """Find the face and its five feature points in a luma plane.

    Raises AnalysisError when no face is found.
    """
    y = _check_plane(y)
    box = detect_face(y)
    if box is None:
        raise AnalysisError("no face found")
    eyes, ok = _cascade_eyes(y, box)
    refined = _refine_eyes(y, eyes)
    # the cascade's box centre and the dark region's centre err in different ways: average
    eyes = np.where(np.array(ok)[:, None], EYE_CASCADE_WEIGHT * eyes + (1 - EYE_CASCADE_WEIGHT) * refined, refined)
    iod = np.hypot(*(eyes[1] - eyes[0]))
    if not (EYE_DISTANCE_RANGE[0] * box[2] < iod < EYE_DISTANCE_RANGE[1] * box[2]):
        eyes = _refine_eyes(y, _eyes_from_box(box))
    can = Canonical.from_eyes(y, eyes)
    mouth, mouth_y = _find_mouth(can)
    nose = _find_nose(can, mouth_y)
    pts = can.to_frame(np.vstack([[[-32, 0], [32, 0]], nose[None], mouth]))
    # the dark region's centre lies above the eyelid contour's (the upper lashes are darkest)
    d = eyes[1] - eyes[0]
    pts[:2] = eyes + EYE_DROP * np.array([-d[1], d[0]])
    return FaceDetection(points5=pts, face_box=tuple(float(v) for v in box), eye_found=(ok[0], ok[1]))

