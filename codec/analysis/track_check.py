"""A second opinion on the track: the face detector, re-run now and then, against the tracked points.

A tracker that starts from a poor fit, or slides off the face (onto the chin, a collar, the
background) keeps reporting plausible points: its own tests (features followed, correlation,
layout, snake energies) compare the face with itself.  The detector of the keyframe
(:func:`codec.analysis.face_init.five_points`) does not know the track, so where it puts the
five points clearly elsewhere, the track is wrong and a new keyframe is due.

Points are float64 (M, 2) arrays of (x, y) frame pixels, in the order of
:data:`codec.face.model.FEATURE_GROUPS`.
"""

from __future__ import annotations

import numpy as np

from codec.analysis.face_detector import find_faces, nearest_face
from codec.analysis.face_init import five_points

__all__ = ["CHECK_PERIOD", "MAX_DISAGREEMENT", "TrackCheck", "detector_disagreement"]

#: Frames between two checks, counted from the keyframe.  A check costs one detection (QCIF 2-8
#: ms, CIF 7-30 ms where the face is large enough for the unscaled pass), so every 15th frame
#: (half a second at 30 fps) adds about 1 ms a frame; a wrong track is then caught within half
#: a second.
CHECK_PERIOD = 15
#: The track is judged wrong when its five points lie further than this from the detector's,
#: on average, in the detector's inter-ocular distances (iod): on the shared clips, where the
#: track is right, it is above 0.18 only on isolated frames, while a track 0.2-0.25 iod off
#: disagrees by 0.19-0.24 on every frame.
MAX_DISAGREEMENT = 0.18
#: ... on this many checks in a row, made on consecutive frames once one check has failed: the
#: detector alone errs on single frames (a head turn, a blink).
CONFIRMATIONS = 3


def detector_disagreement(y: np.ndarray, points5: np.ndarray) -> float | None:
    """Mean distance (in the detection's iod) from the tracked ``points5`` to the detector's five
    points for the same face, or None where the detector finds no face near the tracked one."""
    # another face in the picture is not a second opinion on this one
    found = nearest_face(find_faces(y), points5[:2].mean(0))
    if found is None:
        return None
    return float(np.linalg.norm(five_points(y, found) - points5, axis=1).mean() / max(found.iod, 1e-6))


class TrackCheck:
    """The detector's second opinion with hysteresis, for one keyframe's track.

    Every :data:`CHECK_PERIOD` frames after the keyframe (and on every frame while a failed
    check awaits confirmation) the detector is run; the track is judged wrong when it disagrees
    by more than :data:`MAX_DISAGREEMENT` on :data:`CONFIRMATIONS` checks in a row.  A check
    that finds no face near the track neither confirms nor clears.
    """

    def __init__(self):
        self.frames = 0
        self.strikes = 0

    def observe(self, y: np.ndarray, points5: np.ndarray) -> str | None:
        """Count one tracked frame; the reason the track is wrong, or None."""
        self.frames += 1
        if not self.strikes and self.frames % CHECK_PERIOD:
            return None
        d = detector_disagreement(y, points5)
        if d is None:
            return None
        self.strikes = self.strikes + 1 if d > MAX_DISAGREEMENT else 0
        if self.strikes >= CONFIRMATIONS:
            return f"the face detector puts the points {d:.2f} iod away ({self.strikes} checks in a row)"
        return None
