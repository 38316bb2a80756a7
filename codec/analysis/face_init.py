"""Automatic initialisation on a keyframe: face, eyes, nose tip and mouth corners.

The thesis placed its first snakes by hand (§2.7).  Here the keyframe is analysed
automatically:

1. **Face, eyes and nose base**: dlib's HOG face detector and 5-point shape predictor
   (:mod:`codec.analysis.face_detector`).  The faces are ordered by size; the largest is used
   unless another is asked for.  None: :class:`AnalysisError`.
2. **Nose tip and mouth corners**, in the canonical image of the eyes (eyes horizontal, 64 px
   apart, so every size is a fraction of the face's own inter-ocular distance, iod): the nose
   tip a measured distance above the nose base; the mouth the darkest horizontal valley (the
   slit between the lips) in a band below the nose base, its corners the ends of that valley,
   followed column by column out from below the nose base (so a smiling, slanted or turned
   mouth is followed to its corners).  An open mouth, teeth showing beside the slit (bright,
   and no redder than the skin: the frame's Cr samples tell teeth from a lip's shine), is
   followed out along the lips' inner edges to where they meet (:func:`_follow_lips`).

Scale and position thus come from the detected features, not from the face box.  Sizes on the
face are canonical pixels, 1/64 iod (:data:`CANON_IOD`).

:func:`eye_centres` and :func:`mouth_corners` re-run the eye and mouth steps near given points;
the tracker uses them every frame against drift.  There an eye centre is the centre of the
eye's dark region (lashes, iris, lid shadow) moved down by :data:`EYE_DROP` of the iod (the
upper lashes lie above the centre of the lid contour), and the mouth corners are the ends of
the slit looked for near the tracked corners' line (:data:`TRACKED_SLIT_BAND`).

Points are float64 (M, 2) arrays of (x, y) frame pixels, pixel centres at integer coordinates,
in the order of :data:`codec.face.model.FEATURE_GROUPS`: right-eye centre, left-eye centre, nose
tip, right mouth corner, left mouth corner (the subject's right is the image left).

A user's init file (:mod:`codec.analysis.init_file`) replaces this detection on the first
keyframe.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from codec.analysis.face_detector import DetectedFace, find_faces, nearest_face
from codec.errors import AnalysisError, FewerFacesError

__all__ = ["Canonical", "FaceDetection", "cr_at_luma", "eye_centres", "five_points", "initial_points",
           "mouth_corners"]

#: Tuned on frames 0, 10, 30, 70, 90 of the shared clips (fractions of the canonical image).
MOUTH_LEVEL = 0.45          # mouth line: darker than this between its darkest value and skin
EYE_DARK_FRACTION = 0.08    # eye: the darkest fraction of its window
EYE_DROP = 0.02            # eye centre: moved this much of the iod down, towards the lid contour's centre
#: Keyframe eye centre: this much of the detector's, the rest the dark region's centre (half
#: each tracked best over the shared clips, tools/track_accuracy.py).
EYE_DETECTOR_WEIGHT = 0.5
#: ... where the two lie within this fraction of the iod of each other (else the detector's
#: alone): on the shared clips' first frames they differ by 0.00-0.12 iod.
EYE_AGREEMENT = 0.2

# Canonical face image: eyes at (-32, 0) and (+32, 0), x right, y down (pixels of that image).
CANON_IOD = 64.0
CANON_X = (-96, 96)
CANON_Y = (-64, 128)

# Nose and mouth from the detector's nose base, canonical pixels (1/64 iod), measured against
# the reference points on every fifth frame of the shared clips.
#: The nose tip lies this far above the nose base: the mean of the per-clip means, 0.13 iod.
NOSE_TIP_ABOVE_BASE = 8.5
#: The slit between the lips is searched this far below the nose base (the reference mouth line
#: lies 16-31 px below it); the band keeps a beard, the chin or the nostrils out.
MOUTH_BELOW_NOSE_BASE = (8, 42)
#: The slit is followed out from below the nose base, moved this share of the base's sideways
#: offset from the eyes' middle: a turned head moves a point sideways in proportion to its depth
#: in front of the eyes, 1.69 face-model units for the slit and 2.43 for the nose base
#: (codec/face/face_model.json); their ratio.
MOUTH_SHIFT_PER_BASE = 0.7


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
    faces : int
        How many faces the detector found in the frame.
    eyes_agree : bool
        Whether both eyes' two measures, the detector's and the dark region's, lie within
        :data:`EYE_AGREEMENT` of each other.  Where one does not, that eye is the detector's
        alone (see :func:`five_points`), and the fit is doubtful (a glasses' rim may draw the
        dark region).
    """

    points5: np.ndarray
    face_box: tuple[float, float, float, float]
    faces: int
    eyes_agree: bool = True


def _check_plane(y) -> np.ndarray:
    y = np.asarray(y)
    if y.ndim != 2 or y.dtype != np.uint8 or min(y.shape) < 16:
        raise AnalysisError(f"expected a uint8 luma plane of at least 16x16, got {y.dtype} {y.shape}")
    return y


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

    def to_canonical(self, pts) -> np.ndarray:
        """Frame pixels (M, 2) to canonical coordinates (the inverse of :meth:`to_frame`)."""
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        return p @ self.matrix[:, :2].T + self.matrix[:, 2] + self.origin

    def crop(self, x0, x1, y0, y1) -> tuple[np.ndarray, tuple[int, int]]:
        """Canvas window for canonical x in [x0, x1), y in [y0, y1) and its canonical origin."""
        cx0, cy0 = int(x0 - self.origin[0]), int(y0 - self.origin[1])
        if cx0 < 0 or cy0 < 0:
            raise ValueError("crop outside the canonical region")
        return self.image[cy0:cy0 + int(y1 - y0), cx0:cx0 + int(x1 - x0)], (int(x0), int(y0))


# Canonical regions and windows below are in canonical pixels (1/64 iod), tuned with the
# constants above.
#: On the keyframe an eye's dark region is looked for within this half-width and half-height
#: (canonical pixels, 0.16 x 0.09 iod) of the detector's eye: the iris (about 0.19 iod across)
#: and the lid over it, with room for the detector's error (within 0.07 iod on the shared
#: clips), so that a brow, the eye's corners or a glasses' rim (0.2-0.3 iod off) stay out.
KEYFRAME_EYE_WINDOW = (10, 6)
#: The window of the tracker's per-frame re-detection (:func:`eye_centres`), around the tracked
#: eye: wider, since the tracked eye may have drifted.
TRACKED_EYE_WINDOW = (20, 12)
#: ... and neither narrower than this many frame pixels each way: on a smaller face the window
#: would see the blur of a pixel or two, not an eye.
MIN_EYE_WINDOW_PX = 2.5
#: Canonical regions the per-frame refinements need (eyes; mouth), x0, x1, y0, y1.
EYE_REGION = (-52, 52, -12, 12)
MOUTH_REGION = (-56, 56, 44, 100)
#: The slit between the lips is the darkest row within this half-width of the face's midline
#: (0.25 iod: the mouth's middle, clear of its corners).
MOUTH_MIDDLE = 16
#: Following the slit out to a corner, its row may move this many canonical pixels a column (a
#: slope of 45 degrees: a smile's corners rise about that steeply) ...
SLIT_SLOPE = 1
#: ... and it ends after this many columns no darker than the mouth level (a corner's shadow
#: may break the line for a column or two, canonical pixels).
SLIT_GAP = 3
#: The slit is followed from the darkest row of the midline column within this many canonical
#: pixels of the middle's darkest row (and within the rows searched).
SLIT_START = 4
#: An open mouth (teeth showing) is told from a closed slit by a band of the middle's profile
#: brighter than the skin by this share of the skin's contrast with the slit (teeth are whiter
#: than skin; a closed mouth has lips, darker than skin, on both sides of its slit) ...
OPEN_BRIGHT = 0.4
#: ... at least this many canonical rows high (0.03 iod: a row or two of the frame on the smallest
#: faces the codec fits) ...
OPEN_ROWS = 2
#: ... within this many canonical rows (0.3 iod, the height of an open smile) of the slit.
OPEN_REACH = 19
#: Least range of Cr in the mouth's window for its colour to tell teeth from a lip's shine: a
#: grey picture (mono input, converted) has none, and there every mouth is taken for closed.
#: The shared clips' mouth windows span 13-44 levels.
MIN_CR_RANGE = 4
#: The lip's inner edge on the far side of the teeth is darker than the skin by this share of the
#: skin's contrast with the slit (a lip's shadow on the teeth; the slit itself, the darkest row,
#: may be either edge or the inside of the mouth).
LIP_EDGE = 0.15
#: Followed out to a corner, the lips' inner edges meet where they are this many canonical rows
#: apart (0.03 iod: a frame row on the smallest faces).
LIPS_MEET = 2
#: Re-detected near tracked mouth corners, the slit is looked for within this many canonical
#: pixels (0.2 iod) above and below their line, and followed out from their middle: that keeps
#: the nose shadow's edge (0.42-0.52 iod above the corners) out and holds a smile's slit (its
#: corners 0.1-0.15 iod above its middle).
TRACKED_SLIT_BAND = 13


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


def _refine_eyes(y: np.ndarray, eyes: np.ndarray, rounds: int = 2, window=TRACKED_EYE_WINDOW) -> np.ndarray:
    """Eye centres moved to the centres of their dark regions, each looked for within ``window``
    (half-width, half-height, canonical pixels) of the eye, widened to :data:`MIN_EYE_WINDOW_PX`
    frame pixels on a small face, within :data:`EYE_REGION`."""
    eyes = eyes.copy()
    floor = MIN_EYE_WINDOW_PX * CANON_IOD / max(float(np.hypot(*(eyes[1] - eyes[0]))), 1e-6)
    wx = min(max(window[0], floor), EYE_REGION[1] - 32)
    wy = min(max(window[1], floor), EYE_REGION[3])
    for _ in range(rounds):
        can = Canonical.from_eyes(y, eyes, EYE_REGION)
        new = []
        for cx in (-32, 32):
            win, (ox, oy) = can.crop(cx - wx, cx + wx, -wy, wy)
            r = _dark_centroid(win)
            new.append((cx, 0) if r is None else (ox + r[0][0], oy + r[0][1]))
        new = np.array(new, dtype=np.float64)
        # the refinement may not move an eye further than a quarter of the eye distance
        shift = np.clip(new - [[-32, 0], [32, 0]], -16, 16)
        eyes = can.to_frame(np.array([[-32, 0], [32, 0]]) + shift)
    return eyes


def _find_mouth(can: Canonical, slit_rows: tuple[float, float], middle: float,
                red: Canonical | None = None) -> np.ndarray:
    """Mouth corners (2, 2) in canonical coordinates: the ends of the slit between the lips,
    looked for in the rows ``slit_rows`` (canonical y from, to) and followed out from the
    column ``middle`` (canonical x); with ``red``, the same canonical image of the frame's Cr
    samples, an open mouth is told by its teeth (:func:`_opening_rows`) and followed along the
    lips' inner edges (:func:`_follow_lips`)."""
    win, (ox, oy) = can.crop(*MOUTH_REGION)
    sm = cv2.GaussianBlur(win, (0, 0), 1.5)
    # column of the mouth's middle, kept clear of the window's sides
    midline = int(np.clip(round(middle - MOUTH_REGION[0]), MOUTH_MIDDLE, sm.shape[1] - MOUTH_MIDDLE))
    # the slit between the lips: the darkest valley of the mouth's middle rows
    centre = sm[:, midline - MOUTH_MIDDLE:midline + MOUTH_MIDDLE]
    profile = centre.mean(axis=1)
    lo_row = int(np.clip(np.floor(slit_rows[0] - oy), 0, len(profile) - 1))
    hi_row = int(np.clip(np.ceil(slit_rows[1] - oy), lo_row + 1, len(profile)))
    rows = np.where((np.arange(len(profile)) >= lo_row) & (np.arange(len(profile)) < hi_row), profile, np.inf)
    # the slit is a valley of the profile, a row darker than its neighbours on both sides: the
    # band's darkest row may be the edge of the nose's shadow reaching into its top (a small,
    # blurred face)
    valley = np.zeros(len(profile), bool)
    valley[1:-1] = (profile[1:-1] <= profile[:-2]) & (profile[1:-1] <= profile[2:])
    if (valley & np.isfinite(rows)).any():
        rows = np.where(valley, rows, np.inf)
    r = int(np.argmin(rows))
    skin = np.quantile(sm, 0.6)
    dark = float(rows[r])
    level = dark + MOUTH_LEVEL * (skin - dark)
    # the slit's row in the midline column itself (the middle's mean row is that of a slanted line's middle)
    r0 = max(lo_row, r - SLIT_START)
    start = r0 + int(np.argmin(sm[r0:min(hi_row, r + SLIT_START + 1), midline]))
    opening = None
    cr = None if red is None else cv2.GaussianBlur(red.crop(*MOUTH_REGION)[0], (0, 0), 1.5)
    if cr is not None and np.ptp(cr) >= MIN_CR_RANGE:  # grey input has no colour to tell teeth by
        lip_red = cr[:, midline - MOUTH_MIDDLE:midline + MOUTH_MIDDLE].mean(axis=1) - float(np.median(cr))
        opening = _opening_rows(profile, r, skin, lip_red)
    if opening is not None:
        corners = [_follow_lips(sm, midline, *opening, step, level) for step in (-1, 1)]
    else:
        corners = [_follow_slit(sm, midline, start, step, level) for step in (-1, 1)]
    return np.array([(ox + c, oy + rr) for c, rr in corners], dtype=np.float64)


def _opening_rows(profile: np.ndarray, row: int, skin: float, redness: np.ndarray) -> tuple[int, int, float] | None:
    """The rows (top, bottom) of the lips' inner edges at the mouth's middle and the level an
    edge is darker than, if the mouth is open with teeth showing, else None.

    Beside the darkest ``row`` an open mouth shows teeth, a band of the middle's profile brighter
    than the skin by :data:`OPEN_BRIGHT` of its contrast with the slit and no redder than it
    (``redness``: the middle's Cr less the window's median; a lip's shine is as bright but red),
    and past them the other
    lip's inner edge, darker than the skin by :data:`LIP_EDGE` of that contrast, all within
    :data:`OPEN_REACH` of the row; a closed mouth has lips, darker than the skin, on both sides
    of its slit.
    """
    bright = skin + OPEN_BRIGHT * (skin - profile[row])
    edge = skin - LIP_EDGE * (skin - profile[row])
    for direction in (-1, 1):
        teeth = 0
        for k in range(row + direction, row + direction * (OPEN_REACH + 1), direction):
            if not 0 <= k < len(profile):
                break
            if profile[k] > bright and redness[k] <= 0:
                teeth += 1
            elif teeth >= OPEN_ROWS and profile[k] < edge:
                while 0 <= k + direction < len(profile) and profile[k + direction] < profile[k]:
                    k += direction  # to the bottom of the other lip's edge
                return min(row, k), max(row, k), edge
            elif teeth < OPEN_ROWS:
                teeth = 0
    return None


def _follow_lips(sm: np.ndarray, column: int, top: int, bottom: int, edge: float, step: int,
                 level: float) -> tuple[float, float]:
    """The corner of an open mouth, followed from the lips' inner edges at rows ``top`` and
    ``bottom`` of ``column``, one column at a time in the direction ``step``.

    Each edge is followed as the slit is (the darkest row within :data:`SLIT_SLOPE` of the last
    column's), the upper above the lower; where they come within :data:`LIPS_MEET` rows the lips
    meet, and from there the slit, darker than ``level``, is followed to its end
    (:func:`_follow_slit`).  Edges that stay apart end where both are no darker than ``edge`` for
    :data:`SLIT_GAP` columns.
    """
    end: tuple[float, float] = (column, (top + bottom) / 2)
    gap, c = 0, column
    while 0 <= c + step < sm.shape[1] and gap < SLIT_GAP:
        c += step
        lo = max(0, top - SLIT_SLOPE)
        top = lo + int(np.argmin(sm[lo:min(bottom, top + SLIT_SLOPE + 1), c]))
        hi = min(sm.shape[0], bottom + SLIT_SLOPE + 1)
        bottom = max(top, bottom - SLIT_SLOPE) + int(np.argmin(sm[max(top, bottom - SLIT_SLOPE):hi, c]))
        if bottom - top <= LIPS_MEET:
            return _follow_slit(sm, c, (top + bottom) // 2, step, level)
        if min(sm[top, c], sm[bottom, c]) < edge:
            end, gap = (c, (top + bottom) / 2), 0
        else:
            gap += 1
    return end


def _follow_slit(sm: np.ndarray, column: int, row: int, step: int, level: float) -> tuple[int, int]:
    """The end (column, row) of the slit between the lips, followed from (``column``, ``row``)
    one column at a time in the direction ``step``.

    In each column the slit is the darkest of the rows within :data:`SLIT_SLOPE` of the last
    column's, so the line may bend and slant as a smiling or turned mouth does; it ends where
    it is no darker than ``level`` for :data:`SLIT_GAP` columns running.
    """
    end = (column, row)
    gap = 0
    c = column
    while 0 <= c + step < sm.shape[1] and gap < SLIT_GAP:
        c += step
        lo, hi = max(0, row - SLIT_SLOPE), min(sm.shape[0], row + SLIT_SLOPE + 1)
        row = lo + int(np.argmin(sm[lo:hi, c]))
        if sm[row, c] < level:
            end, gap = (c, row), 0
        else:
            gap += 1
    return end


def eye_centres(y: np.ndarray, eyes: np.ndarray) -> np.ndarray | None:
    """Eye centres (2, 2), frame pixels, re-found near the given ones (or None)."""
    d = np.asarray(eyes[1], np.float64) - eyes[0]
    if not np.hypot(*d) > 4:
        return None
    return _refine_eyes(y, np.asarray(eyes, np.float64), rounds=1) + EYE_DROP * np.array([-d[1], d[0]])


def mouth_corners(y: np.ndarray, eyes: np.ndarray, near: np.ndarray, cr: np.ndarray | None = None) -> np.ndarray | None:
    """Mouth corners (2, 2), frame pixels, re-found below the given eye centres near the given
    corners ``near`` (or None): the slit is looked for within :data:`TRACKED_SLIT_BAND` of their
    line and followed out from their middle.  ``cr``: the frame's Cr samples at luma size
    (:func:`cr_at_luma`), which tell an open mouth's teeth from a lip's shine; without it every
    mouth is taken for closed."""
    if not np.hypot(*(eyes[1] - eyes[0])) > 4:
        return None
    can = Canonical.from_eyes(y, eyes, MOUTH_REGION)
    red = None if cr is None else Canonical.from_eyes(cr, eyes, MOUTH_REGION)
    middle = can.to_canonical(np.asarray(near, np.float64)).mean(0)
    band = (middle[1] - TRACKED_SLIT_BAND, middle[1] + TRACKED_SLIT_BAND)
    return can.to_frame(_find_mouth(can, band, middle[0], red))


def cr_at_luma(frame, shape: tuple[int, int]) -> np.ndarray | None:
    """The Cr (V) plane of ``frame`` resampled to the luma plane's ``shape`` (rows, columns), for
    :func:`mouth_corners` and :func:`initial_points`; None for a bare luma plane."""
    v = getattr(frame, "v", None)
    if v is None:
        return None
    return cv2.resize(np.asarray(v), (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)


def initial_points(y: np.ndarray, face: int = 0, cr: np.ndarray | None = None,
                   near: np.ndarray | None = None) -> FaceDetection:
    """Find a face and its five feature points in a luma plane.

    ``face`` picks the face: 0 the largest, 1 the next largest, and so on.  The eye centres come
    from the detector (:func:`codec.analysis.face_detector.find_faces`); the nose tip lies
    :data:`NOSE_TIP_ABOVE_BASE` above the detector's nose base, and the mouth corners are the
    ends of the slit between the lips, searched for in the band :data:`MOUTH_BELOW_NOSE_BASE`
    below it, all in the canonical image of the eyes, so every size is a fraction of the face's
    own iod.  ``cr`` as :func:`mouth_corners` takes it.  ``near``: the eyes' midpoint of a face
    tracked before, frame pixels; the face found there
    (:func:`~codec.analysis.face_detector.nearest_face`) is taken instead of the ``face``-th
    largest, so that among several people of about one size a restart keeps to the person it
    followed.

    Raises AnalysisError when no face (or fewer than ``face + 1`` faces) is found.
    """
    y = _check_plane(y)
    if face < 0:
        raise ValueError(f"face index {face} is negative")
    faces = find_faces(y, face + 1 if near is None else max(face + 1, 2))
    if not faces:
        raise AnalysisError("no face found")
    chosen = None if near is None else nearest_face(faces, near)
    if chosen is None:
        if len(faces) <= face:
            raise FewerFacesError(f"face {face} asked for, but only {len(faces)} found (0 is the largest)")
        chosen = faces[face]
    points, agree = _fit(y, chosen, cr)
    return FaceDetection(points5=points, face_box=chosen.box, faces=len(faces), eyes_agree=agree)


def five_points(y: np.ndarray, found: DetectedFace) -> np.ndarray:
    """The five feature points (5, 2) of a detected face (see :func:`initial_points`)."""
    return _fit(y, found)[0]


def _fit(y: np.ndarray, found: DetectedFace, cr: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
    """:func:`five_points`, and whether both eyes' measures agree (``FaceDetection.eyes_agree``)."""
    # the detector's corners are whole pixels and the dark region's centre leans to the lashes:
    # they err in different ways, so the eye centre is their mean, where they agree (a dark
    # glasses frame or brow can draw the dark region away)
    dark = _refine_eyes(y, found.eyes, window=KEYFRAME_EYE_WINDOW)
    agree = np.linalg.norm(dark - found.eyes, axis=1) <= EYE_AGREEMENT * found.iod
    eyes = np.where(agree[:, None], EYE_DETECTOR_WEIGHT * found.eyes + (1 - EYE_DETECTOR_WEIGHT) * dark, found.eyes)
    can = Canonical.from_eyes(y, eyes)
    base = can.to_canonical(found.nose_base)[0]
    red = None if cr is None else Canonical.from_eyes(cr, eyes)  # sampled as ``can`` is
    mouth = _find_mouth(can, (base[1] + MOUTH_BELOW_NOSE_BASE[0], base[1] + MOUTH_BELOW_NOSE_BASE[1]),
                        MOUTH_SHIFT_PER_BASE * base[0], red)
    nose = base - [0.0, NOSE_TIP_ABOVE_BASE]
    pts = can.to_frame(np.vstack([[[-32, 0], [32, 0]], nose[None], mouth]))
    pts[:2] = eyes
    return pts, bool(agree.all())
