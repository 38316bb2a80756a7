"""The face box of a shared clip: the bounding box of its reference landmarks.

``CLIP.landmarks.npz`` beside ``CLIP.y4m`` holds MediaPipe's 478 points per frame (see
``../shared/data/README.md``); the first 468 are the face mesh, the last 10 the irises. The box
is ``(x0, y0, x1, y1)`` in pixels, end-exclusive.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from codec.errors import CodecError

__all__ = ["MESH_POINTS", "face_box_from_landmarks", "landmarks_beside"]

#: Points of MediaPipe's face mesh before its 10 iris points.
MESH_POINTS = 468


def face_box_from_landmarks(path: str | os.PathLike, width: int, height: int, frames: int | None = None):
    """The bounding box (x0, y0, x1, y1), end-exclusive, of the mesh points over the first
    ``frames`` frames (all by default) of a ``*.landmarks.npz`` file, clipped to the frame."""
    with np.load(path) as data:
        pts = np.asarray(data["landmarks"], dtype=np.float64)[:frames, :MESH_POINTS]
    if not np.isfinite(pts).any():
        raise CodecError(f"{path}: no face landmarks")
    x0, y0 = np.floor(np.nanmin(pts[..., 0])), np.floor(np.nanmin(pts[..., 1]))
    x1, y1 = np.floor(np.nanmax(pts[..., 0])) + 1, np.floor(np.nanmax(pts[..., 1])) + 1
    return (int(max(0, x0)), int(max(0, y0)), int(min(width, x1)), int(min(height, y1)))


def clip_with_face_box(data: str | os.PathLike, clip: str) -> tuple[Path, tuple[int, int, int, int]]:
    """The ``CLIP.y4m`` in folder ``data`` and the face box of its ``CLIP.landmarks.npz`` over all
    frames (the landmarks file gives the frame size)."""
    ref, marks = Path(data) / f"{clip}.y4m", Path(data) / f"{clip}.landmarks.npz"
    with np.load(marks) as landmarks:
        size = int(landmarks["width"]), int(landmarks["height"])
    return ref, face_box_from_landmarks(marks, *size)


def landmarks_beside(reference: str | os.PathLike) -> Path | None:
    """``CLIP.landmarks.npz`` next to ``CLIP.y4m``, if it exists."""
    p = Path(reference)
    cand = p.with_name(p.name[: -len(p.suffix)] + ".landmarks.npz") if p.suffix else None
    return cand if cand is not None and cand.exists() else None
