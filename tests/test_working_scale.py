"""The working scale of the tracker (codec.analysis.working_scale): small faces analysed on an
enlarged picture and large ones on a reduced one, every output mapped back to frame pixels;
faces of the shared clips' size analysed as they are."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_tracker, shared_variant

from codec.analysis.working_scale import MAX_WORKING_IOD, MIN_WORKING_IOD, WorkingScale
from codec.face.fit import KeyframeFit, keyframe_points
from codec.face.model import default_model


def _points(iod: float, centre=(80.0, 60.0)) -> np.ndarray:
    c = np.asarray(centre)
    return c + iod * np.array([[-0.5, 0.0], [0.5, 0.0], [0.0, 0.6], [-0.4, 1.1], [0.4, 1.1]])


def test_a_face_of_the_shared_clips_size_is_analysed_as_it_is():
    scale = WorkingScale.for_face(_points(MIN_WORKING_IOD), (144, 176))
    assert scale.identity
    y = np.arange(144 * 176, dtype=np.uint8).reshape(144, 176)
    assert scale.plane(y) is y


def test_a_small_face_is_enlarged_to_the_working_size_and_points_map_both_ways():
    pts = _points(MIN_WORKING_IOD / 2.5)
    scale = WorkingScale.for_face(pts, (72, 88))
    assert scale.factor == 3                            # the smallest whole factor: 10.4 px -> 31 px
    working = scale.to_working(pts)
    assert np.hypot(*(working[1] - working[0])) >= MIN_WORKING_IOD
    assert np.allclose(scale.to_frame(working), pts)
    # the picture: a bright dot at a frame pixel lands where its point maps
    y = np.zeros((72, 88), np.uint8)
    y[60, 80] = 255
    w = scale.plane(y).astype(float)
    peak = np.array(np.unravel_index(np.argmax(w), w.shape))[::-1]
    assert np.linalg.norm(peak - scale.to_working(np.array([80.0, 60.0]))) <= 1.0


def test_a_large_face_is_reduced_by_a_whole_divisor_without_moving_its_points():
    pts = _points(2.2 * MAX_WORKING_IOD, centre=(320.0, 200.0))
    scale = WorkingScale.for_face(pts, (480, 640))
    assert scale.factor == 1 / 3 and scale.reduces          # 114 px -> 38 px, not above 52
    working = scale.to_working(pts)
    assert np.hypot(*(working[1] - working[0])) <= MAX_WORKING_IOD
    assert np.allclose(scale.to_frame(working), pts)
    # a bright square on the face lands where its centre maps, low-passed but not moved
    y = np.zeros((480, 640), np.uint8)
    y[195:206, 295:306] = 255
    w = scale.plane(y).astype(float)
    ys, xs = np.mgrid[:w.shape[0], :w.shape[1]]
    centroid = np.array([(w * xs).sum(), (w * ys).sum()]) / w.sum()
    assert np.linalg.norm(centroid - scale.to_working(np.array([300.0, 200.0]))) <= 0.25
    assert WorkingScale.for_face(_points(MAX_WORKING_IOD), (480, 640)).identity


def test_a_fit_made_on_the_working_picture_lies_on_the_same_face_in_the_frame():
    model = default_model()
    scale = WorkingScale(3.0, (12, 7), (60, 50))
    rng = np.random.default_rng(0)
    fit = KeyframeFit(2.5, 0.1, np.array([95.0, 80.0]), rng.normal(0, 0.5, (len(model.vertices), 2)))
    framed = scale.fit_to_frame(fit)
    assert np.allclose(keyframe_points(model, framed), scale.to_frame(keyframe_points(model, fit)))
    assert np.allclose(scale.pose_to_frame(np.array([0.1, -0.2, 0.05, 6.0, -3.0])), [0.1, -0.2, 0.05, 2.0, -1.0])


def _track(clip: str, variant: str):
    frames, ref = shared_variant(clip, variant)
    fit, tracked, restarts = run_tracker(frames)
    errs = []
    for i, a in tracked:
        iod = np.linalg.norm(ref[i, 0] - ref[i, 1])
        errs.append(np.linalg.norm(a.points5 - ref[i], axis=1).mean() / iod)
        for g, contour in a.contours.items():      # each contour on the face, in frame pixels
            assert np.linalg.norm(contour.mean(0) - ref[i].mean(0)) < 1.5 * iod, (i, g)
    return fit, ref, np.array(errs), restarts


@pytest.mark.slow
def test_half_size_faces_are_tracked_on_the_enlarged_picture_in_frame_pixels():
    """suzie and foreman at half size (iod 15 and 13 px) are analysed at twice their size, and
    what the tracker returns (points, contours, the keyframe fit) lies on the half-size frame.
    Measured when the enlargement came in: mean / worst NME 0.069 / 0.14 and 0.072 / 0.17, no
    restart (now 0.056 / 0.13 and 0.063 / 0.15, foreman keyed on frame 1); analysed as they are,
    0.078 / 0.17 and 0.088 / 0.25 with 5 restarts on foreman (at half size a 7 px window takes
    in half the mouth: suzie's mouth corners slid along her lips)."""
    model = default_model()
    fit, ref, errs, restarts = _track("suzie_qcif_120f", "half")
    assert errs.mean() < 0.075 and errs.max() < 0.20
    nose = keyframe_points(model, fit)[model.groups["nose_tip"][0]]
    assert np.linalg.norm(nose - ref[0, 2]) < 0.3 * np.linalg.norm(ref[0, 0] - ref[0, 1])
    _, _, errs, restarts = _track("foreman_qcif_100f", "half")
    assert errs.max() < 0.20 and restarts == 0


@pytest.mark.slow
def test_large_faces_are_tracked_on_the_reduced_picture_in_frame_pixels():
    """suzie brought to 640 px wide (iod 80-112 px) is analysed at half size.  Measured: NME
    0.055 over its 120 frames, 0.059 analysed as it is, at 62 tracked frames a CPU second against
    35 (tools/track_accuracy.py --variants vga)."""
    _, _, errs, restarts = _track("suzie_qcif_120f", "vga")
    assert errs.mean() < 0.065 and errs.max() < 0.15 and restarts == 0
