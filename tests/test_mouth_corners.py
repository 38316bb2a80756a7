"""The mouth step of the initialisation (:mod:`codec.analysis.face_init`): the slit between the
lips followed out to its ends, on a drawn smile, a drawn turned mouth and the shared clips; and
its re-detection near tracked corners (:func:`~codec.analysis.face_init.mouth_corners`)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from conftest import shared_variant

from codec.analysis.face_detector import DetectedFace
from codec.analysis.face_init import MOUTH_SHIFT_PER_BASE, five_points, initial_points, mouth_corners
from codec.errors import AnalysisError

#: Eye centres of the drawn faces: 64 px apart, so frame pixels are canonical pixels (1/64 iod).
EYES = np.array([[68.0, 60.0], [132.0, 60.0]])
#: A tracked estimate of the drawn corners: each 4 px in and 5 px down (0.1 iod off).
TRACKING_ERROR = np.array([[4.0, 5.0], [-4.0, 5.0]])


def drawn_mouth(curve: np.ndarray) -> np.ndarray:
    """Skin (170) with dark eyes and a dark slit (60) along ``curve`` (M, 2), 1 px wide."""
    y = np.full((200, 200), 170, np.uint8)
    for e in EYES:
        cv2.circle(y, (int(e[0]), int(e[1])), 5, 40, -1)
    cv2.polylines(y, [np.round(curve).astype(np.int32)], False, 60, 2)
    return y


def test_the_slit_of_a_smile_is_followed_up_to_its_corners():
    """A smile whose corners rise 12 px (0.19 iod) over the last 30: a band of rows around the
    middle's row, as the step used before, ends where the curve leaves the band, 0.2 iod short."""
    x = np.arange(70, 131, dtype=np.float64)
    curve = np.stack([x, 124 - 12 * ((x - 100) / 30) ** 2], axis=1)
    found = mouth_corners(drawn_mouth(curve), EYES, curve[[0, -1]] + TRACKING_ERROR)
    assert np.abs(found - curve[[0, -1]]).max() <= 2.5


def test_a_slanted_mouth_is_followed_along_its_slant():
    """A mouth slanted by 25 degrees against the eyes (a head rolled at the mouth more than at
    the eyes, as on suzie's turns): both ends within 2.5 px."""
    x = np.arange(72, 129, dtype=np.float64)
    curve = np.stack([x, 124 + np.tan(np.radians(25)) * (x - 100)], axis=1)
    found = mouth_corners(drawn_mouth(curve), EYES, curve[[0, -1]] + TRACKING_ERROR)
    assert np.abs(found - curve[[0, -1]]).max() <= 2.5


def test_the_mouth_shift_is_the_ratio_of_the_face_models_depths():
    """MOUTH_SHIFT_PER_BASE is the slit's depth in front of the eyes over the nose base's, in
    the shipped face model (MediaPipe vertices 13, 14 and 2)."""
    from codec.face.model import default_model

    model = default_model()
    index = list(model.mediapipe_index)
    z = {j: model.vertices[index.index(j)][2] for j in (2, 13, 14)}
    eyes_z = np.mean([model.vertices[model.groups[g]][:, 2].mean() for g in ("right_eye", "left_eye")])
    ratio = (eyes_z - (z[13] + z[14]) / 2) / (eyes_z - z[2])
    assert ratio == pytest.approx(MOUTH_SHIFT_PER_BASE, abs=0.01)


@pytest.mark.parametrize("variant", [None, "half", "mirror"])
def test_suzie_turned_mouth_corners(variant):
    """Suzie's frame 100 (head turned, mouth off the eyes' middle): before the slit was followed,
    one corner was put near the mouth's middle, 0.21-0.30 iod off (as is, at 1/2, mirrored);
    measured now 0.07-0.16."""
    frames, k5 = shared_variant("suzie_qcif_120f", variant, count=101)
    ref = k5[100]
    points = initial_points(frames[100].y).points5
    err = np.linalg.norm(points[3:] - ref[3:], axis=1) / np.linalg.norm(ref[1] - ref[0])
    assert err.max() < 0.20


def test_a_nose_shadow_reaching_into_the_band_is_not_the_slit():
    """The keyframe's slit search, in its band 8-42 px below the nose base, with a shadow (80)
    reaching 3 px into the band's top, as the nose casts on a small, blurred face: the band's
    darkest rows are the shadow's edge, darker than the slit, but no valley; the slit is one, and
    its ends are found within 2.5 px."""
    x = np.arange(75, 126, dtype=np.float64)
    curve = np.stack([x, np.full_like(x, 124.0)], axis=1)
    y = drawn_mouth(curve)
    y[90:111, 60:140] = 80
    found = DetectedFace(box=(40.0, 20.0, 120.0, 150.0), eyes=EYES, nose_base=np.array([100.0, 100.0]))
    assert np.abs(five_points(y, found)[3:] - curve[[0, -1]]).max() <= 2.5


def test_small_face_mouth_corners_stay_off_the_nose_shadow():
    """Foreman at 1/3 (iod 8-10 px), every fifth frame with a face found (15 of 20): the nose's
    shadow reaches into the band searched for the slit, and its edge was taken for the slit on
    frame 1 (corners 0.47 iod off on average); measured now: worst frame 0.19, mean 0.10."""
    frames, k5 = shared_variant("foreman_qcif_100f", "third")
    errs = []
    for i in range(1, len(frames), 5):
        ref = k5[i]
        try:
            points = initial_points(frames[i].y).points5
        except AnalysisError:
            continue
        errs.append(np.linalg.norm(points[3:] - ref[3:], axis=1).mean() / np.linalg.norm(ref[1] - ref[0]))
    assert len(errs) >= 12 and max(errs) < 0.25 and np.mean(errs) < 0.11


def test_tracked_corners_are_re_found_on_the_slit_under_a_darker_nose_shadow():
    """A nose shadow (30) darker than the slit, 28 px (0.44 iod) above it, where the keyframes of
    bowing and of foreman at 1/2 and 1/3 found it: searched near the tracked corners, the
    slit's ends are found within 2.5 px, not the shadow's."""
    x = np.arange(75, 126, dtype=np.float64)
    curve = np.stack([x, np.full_like(x, 140.0)], axis=1)
    y = drawn_mouth(curve)
    y[111:114, 85:116] = 30
    found = mouth_corners(y, EYES, curve[[0, -1]] + TRACKING_ERROR)
    assert np.abs(found - curve[[0, -1]]).max() <= 2.5


def test_small_face_tracked_mouth_corners_do_not_drift():
    """Foreman at 1/2 (iod 12-15 px), tracked: its keyframe's corner re-detection found the
    nose's shadow, 0.4 iod above the corners, so later ones, which found the slit, never agreed
    and the corners drifted with the head's turn (mean error 0.080 iod, over frames 80-99
    0.115); searched near the tracked corners, measured 0.057 and 0.051."""
    from conftest import run_tracker

    frames, k5 = shared_variant("foreman_qcif_100f", "half")
    _, tracked, _ = run_tracker(frames)
    err = {i: np.linalg.norm(a.points5[3:] - k5[i, 3:], axis=1).mean() / np.linalg.norm(k5[i, 1] - k5[i, 0])
           for i, a in tracked if not a.lost}
    assert len(err) >= 95
    assert np.mean(list(err.values())) < 0.07
    assert np.mean([e for i, e in err.items() if i >= 80]) < 0.08
