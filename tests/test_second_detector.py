"""The second face detector (:mod:`codec.analysis.face_detector`): OpenCV's cascade proposes faces
the HOG detector misses, and the 5-point model's layout decides whether to keep them."""

from __future__ import annotations

import numpy as np
from conftest import shared_variant

import codec.analysis.face_detector as fd
from codec.analysis.face_detector import DetectedFace, find_faces, plausible_layout


def test_a_small_face_in_dim_light_that_hog_misses_is_found():
    frames, k5 = shared_variant("suzie_qcif_120f", "dim_third", 16)
    y = np.ascontiguousarray(frames[15].y)  # 58x48, a third of the contrast: iod about 11 px
    assert list(fd._detector()(y, fd.MAX_UPSAMPLING)) == []
    faces = find_faces(y)
    assert len(faces) == 1
    iod = np.linalg.norm(k5[15][0] - k5[15][1])
    assert np.linalg.norm(faces[0].eyes - k5[15][:2], axis=1).max() < 0.1 * iod


def test_a_face_hog_finds_is_not_proposed_again():
    frames, _ = shared_variant("suzie_qcif_120f", None, 1)
    faces = find_faces(frames[0].y, wanted=2)  # one face: the cascade runs, its box is the same face
    assert len(faces) == 1


def test_the_layout_check_keeps_faces_and_refuses_what_is_not_one():
    eyes = np.array([[40.0, 50.0], [60.0, 50.0]])
    assert plausible_layout(DetectedFace((30, 30, 40, 40), eyes, np.array([50.0, 66.0])))  # nose 0.8 iod down
    assert not plausible_layout(DetectedFace((30, 30, 40, 40), eyes, np.array([50.0, 40.0])))  # nose above the eyes
    assert not plausible_layout(DetectedFace((30, 30, 40, 40), eyes, np.array([50.0, 90.0])))  # 2 iod down
    upright = np.array([[50.0, 40.0], [50.0, 60.0]])  # an eye line 90 degrees from level
    assert not plausible_layout(DetectedFace((30, 30, 40, 40), upright, np.array([34.0, 50.0])))


def test_noise_gives_no_face():
    rng = np.random.default_rng(3)
    assert find_faces(rng.integers(0, 256, (144, 176), dtype=np.uint8)) == []


def test_the_shipped_detector_is_dlibs_frontal_face_detector(tmp_path):
    import dlib

    from codec.demo import sample_clip
    from codec.files.y4m import Y4MReader

    dlib.get_frontal_face_detector().save(str(tmp_path / "built_in.svm"))
    assert (tmp_path / "built_in.svm").read_bytes() == fd.DETECTOR_PATH.read_bytes()
    with Y4MReader(sample_clip()) as reader:
        y = np.ascontiguousarray(next(iter(reader)).y)
    found = [(r.left(), r.top(), r.right(), r.bottom()) for r in fd._detector()(y, 1)]
    built_in = dlib.get_frontal_face_detector()(y, 1)
    assert found and found == [(r.left(), r.top(), r.right(), r.bottom()) for r in built_in]
