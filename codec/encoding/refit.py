"""When to re-fit: the face region's synthesis error, watched with hysteresis.

The pose search (:mod:`codec.encoding.pose_search`) renders, for every frame, what the decoder
will show and measures it against the source inside the face's box; its ``face_error`` is that
difference's RMS in grey levels.  The error grows slowly as the face turns away from the
keyframe's view (on the shared clips from 4-7 just after the keyframe to about 30 on suzie's
head turn); it *jumps* when the track is lost or the model misfits the face (a wrong pose, the
points on the chin).  So the watch compares each frame's error with the median of the
previous :data:`WINDOW` frames' and asks for a new keyframe (a re-fit) when it is over
:data:`JUMP` times that on :data:`HOLD` frames in a row: one frame's blink or a flash does not
re-key, and the window only counts once it is full, so the error's early growth after a
keyframe does not either.  The encoder then asks the face detector for a second opinion
(:meth:`codec.analysis.face_tracker.FaceTracker.detector_disagrees`) and re-fits only where it
puts the face elsewhere: suzie's head turn raises the error as much as a lost track does (2.9x
against 3.4x on bowing as the man bows out of view), and a new keyframe there cost 0.9 dB of
face PSNR and 1.4 kbit/s.  A lighting change raises the error once and for good: it re-keys
once, and the new keyframe's window then holds the new level.
"""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["HOLD", "JUMP", "WINDOW", "SynthesisErrorWatch"]

#: Frames of recent synthesis error the baseline is the median of: half a second at 30 fps,
#: long enough that one blink (100-150 ms, 3-5 frames) does not move a median.
WINDOW = 15
#: A jump: the error over this many times its recent median.  Measured on the shared clips
#: (default settings): frame to frame the error rises by at most 1.6x its 15-frame median while
#: the track holds (foreman's camera shake at frame 31: 13 -> 21 -> 28, 2.0x; suzie's head
#: turn, frames 41-48: 11 -> 35 over eight frames, above 2x from frame 45).
JUMP = 2.0
#: ... on this many frames in a row (a blink or a flash is shorter: 100 ms at 30 fps).
HOLD = 3


class SynthesisErrorWatch:
    """Follows one keyframe's synthesis errors; :meth:`observe` says when to re-fit."""

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        """Start over (a new keyframe)."""
        self.recent: deque[float] = deque(maxlen=WINDOW)
        self.over = 0

    def observe(self, face_error: float | None) -> bool:
        """Count one frame's error (None: not measured); True when a re-fit is due."""
        if face_error is None:
            return False
        if len(self.recent) == WINDOW and face_error > JUMP * float(np.median(self.recent)):
            self.over += 1
            return self.over >= HOLD     # the jumped frames stay out of the baseline
        self.over = 0
        self.recent.append(face_error)
        return False
