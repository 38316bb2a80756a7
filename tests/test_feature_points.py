"""The five feature points' re-detections (codec.analysis.feature_points): a re-detection that
agrees with a point's rigid prediction, not only with the point, is averaged in, so a mouth
corner that slid along the lips comes back."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_tracker, shared_variant


def _point_errors(clip: str, variant: str | None) -> np.ndarray:
    """Per tracked frame and point, the point's error over the reference iod."""
    frames, ref = shared_variant(clip, variant)
    _, tracked, _ = run_tracker(frames)
    return np.array([np.linalg.norm(a.points5 - ref[i], axis=1) / np.linalg.norm(ref[i, 1] - ref[i, 0])
                     for i, a in tracked])


@pytest.mark.parametrize("clip, variant, before, bound", [
    ("suzie_qcif_120f", None, 0.094, 0.085),
    ("suzie_qcif_120f", "corner", 0.105, 0.085),
    ("foreman_qcif_100f", "half", 0.120, 0.115),
])
def test_a_mouth_corner_that_slid_off_is_brought_back(clip, variant, before, bound):
    """The worse mouth corner's mean error (iod), measured: ``before`` when a re-detection had to
    agree with the point itself; 0.068, 0.069 and 0.100 now (suzie talks with her head turned
    and blurred in frames 46-80, and her right corner slid off the lips there)."""
    errs = _point_errors(clip, variant)
    corners = errs[:, 3:].mean(0)
    assert corners.max() < bound < before
    assert errs.mean() < 0.07
