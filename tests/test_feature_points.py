"""The five feature points' re-detections (codec.analysis.feature_points): a re-detection that
agrees with a point's rigid prediction, not only with the point, is averaged in, so a mouth
corner that slid along the lips comes back."""

from __future__ import annotations

import numpy as np
import pytest

from codec.analysis.face_tracker import FaceTracker
from codec.eval.variants import load_variant
from conftest import SHARED_DATA as DATA


def _point_errors(clip: str, variant: str | None) -> np.ndarray:
    """Per frame and point, the tracked point's error over the reference iod (restart when lost)."""
    frames, ref = load_variant(clip, variant, DATA)
    tracker = FaceTracker()
    tracker.start(frames[0])
    errs = []
    for frame, r in zip(frames, ref):
        a = tracker.track(frame)
        if a.lost:
            tracker.restart(frame)
            a = tracker.track(frame)
        errs.append(np.linalg.norm(a.points5 - r, axis=1) / np.linalg.norm(r[1] - r[0]))
    return np.array(errs)


@pytest.mark.parametrize("clip, variant, before, bound", [
    ("suzie_qcif_120f", None, 0.094, 0.085),
    ("suzie_qcif_120f", "corner", 0.105, 0.085),
    ("foreman_qcif_100f", "half", 0.120, 0.115),
])
def test_a_mouth_corner_that_slid_off_is_brought_back(clip, variant, before, bound):
    """The worse mouth corner's mean error (iod), measured: ``before`` when a re-detection had to
    agree with the point itself; 0.070, 0.070 and 0.106 now (suzie talks with her head turned
    and blurred in frames 46-80, and her right corner slid off the lips there)."""
    errs = _point_errors(clip, variant)
    corners = errs[:, 3:].mean(0)
    assert corners.max() < bound < before
    assert errs.mean() < 0.07
