"""The scale the tracker analyses a face at: small faces are enlarged to the size its settings hold for.

The tracker's sizes are fractions of the inter-ocular distance (iod), but some of its steps also
have floors in whole pixels, where a fraction of a small face's iod would round to nothing: the
Lucas-Kanade window (:data:`codec.analysis.optical_flow.MIN_WINDOW`, 7 px), the corner measure's
block (:data:`codec.analysis.optical_flow.CORNER_BLOCK`, 5 px), the features' spacing (2 px),
the forward-backward tolerance (0.5 px), the pyramid levels (whole octaves).  Those were set on
the shared clips, whose faces have an iod of 26.6 px and more.  On a face half that size the same
pixels cover twice the face: a mouth corner's 7 px window takes in half the mouth, and followed
from frame to frame it slides along the lips.

So a face smaller than :data:`MIN_WORKING_IOD` is analysed on an enlarged picture: the region
around it (its five points' bounding box grown by :data:`MARGIN` iod, clipped to the frame),
scaled up by the smallest whole factor that brings its iod to MIN_WORKING_IOD (bicubic).
Enlarging adds no detail, but every pixel-sized setting then spans on the face what it spans
on the faces it was set on; and the enlarged analysis costs what the face's size makes it, not
the frame's.  The initialisation and, for an enlarged face, the detector's checks still run on the
frame itself.

A face larger than :data:`MAX_WORKING_IOD` is analysed on the same region reduced by the
smallest whole divisor that brings its iod to at most MAX_WORKING_IOD (low-passed first, so
the reduction does not alias): its windows and fields, which grow with the iod, would
otherwise cost the square of the face's size (at 640x480 the flow took 1.3 ms a call), for
detail finer than the settings were made for.  The detector's checks run on that picture too.

Coordinates: pixel centres at integers (OpenCV's convention).  A frame point ``p`` lies at
``factor * (p - corner)`` in the working picture, ``corner`` being the region's top-left frame
pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from codec.face.fit import KeyframeFit

__all__ = ["MARGIN", "MAX_WORKING_IOD", "MIN_WORKING_IOD", "WorkingScale"]

#: The smallest iod the tracker analyses a face at, pixels: about the smallest of the shared
#: clips' faces (foreman's, 26.6 px in the reference, 25-26 px as detected), on which its
#: pixel-sized settings were set.  A smaller face is enlarged by the smallest whole factor that
#: brings it to this, so a face at half the shared clips' size is analysed at their size (a
#: larger working size cost 20-60 % of the tracker's speed for little gain).
MIN_WORKING_IOD = 26.0
#: The largest iod the tracker analyses a face at, pixels: twice the smallest, so a face within
#: a factor of two of the shared clips' (26.6-35.5 px) is analysed as it is.
MAX_WORKING_IOD = 2 * MIN_WORKING_IOD
#: The enlarged region: the five points' bounding box grown by this many iod on every side.
#: The face box reaches 0.45 iod beyond the points (:data:`codec.analysis.face_region.BOX_MARGIN`)
#: and the encoder re-fits a face that has drifted 1.5 iod from its keyframe place
#: (:data:`codec.encoding.refit.MAX_DRIFT`): so far the face box stays inside the region.  A
#: face that leaves it is lost, and found again on the whole frame.
MARGIN = 2.0


@dataclass(frozen=True)
class WorkingScale:
    """Frame <-> working picture: the region at ``corner`` (x, y) of size ``size`` (w, h), frame
    pixels, scaled by ``factor`` (above 1 enlarged, below reduced).  ``factor`` 1 (the default):
    the frame as it is."""

    factor: float = 1.0
    corner: tuple[int, int] = (0, 0)
    size: tuple[int, int] = (0, 0)

    @classmethod
    def for_face(cls, points5: np.ndarray, shape: tuple[int, int]) -> "WorkingScale":
        """The working scale for a face with these five points in a frame of ``shape`` (H, W)."""
        iod = float(np.hypot(*(points5[1] - points5[0])))
        if MIN_WORKING_IOD <= iod <= MAX_WORKING_IOD:
            return cls()
        if iod > MAX_WORKING_IOD:
            factor = 1.0 / np.ceil(iod / MAX_WORKING_IOD)
        else:
            factor = float(np.ceil(MIN_WORKING_IOD / max(iod, 1e-6)))
        h, w = shape
        lo = np.floor(points5.min(0) - MARGIN * iod).astype(int)
        hi = np.ceil(points5.max(0) + MARGIN * iod).astype(int) + 1
        x0, y0 = max(0, lo[0]), max(0, lo[1])
        x1, y1 = min(w, hi[0]), min(h, hi[1])
        return cls(factor, (int(x0), int(y0)), (int(x1 - x0), int(y1 - y0)))

    @property
    def reduces(self) -> bool:
        """Whether a large face is analysed on a reduced picture (the detector's checks too)."""
        return self.factor < 1

    @property
    def identity(self) -> bool:
        """Whether the frame is analysed as it is."""
        return self.factor == 1.0

    def plane(self, y: np.ndarray) -> np.ndarray:
        """The working picture of a frame's luma plane ``y``."""
        if self.identity:
            return y
        f, (x0, y0), (w, h) = self.factor, self.corner, self.size
        out = (int(np.ceil(f * w)), int(np.ceil(f * h)))
        if f < 1:  # low-pass the region before it is sampled: sigma half the divisor
            region = cv2.GaussianBlur(y[y0:y0 + h, x0:x0 + w], (0, 0), 0.5 / f)
            matrix = np.array([[f, 0.0, 0.0], [0.0, f, 0.0]])
            return cv2.warpAffine(region, matrix, out, flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)
        matrix = np.array([[f, 0.0, -f * x0], [0.0, f, -f * y0]])
        return cv2.warpAffine(y, matrix, out, flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE)

    def to_working(self, points: np.ndarray) -> np.ndarray:
        """Frame points (..., 2) in working pixels."""
        return self.factor * (np.asarray(points, np.float64) - self.corner)

    def to_frame(self, points: np.ndarray) -> np.ndarray:
        """Working points (..., 2) in frame pixels."""
        return np.asarray(points, np.float64) / self.factor + self.corner

    def fit_to_frame(self, fit: KeyframeFit) -> KeyframeFit:
        """A keyframe fit made on the working picture, in frame pixels (scale, origin and
        offsets shrink by the factor; the roll is the same)."""
        if self.identity:
            return fit
        f = self.factor
        return KeyframeFit(fit.scale / f, fit.roll, self.to_frame(fit.origin), fit.offsets / f)

    def pose_to_frame(self, pose: np.ndarray) -> np.ndarray:
        """A pose (θx, θy, θz, Tx, Ty) measured on the working picture, translations in frame
        pixels."""
        if self.identity:
            return pose
        return np.concatenate([pose[:3], pose[3:] / self.factor])
