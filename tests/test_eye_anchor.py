"""The eye anchor (codec.analysis.eye_anchor): dlib's 5-point model re-run on the tracked face puts
the eye centres near the reference whatever the given eyes' error and the face's roll, and the
tracker that averages them in holds the eyes of a face it was not tuned on (bowing, glasses)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from conftest import shared_variant

from codec.analysis.eye_anchor import predicted_eyes
from codec.analysis.face_tracker import FaceTracker
from codec.errors import AnalysisError


def _rolled(y: np.ndarray, ref5: np.ndarray, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """The picture turned by ``angle`` rad about the eyes' midpoint, and the points with it."""
    centre = ref5[:2].mean(0)
    m = cv2.getRotationMatrix2D((float(centre[0]), float(centre[1])), float(np.degrees(angle)), 1.0)
    turned = cv2.warpAffine(y, m, y.shape[::-1], flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
    return turned, ref5 @ m[:, :2].T + m[:, 2]


@pytest.mark.parametrize("variant", [None, "half"])
@pytest.mark.parametrize("clip", ["foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f"])
def test_the_anchor_finds_the_eyes_from_displaced_eyes_on_rolled_faces(clip, variant):
    """Given eyes 0.1 iod off, on the first frame rolled by 0 and +-0.4 rad: the predicted eye
    centres lie within 0.07 iod of the reference (measured: 0.054 at worst)."""
    frames, k5 = shared_variant(clip, variant, count=1)
    for angle in (0.0, 0.4, -0.4):
        y, ref = _rolled(frames[0].y, k5[0], angle)
        iod = np.linalg.norm(ref[1] - ref[0])
        for offset in ([0.0, 0.0], [0.1, 0.0], [0.0, 0.1], [-0.07, -0.07]):
            eyes = predicted_eyes(y, ref[:2] + np.asarray(offset) * iod)
            assert np.linalg.norm(eyes - ref[:2], axis=1).max() < 0.07 * iod, (angle, offset)


@pytest.mark.parametrize("variant", [None, "mirror"])
def test_the_eyes_of_a_face_behind_glasses_hold_after_it_walks_back_in(variant):
    """bowing, frames 150-200: the man comes back into the picture (face found at 159) and is
    tracked as the encoder does (restart when lost).  Measured, mean error of the eyes behind his
    glasses (iod) and five-point NME: as is, 0.136 / 0.117 and 0.098 without the anchor (its
    weight 0), 0.078 / 0.114 and 0.078 with it; mirrored, 0.156 / 0.165 and 0.108 without,
    0.061 / 0.086 and 0.073 with it."""
    frames, k5 = shared_variant("bowing_cif_300f", variant)
    tracker, started, errs = FaceTracker(), False, []
    for i in range(150, 200):
        if not started:
            try:
                tracker.start(frames[i])
                started = True
            except AnalysisError:
                continue
        a = tracker.track(frames[i])
        if a.lost:
            try:
                tracker.restart(frames[i])
                a = tracker.track(frames[i])
            except AnalysisError:
                continue
        if a.lost or not np.isfinite(k5[i]).all():
            continue
        errs.append(np.linalg.norm(a.points5 - k5[i], axis=1) / np.linalg.norm(k5[i, 1] - k5[i, 0]))
    errs = np.array(errs)
    assert len(errs) >= 35
    assert errs[:, :2].mean(0).max() < 0.12
    assert errs.mean() < 0.09
