"""The keyframe initialisation on faces it was not tuned on: the shared clips' variants
(smaller, mirrored, off-centre, brighter, darker; :mod:`codec.bench.variants`) and two faces side
by side (the largest by default, ``face=N`` for the N-th largest)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_variant

from codec.analysis.face_detector import find_faces
from codec.analysis.face_init import initial_points
from codec.bench.variants import VARIANTS, side_by_side
from codec.errors import AnalysisError


def nme(points5: np.ndarray, ref5: np.ndarray) -> np.ndarray:
    """Per-point error over the reference inter-ocular distance."""
    return np.linalg.norm(points5 - ref5, axis=1) / np.linalg.norm(ref5[0] - ref5[1])


def first_frame(clip: str, variant: str | None):
    frames, k5 = shared_variant(clip, variant, count=1)
    return frames[0], k5[0]


@pytest.mark.parametrize("variant", [None, *VARIANTS])
@pytest.mark.parametrize("clip", ["foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f"])
def test_initial_points_fit_the_variants(clip, variant):
    """Measured: mean NME 0.03-0.09 on these frames (the Haar cascades it replaced: up to 0.36); the
    1/3-scaled foreman (inter-ocular 8.8 px, under the detector's reach) is the one miss."""
    if clip == "foreman_qcif_100f" and variant in ("third", "dim_third"):
        pytest.skip("inter-ocular distance 8.8 px: the detectors find no face in frame 0 (see face_detector)")
    frame, ref = first_frame(clip, variant)
    err = nme(initial_points(frame.y).points5, ref)
    iod = np.linalg.norm(ref[0] - ref[1])
    assert err.mean() < 0.10
    # the eyes, which scale and place the whole model: within 0.1 iod, or a pixel on a small face
    assert err[:2].max() < max(0.10, 1.2 / iod)


@pytest.mark.parametrize("variant", [None, "mirror", "half"])
def test_keyframe_eyes_behind_glasses(variant):
    """Bowing's glasses: the eye's dark region is looked for in a window the size of the iris
    and lid (KEYFRAME_EYE_WINDOW), which keeps the rims out.  Measured on every 10th face frame
    from 60 to 190: mean eye error 0.043-0.046 iod (with the tracker's wider window 0.062-0.075,
    which the rims drew up to 0.13 away)."""
    frames, k5 = shared_variant("bowing_cif_300f", variant)
    errs = []
    for i in range(60, 200, 10):
        if not np.isfinite(k5[i]).all():
            continue
        try:
            errs.append(nme(initial_points(frames[i].y).points5, k5[i])[:2].mean())
        except AnalysisError:
            continue
    assert len(errs) >= 10
    assert np.mean(errs) < 0.055


def test_mirrored_face_keeps_the_subjects_right_eye_first():
    frame, ref = first_frame("suzie_qcif_120f", "mirror")
    pts = initial_points(frame.y).points5
    assert pts[0, 0] < pts[1, 0] and pts[3, 0] < pts[4, 0]
    assert nme(pts, ref)[:2].max() < 0.08


def two_faces():
    """Suzie (inter-ocular 30 px) on the left, akiyo at half size (17 px) on the right."""
    suzie, ref_s = first_frame("suzie_qcif_120f", None)
    akiyo, ref_a = first_frame("akiyo_cif_60f", "half")
    assert suzie.y.shape == akiyo.y.shape
    both = side_by_side([suzie], [akiyo])[0]
    return both, ref_s, ref_a + [suzie.y.shape[1], 0]


def test_two_faces_the_largest_by_default_the_next_on_request():
    frame, ref_large, ref_small = two_faces()
    faces = find_faces(frame.y, wanted=2)
    assert len(faces) == 2 and faces[0].iod > faces[1].iod
    assert nme(initial_points(frame.y).points5, ref_large).mean() < 0.10
    assert nme(initial_points(frame.y, 1).points5, ref_small).mean() < 0.10
    with pytest.raises(AnalysisError, match="only 2 found"):
        initial_points(frame.y, 2)


def test_empty_picture_has_no_face():
    assert find_faces(np.full((144, 176), 128, np.uint8)) == []
    with pytest.raises(AnalysisError, match="no face"):
        initial_points(np.full((144, 176), 128, np.uint8))
