"""``fc-encode --trace``: one JSON line per frame, what the encoder did with it and what it measured.

A row holds ``frame``, ``keyframe``, ``mode`` ("face": coded with the face model; "scene": no
face, the picture as it is), ``face`` (which detected face is coded, ``fc-encode --face``: 0 the
largest; null in a scene row), ``face_box`` (the tracked face region [x0, y0, x1, y1], whole pixels,
end-exclusive, as fc-report's ``--box``), ``points5`` (the five feature points), ``pose`` (θx,
θy, θz, Tx, Ty as tracked), ``pose_coded`` and ``contour_coeffs_coded`` (as the decoder will
have them), ``lost`` and ``contours``.  ``face_box`` and ``points5`` are null where the tracker
lost the face and no new keyframe was found (the frame is coded from the last good measurement);
every measured field is null in a scene row.
"""

from __future__ import annotations

import json
from typing import TextIO

import numpy as np

from codec.analysis.face_region import face_box

__all__ = ["TraceWriter"]


class TraceWriter:
    """Writes the trace rows in frame order.  A face frame's row waits until its coded
    parameters are known (:meth:`levels`, the coder's ``on_levels``), since in model mode the
    frames between two that carry levels are given theirs later."""

    def __init__(self, stream: TextIO, face: int = 0):
        self._stream, self._face = stream, face
        self._held: dict[int, tuple] = {}

    def face(self, number: int, analysis, keyframe: bool, frame_shape: tuple[int, int]) -> None:
        """Hold what frame ``number``'s row needs until :meth:`levels` gives its parameters."""
        self._held[number] = (analysis, keyframe, frame_shape)

    def levels(self, number: int, pose_hat: np.ndarray, coeffs_hat: np.ndarray) -> None:
        """Write the held row of frame ``number`` with its coded pose and coefficients."""
        analysis, keyframe, shape = self._held.pop(number)
        tracked = not analysis.lost
        iod = float(np.hypot(*(analysis.points5[1] - analysis.points5[0])))
        self._write({
            "frame": number,
            "keyframe": keyframe,
            "mode": "face",
            "face": self._face,
            "face_box": list(face_box(analysis.points5, iod, shape)) if tracked else None,
            "points5": np.round(analysis.points5, 3).tolist() if tracked else None,
            "pose": np.round(analysis.pose, 5).tolist(),
            "pose_coded": np.round(pose_hat, 5).tolist(),
            "contour_coeffs_coded": np.round(coeffs_hat, 4).tolist(),
            "lost": bool(analysis.lost),
            "contours": {g: np.round(c, 3).tolist() for g, c in analysis.contours.items()},
        })

    def scene(self, number: int, keyframe: bool) -> None:
        """The row of a frame coded as the scene: no face, nothing tracked."""
        self._write({"frame": number, "keyframe": keyframe, "mode": "scene", "face": None, "face_box": None,
                     "points5": None, "pose": None, "pose_coded": None, "contour_coeffs_coded": None, "lost": True,
                     "contours": None})

    def _write(self, row: dict) -> None:
        self._stream.write(json.dumps(row) + "\n")
