"""Face tracker: automatic initialisation, tracking on the shared clips, init files, loss/restart.

The reference landmarks of ../shared/data only measure the tracker here; they never drive it.
NME = mean distance of the five points to the reference's, divided by the reference
inter-ocular distance.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import clip_path, landmarks

from codec.analysis.face_init import initial_points
from codec.analysis.face_tracker import FaceTracker, FrameAnalysis
from codec.analysis.init_file import load_init
from codec.analysis.overlay import draw_overlay
from codec.errors import AnalysisError
from codec.face.fit import TRACKED_GROUPS, KeyframeFit, keyframe_points
from codec.face.model import default_model
from codec.files.y4m import Y4MReader
from codec.frame import Frame

FIXTURES = Path(__file__).parent / "fixtures"
QCIF = (144, 176)


def frames(name: str, n: int | None = None) -> list[Frame]:
    out = []
    with Y4MReader(clip_path(name)) as r:
        for f in r:
            out.append(f)
            if n is not None and len(out) == n:
                break
    return out


def reference(name: str) -> np.ndarray:
    return landmarks(name)["keypoints5"].astype(np.float64)


def nme(p: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(p - ref, axis=1).mean() / np.linalg.norm(ref[0] - ref[1]))


def blank(value: int = 128, shape=QCIF) -> Frame:
    h, w = shape
    return Frame(np.full((h, w), value, np.uint8), np.full((h // 2, w // 2), 128, np.uint8),
                 np.full((h // 2, w // 2), 128, np.uint8))


# measured initial NME on frame 0: foreman 0.040, suzie 0.053, akiyo 0.029
@pytest.mark.parametrize("clip", ["foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f"])
def test_initialisation_on_first_frame(clip):
    f = frames(clip, 1)[0]
    det = initial_points(f.y)
    assert det.points5.shape == (5, 2)
    assert nme(det.points5, reference(clip)[0]) < 0.08
    tracker = FaceTracker()
    fit = tracker.start(f)
    assert isinstance(fit, KeyframeFit)
    model = tracker.model
    kp = keyframe_points(model, fit)
    # the model's eye, lip and nose vertices sit on the measured features
    a = tracker.track(f)
    for g in TRACKED_GROUPS:
        np.testing.assert_allclose(kp[model.groups[g]], a.contours[g], atol=1e-6)
    np.testing.assert_allclose(kp[model.groups["nose_tip"]][0], a.points5[2], atol=1e-6)
    np.testing.assert_allclose(kp[model.groups["right_eye"]].mean(0), a.points5[0], atol=1e-6)
    assert not a.lost
    np.testing.assert_allclose(a.pose, 0.0, atol=1e-2)


# (clip, frames, mean NME bound, max NME bound): whole clips, no restart.  Measured with
# tools/track_accuracy.py: foreman 0.060 / 0.187, suzie 0.060 / 0.131, akiyo 0.032 / 0.055.
LOCKED = [("foreman_qcif_100f", 100, 0.08, 0.25), ("suzie_qcif_120f", 120, 0.075, 0.2),
          ("akiyo_cif_60f", 60, 0.045, 0.08)]


@pytest.mark.parametrize("clip,n,mean_bound,max_bound", LOCKED)
def test_tracking_stays_locked(clip, n, mean_bound, max_bound):
    fs = frames(clip, n)
    ref = reference(clip)
    tracker = FaceTracker()
    tracker.start(fs[0])
    errs = []
    for i, f in enumerate(fs):
        a = tracker.track(f)
        assert isinstance(a, FrameAnalysis)
        assert not a.lost, f"frame {i}: {a.reason}"
        assert a.points5.shape == (5, 2) and a.pose.shape == (5,)
        for g in TRACKED_GROUPS:
            assert a.contours[g].shape == (len(tracker.model.groups[g]), 2)
        errs.append(nme(a.points5, ref[i]))
    assert np.mean(errs) < mean_bound
    assert np.max(errs) < max_bound


def test_init_file_round_trip(tmp_path):
    init = load_init(FIXTURES / "init_foreman_qcif.json")
    assert init["points5"].shape == (5, 2)
    f = frames("foreman_qcif_100f", 1)[0]
    tracker = FaceTracker(init=init)
    tracker.start(f)
    a = tracker.track(f)
    np.testing.assert_allclose(a.points5, init["points5"])
    # contours given by hand are used as the initial snakes' start
    model = default_model()
    eye = keyframe_points(model, tracker.start(f))[model.groups["right_eye"]]
    path = tmp_path / "init.json"
    path.write_text(json.dumps({"points5": init["points5"].tolist(), "contours": {"right_eye": eye.tolist()}}))
    assert load_init(path)["contours"]["right_eye"].shape == (16, 2)


@pytest.mark.parametrize("text,message", [
    ("{", "not JSON"),
    ('{"points": []}', "unknown keys"),
    ('{"comment": "x"}', "required"),
    ('{"points5": [[1, 2], [3, 4]]}', "5 finite"),
    ('{"points5": [[1, 2], [1, 2], [3, 4], [5, 6], [7, "a"]]}', "numbers"),
    ('{"points5": [[1, 2], [1, 2], [3, 4], [5, 6], [7, 8]]}', "less than 2 px"),
    ('{"points5": [[1, 2], [9, 2], [3, 4], [5, 6], [7, 8]], "contours": {"nose": [[1, 2]]}}', "not one of"),
    ('[1, 2]', "JSON object"),
])
def test_bad_init_files(tmp_path, text, message):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(AnalysisError, match=message):
        load_init(path)
    with pytest.raises(AnalysisError, match="cannot read"):
        load_init(tmp_path / "missing.json")


def test_init_points_outside_frame():
    tracker = FaceTracker(init={"points5": [[-5, 10], [20, 10], [10, 20], [5, 30], [15, 30]]})
    with pytest.raises(AnalysisError, match="outside the frame"):
        tracker.start(blank())


@pytest.mark.parametrize("frame", [blank(128), blank(0),
                                   Frame(np.random.default_rng(1).integers(0, 256, QCIF, dtype=np.uint8),
                                         np.full((72, 88), 128, np.uint8), np.full((72, 88), 128, np.uint8))],
                         ids=["grey", "black", "noise"])
def test_no_face_raises(frame):
    with pytest.raises(AnalysisError, match="no face found in frame 0"):
        FaceTracker().start(frame)


def test_track_before_start():
    with pytest.raises(AnalysisError, match="before start"):
        FaceTracker().track(blank())


def _shifted(f: Frame, dx: int) -> Frame:
    """The frame moved right by dx pixels (even), the uncovered part grey."""
    out = []
    for plane, s in ((f.y, dx), (f.u, dx // 2), (f.v, dx // 2)):
        p = np.full_like(plane, 128)
        p[:, s:] = plane[:, :plane.shape[1] - s]
        out.append(p)
    return Frame(*out)


def test_face_leaves_and_returns():
    """The face slides out of the frame, a grey gap follows, then the face comes back."""
    fs = frames("suzie_qcif_120f", 36)
    ref = reference("suzie_qcif_120f")
    seq = [(f, i) for i, f in enumerate(fs[:6])]
    seq += [(_shifted(fs[6 + k], 12 * (k + 1)), None) for k in range(9)]      # slides out right
    seq += [(blank(), None)] * 4
    seq += [(f, 25 + k) for k, f in enumerate(fs[25:36])]
    tracker = FaceTracker()
    tracker.start(seq[0][0])
    flags, restarts, after = [], 0, []
    for f, ref_i in seq:
        a = tracker.track(f)
        flags.append(a.lost)
        if a.lost:
            try:
                tracker.restart(f)
                restarts += 1
                a = tracker.track(f)
                assert not a.lost
            except AnalysisError as exc:
                assert "no face found" in str(exc)
        if ref_i is not None and ref_i >= 25:
            after.append(nme(a.points5, ref[ref_i]))
    assert not any(flags[:6])                   # locked while the face is there
    assert all(flags[15:19])                    # the grey gap is flagged lost
    assert any(flags[6:15])                     # lost as (or before) the face leaves
    assert restarts >= 1
    assert not flags[-1]
    assert np.mean(after) < 0.08                # recovered by restart


def _eye_covered(f: Frame, eye: np.ndarray, iod: float) -> Frame:
    """``f`` with a skin-coloured square of 0.7 iod over the eye centre ``eye`` (a hand)."""
    y = f.y.copy()
    r = int(0.35 * iod)
    x0, y0 = int(eye[0]) - r, int(eye[1]) - r
    y[y0:y0 + 2 * r, x0:x0 + 2 * r] = np.median(y[y0 + 3 * r:y0 + 4 * r, x0:x0 + 2 * r])
    return Frame(y, f.u, f.v)


def test_an_eye_covered_is_a_loss():
    """One eye covered: the other contours still sit on edges, so the snakes' mean potential stays
    under 0.6 I_max (measured on akiyo: eyes 0.06-0.11 uncovered, the covered one 0.76-0.85),
    but the pose needs both eyes."""
    fs = frames("akiyo_cif_60f", 10)
    ref = reference("akiyo_cif_60f")
    tracker = FaceTracker()
    tracker.start(fs[0])
    for i in range(1, 6):
        assert not tracker.track(fs[i]).lost
    iod = float(np.linalg.norm(ref[6][1] - ref[6][0]))
    a = tracker.track(_eye_covered(fs[6], ref[6][1], iod))
    assert a.lost and "left eye" in a.reason


def test_still_face_stays_on_the_keyframe():
    """The same frame again: the keyframe's points, pose and contours (to float32 LK noise, which
    the snakes carry to a few thousandths of a pixel)."""
    f = frames("suzie_qcif_120f", 1)[0]
    tracker = FaceTracker()
    tracker.start(f)
    first = tracker.track(f)
    for _ in range(3):
        a = tracker.track(f)
        assert not a.lost
        np.testing.assert_allclose(a.points5, first.points5, atol=1e-4)
        np.testing.assert_allclose(a.pose, first.pose, atol=1e-4)
        for g in TRACKED_GROUPS:
            np.testing.assert_allclose(a.contours[g], first.contours[g], atol=3e-3)


def test_overlay_draws_on_a_copy():
    f = frames("foreman_qcif_100f", 1)[0]
    tracker = FaceTracker()
    fit = tracker.start(f)
    a = tracker.track(f)
    out = draw_overlay(f, a, tracker.model, fit)
    assert out.y.shape == f.y.shape and out.u.shape == f.u.shape
    assert (out.y != f.y).sum() > 200
    assert out.y is not f.y
