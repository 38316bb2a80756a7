"""A doubtful keyframe fit waits for a better frame (:mod:`codec.analysis.face_tracker`,
``LIPS_DOUBT``, ``DOUBT_PATIENCE``; :func:`codec.encoding.loop.find_face`), on bowing_cif_300f: the
man walks in (blurred frames, the glasses' rim drawing an eye's dark region) and straightens up
from his bow (a moving mouth)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_variant

from codec.analysis.face_init import initial_points
from codec.analysis.face_tracker import DOUBT_PATIENCE, FaceTracker
from codec.encoding.loop import find_face
from codec.errors import DoubtfulFitError


@pytest.fixture(scope="module")
def bowing():
    return shared_variant("bowing_cif_300f", None, 164)


def test_a_fit_whose_eyes_disagree_is_refused_then_taken(bowing):
    """Frame 59: the left eye's dark region lies 0.26 iod from the detector's eye (on the rim),
    so the eye is the detector's alone, 0.105 iod off.  It is refused DOUBT_PATIENCE times in a
    row and taken the time after; frame 60, whose measures agree (left eye 0.04 off), at once."""
    frames, k5 = bowing
    assert not initial_points(frames[59].y).eyes_agree
    tracker = FaceTracker()
    for _ in range(DOUBT_PATIENCE):
        with pytest.raises(DoubtfulFitError, match="disagree"):
            tracker.restart(frames[59])
    tracker.restart(frames[59])
    assert not tracker.track(frames[59]).lost
    fresh = FaceTracker()
    fresh.restart(frames[60])
    points = fresh.track(frames[60]).points5
    ref = k5[60]
    assert np.linalg.norm(points[1] - ref[1]) / np.linalg.norm(ref[1] - ref[0]) < 0.06


def test_a_fit_whose_lips_find_weak_edges_is_refused(bowing):
    """Frame 160, the man coming up from his bow: the eyes' measures agree, but the outer lips'
    snake settles at 0.23 I_max (the fit's five-point NME is 0.12); frame 163's fit (0.04)
    passes.  The encoder's find_face tells a doubtful fit from no face."""
    frames, _ = bowing
    assert initial_points(frames[160].y).eyes_agree
    tracker = FaceTracker()
    with pytest.raises(DoubtfulFitError, match="outer lips"):
        tracker.restart(frames[160])
    assert find_face(FaceTracker(), frames[160], first=False) == (None, True)
    fit, doubtful = find_face(FaceTracker(), frames[163], first=False)
    assert fit is not None and not doubtful
    assert find_face(FaceTracker(), frames[0], first=False) == (None, False)


def test_the_users_own_points_are_never_doubted(bowing):
    """An init file's points are taken as given, doubtful or not (frame 59's own fit)."""
    frames, _ = bowing
    points = initial_points(frames[59].y).points5
    tracker = FaceTracker(init={"points5": points.tolist()})
    tracker.start(frames[59])
    assert not tracker.track(frames[59]).lost
