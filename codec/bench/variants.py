"""Variants of the shared clips, made on the fly, with their reference landmarks moved alike.

A tracker tuned on three clips must be measured on faces it was not tuned on.  These variants
make new framings of the shared clips: smaller faces (scaled by 1/2 and 1/3), a mirrored face,
a face off-centre (the frame shifted, its edge replicated), brighter and darker pictures, and
two clips side by side (two faces).  Each transform applies to the frames (:class:`Frame`) and
to the reference landmarks (float64 (..., 2) arrays of (x, y) pixels, pixel centres at integer
coordinates) so NME can be measured on the variant exactly as on the clip.

Mirroring swaps the subject's right and left: the five points are reordered (right eye <-> left
eye, right mouth corner <-> left mouth corner) so the reference still names the subject's
features in the codec's order.  Nothing is written to disk.

    frames, ref5 = load_variant("akiyo_cif_60f", "half", data_dir)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import cv2
import numpy as np

from codec.files.y4m import Y4MReader
from codec.frame import Frame

__all__ = ["VARIANTS", "Variant", "load_variant", "side_by_side"]

#: Reorders the five points (right eye, left eye, nose, right mouth, left mouth) after a mirror.
MIRROR_ORDER = [1, 0, 2, 4, 3]


def _even(n: float) -> int:
    return max(2, int(round(n / 2)) * 2)


def _map_planes(frame: Frame, fn: Callable[[np.ndarray, int], np.ndarray]) -> Frame:
    """Apply ``fn(plane, subsampling)`` to luma (1) and both chroma planes (2)."""
    return Frame(fn(frame.y, 1), fn(frame.u, 2), fn(frame.v, 2))


@dataclass(frozen=True)
class Variant:
    """A frame transform and the same map on points.

    ``frame(f, w, h)`` transforms one frame of a w x h clip; ``points(p, w, h)`` maps (..., 2)
    points of that clip (the five points reordered where the transform mirrors).
    """

    name: str
    frame: Callable[[Frame, int, int], Frame]
    points: Callable[[np.ndarray, int, int], np.ndarray]


def _scaled(factor: float) -> Variant:
    """The picture scaled by ``factor`` (area averaging), sides rounded to even pixels."""

    def size(w, h):
        return _even(w * factor), _even(h * factor)

    def frame(f, w, h):
        sw, sh = size(w, h)
        return _map_planes(f, lambda p, s: cv2.resize(p, (sw // s, sh // s), interpolation=cv2.INTER_AREA))

    def points(p, w, h):
        sw, sh = size(w, h)
        # pixel centres: x' + 0.5 = (x + 0.5) * sw / w
        return (p + 0.5) * np.array([sw / w, sh / h]) - 0.5

    return Variant(f"scale{factor:.2f}", frame, points)


def _mirror_frame(f, w, h):
    return _map_planes(f, lambda p, s: np.ascontiguousarray(p[:, ::-1]))


def _mirror_points(p, w, h):
    q = np.array(p, dtype=np.float64)
    q[..., 0] = w - 1 - q[..., 0]
    return q[..., MIRROR_ORDER, :] if q.shape[-2] == 5 else q


def _shifted(fx: float, fy: float) -> Variant:
    """The picture moved by (fx, fy) of its size (even pixels), the uncovered edge replicated."""

    def offset(w, h):
        return _even(fx * w) if fx else 0, _even(fy * h) if fy else 0

    def frame(f, w, h):
        dx, dy = offset(w, h)

        def move(p, s):
            m = np.float32([[1, 0, dx / s], [0, 1, dy / s]])
            return cv2.warpAffine(p, m, (p.shape[1], p.shape[0]), flags=cv2.INTER_NEAREST,
                                  borderMode=cv2.BORDER_REPLICATE)

        return _map_planes(f, move)

    def points(p, w, h):
        return np.asarray(p, np.float64) + np.array(offset(w, h), np.float64)

    return Variant(f"shift{fx:+.2f},{fy:+.2f}", frame, points)


def _gain(gain: float, offset: float) -> Variant:
    """Luma ``gain * y + offset`` (clipped), chroma untouched: a lighting change."""

    def frame(f, w, h):
        y = np.clip(f.y.astype(np.float32) * gain + offset, 0, 255).astype(np.uint8)
        return Frame(y, f.u.copy(), f.v.copy())

    return Variant(f"gain{gain:.2f}{offset:+.0f}", frame, lambda p, w, h: np.asarray(p, np.float64))


def _then(first: Variant, second: Variant) -> Variant:
    """``first``, then ``second`` on its result (points likewise)."""

    def frame(f, w, h):
        g = first.frame(f, w, h)
        return second.frame(g, g.y.shape[1], g.y.shape[0])

    def points(p, w, h):
        sw, sh = first.frame(Frame(np.zeros((h, w), np.uint8), np.zeros((h // 2, w // 2), np.uint8),
                                   np.zeros((h // 2, w // 2), np.uint8)), w, h).y.shape[::-1]
        return second.points(first.points(p, w, h), sw, sh)

    return Variant(f"{first.name}+{second.name}", frame, points)


#: The named variants.  Shift: a quarter of the frame puts the face near one edge (the shared
#: clips frame it in the middle); gains: a camera's exposure step (+-1/3 stop-ish).
VARIANTS: dict[str, Variant] = {
    "half": _scaled(1 / 2),
    "third": _scaled(1 / 3),
    "mirror": Variant("mirror", _mirror_frame, _mirror_points),
    "right": _shifted(0.25, 0.0),
    "corner": _shifted(-0.2, 0.15),
    "bright": _gain(1.25, 20.0),
    "dark": _gain(0.6, 0.0),
    # a small face in dim light: a third of the size, a third of the contrast, lifted off black
    "dim_third": _then(_scaled(1 / 3), _gain(0.3, 8.0)),
}


def _frames(path: Path, count: int | None) -> Iterator[Frame]:
    with Y4MReader(path) as reader:
        for i, f in enumerate(reader):
            if count is not None and i >= count:
                return
            yield f


def load_variant(clip: str, variant: str | None, data: Path,
                 count: int | None = None) -> tuple[list[Frame], np.ndarray]:
    """The frames of ``clip`` (first ``count``) under ``variant`` (None: as is) and its keypoints5.

    Returns the frames and the reference five points, (frames, 5, 2), NaN where the reference has
    no face.
    """
    ref = np.load(data / f"{clip}.landmarks.npz")
    w, h = int(ref["width"]), int(ref["height"])
    k5 = ref["keypoints5"].astype(np.float64)
    frames = list(_frames(data / f"{clip}.y4m", count))
    k5 = k5[:len(frames)]
    if variant is None:
        return frames, k5
    v = VARIANTS[variant]
    return [v.frame(f, w, h) for f in frames], v.points(k5, w, h)


def side_by_side(left: list[Frame], right: list[Frame]) -> list[Frame]:
    """Two clips of the same height side by side (two faces), as long as the shorter."""
    return [Frame(*(np.hstack([a, b]) for a, b in zip(fa.planes, fb.planes))) for fa, fb in zip(left, right)]
