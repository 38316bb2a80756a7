"""Variants of the shared clips, made on the fly, with their reference landmarks moved alike.

A tracker tuned on three clips must be measured on faces it was not tuned on.  These variants
make new framings of the shared clips: smaller faces (scaled by 1/2 and 1/3) and larger ones
(2 and 640/176, QCIF brought to VGA width), a mirrored face,
a face off-centre (the frame shifted, its edge replicated), brighter and darker pictures, an
open smile with teeth showing painted on the reference mouth (:func:`open_mouth`), and two clips
side by side (two faces).  Each transform applies to the frames (:class:`Frame`) and
to the reference landmarks (float64 (..., 2) arrays of (x, y) pixels, pixel centres at integer
coordinates) so NME can be measured on the variant exactly as on the clip.

Mirroring swaps the subject's right and left: the five points are reordered (right eye <-> left
eye, right mouth corner <-> left mouth corner) so the reference still names the subject's
features in the codec's order.  Nothing is written to disk.

    frames, ref5 = load_variant("akiyo_cif_60f", "half", data_dir)
    frames, ref5 = load_variant("suzie_qcif_120f", "smile+mirror", data_dir)   # one, then the other
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import reduce
from pathlib import Path
from typing import Callable, Iterator

import cv2
import numpy as np

from codec.files.y4m import Y4MReader
from codec.frame import Frame

__all__ = ["SMILE", "VARIANTS", "Variant", "load_variant", "open_mouth", "side_by_side", "variant_names",
           "variant_points"]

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
    # larger faces: twice the size, and QCIF brought to 640 px wide (faces of 80-130 px iod)
    "double": _scaled(2),
    "vga": _scaled(640 / 176),
    "third": _scaled(1 / 3),
    "mirror": Variant("mirror", _mirror_frame, _mirror_points),
    "right": _shifted(0.25, 0.0),
    "corner": _shifted(-0.2, 0.15),
    "bright": _gain(1.25, 20.0),
    "dark": _gain(0.6, 0.0),
    # a small face in dim light: a third of the size, a third of the contrast, lifted off black
    "dim_third": _then(_scaled(1 / 3), _gain(0.3, 8.0)),
}


#: The variant that paints an open smile on each frame's reference mouth (:func:`open_mouth`); it
#: needs the frame's five points, so it is not a :class:`Variant` but may be chained with them.
SMILE = "smile"
#: The open smile's shape, iod: the opening reaches this far above and below the corners' line
#: at its middle (an open smile shows 0.2-0.3 iod of teeth and mouth) ...
SMILE_UP, SMILE_DOWN = 0.06, 0.20
#: ... whose middle sags this much below the corners (the corners of a smile are raised) ...
SMILE_BOW = 0.05
#: ... the upper teeth fill this share of the opening from the top, the dark mouth the rest ...
SMILE_TEETH = 0.6
#: ... with a gap between two teeth every this much, and the lips' inner edge this wide.
SMILE_TOOTH, SMILE_LIP = 0.12, 0.03


def open_mouth(frame: Frame, points5: np.ndarray) -> Frame:
    """The frame with an open smile painted between its reference mouth corners ``points5[3:5]``:
    an almond-shaped opening whose ends are the corners, upper teeth (bright, with dark gaps)
    over the dark inside of the mouth, edged by the lips' dark inner line.  The corners stay
    where the lips meet, so the reference five points hold.  A frame without a face (NaN
    points) is returned as it is."""
    p = np.asarray(points5, np.float64)
    if not np.isfinite(p).all():
        return frame
    iod = float(np.linalg.norm(p[1] - p[0]))
    c0, c1 = p[3], p[4]
    across = (c1 - c0) / max(float(np.linalg.norm(c1 - c0)), 1e-6)
    down = np.array([-across[1], across[0]]) * (1 if across[0] >= 0 else -1)
    t = np.linspace(0.0, 1.0, 41)[:, None]
    bulge = np.sin(np.pi * t) ** 0.7
    middle = c0 + t * (c1 - c0) + down * SMILE_BOW * iod * np.sin(np.pi * t)
    upper, lower = middle - down * SMILE_UP * iod * bulge, middle + down * SMILE_DOWN * iod * bulge
    teeth_edge = upper + (lower - upper) * SMILE_TEETH

    y = frame.y.copy()
    skin = float(np.median(frame.y[int(max(0, c0[1] - 0.3 * iod)):int(c0[1] + 0.3 * iod) + 1,
                                   int(max(0, min(c0[0], c1[0]))):int(max(c0[0], c1[0])) + 1]))
    opening = np.zeros(y.shape, np.uint8)
    cv2.fillPoly(opening, [np.round(np.vstack([upper, lower[::-1]]) * 16).astype(np.int32)], 255, cv2.LINE_AA, 4)
    teeth = np.zeros(y.shape, np.uint8)
    cv2.fillPoly(teeth, [np.round(np.vstack([upper, teeth_edge[::-1]]) * 16).astype(np.int32)], 255, cv2.LINE_AA, 4)
    painted = np.where(teeth > 0, min(235.0, skin + 70.0), 25.0).astype(np.float32)
    # gaps between the teeth: short dark strokes across the teeth, every SMILE_TOOTH iod
    width = float(np.linalg.norm(c1 - c0))
    for k in range(1, int(width / (SMILE_TOOTH * iod)) + 1):
        j = int(round(40 * k * SMILE_TOOTH * iod / width))
        if 0 < j < 40:
            a, b = np.round(upper[j] * 16).astype(int), np.round(teeth_edge[j] * 16).astype(int)
            cv2.line(painted, tuple(a), tuple(b), 0.6 * skin, 1, cv2.LINE_AA, 4)
    lip = max(1, int(round(SMILE_LIP * iod)))
    cv2.polylines(painted, [np.round(np.vstack([upper, lower[::-1]]) * 16).astype(np.int32)], True,
                  0.55 * skin, lip, cv2.LINE_AA, 4)
    alpha = cv2.GaussianBlur(opening.astype(np.float32) / 255, (0, 0), max(0.5, 0.02 * iod))
    y = np.clip(y * (1 - alpha) + painted * alpha, 0, 255).astype(np.uint8)
    # the chroma of teeth and mouth: neutral teeth, a reddish inside
    a2 = cv2.resize(alpha, (frame.u.shape[1], frame.u.shape[0]), interpolation=cv2.INTER_AREA)
    t2 = cv2.resize(teeth.astype(np.float32) / 255, (frame.u.shape[1], frame.u.shape[0]), interpolation=cv2.INTER_AREA)
    u = frame.u * (1 - a2) + 128.0 * a2
    v = frame.v * (1 - a2) + (128.0 * t2 + 150.0 * (1 - t2)) * a2
    return Frame(y, np.clip(u, 0, 255).astype(np.uint8), np.clip(v, 0, 255).astype(np.uint8))


def variant_names() -> list[str]:
    """The variants' names :func:`load_variant` takes (chained with ``+``: ``smile+mirror``)."""
    return [*VARIANTS, SMILE]


def _frames(path: Path, count: int | None) -> Iterator[Frame]:
    with Y4MReader(path) as reader:
        for i, f in enumerate(reader):
            if count is not None and i >= count:
                return
            yield f


def load_variant(clip: str, variant: str | None, data: Path,
                 count: int | None = None) -> tuple[list[Frame], np.ndarray]:
    """The frames of ``clip`` (first ``count``) under ``variant`` (None: as is) and its keypoints5.

    ``variant`` names one of :func:`variant_names`, or several joined by ``+``, applied left to
    right (``smile+half``: the smile painted, then the picture halved).  Returns the frames and the
    reference five points, (frames, 5, 2), NaN where the reference has no face.
    """
    ref = np.load(data / f"{clip}.landmarks.npz")
    w, h = int(ref["width"]), int(ref["height"])
    k5 = ref["keypoints5"].astype(np.float64)
    frames = list(_frames(data / f"{clip}.y4m", count))
    k5 = k5[:len(frames)]
    for name in _names(variant):
        if name == SMILE:
            frames = [open_mouth(f, p) for f, p in zip(frames, k5)]
        else:
            frames, k5 = [VARIANTS[name].frame(f, w, h) for f in frames], VARIANTS[name].points(k5, w, h)
            h, w = frames[0].y.shape if frames else (h, w)
    return frames, k5


def _names(variant: str | None) -> list[str]:
    names = variant.split("+") if variant else []
    unknown = [n for n in names if n not in variant_names()]
    if unknown:
        raise ValueError(f"unknown variant {unknown[0]!r}; the variants are {', '.join(variant_names())}")
    return names


def variant_points(variant: str | None, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Points (..., 2) of a ``width`` x ``height`` clip where ``variant`` (as :func:`load_variant`
    takes it) puts them; the smile moves none."""
    chain = [VARIANTS[n] for n in _names(variant) if n != SMILE]
    return reduce(_then, chain).points(points, width, height) if chain else points


def side_by_side(left: list[Frame], right: list[Frame]) -> list[Frame]:
    """Two clips of the same height side by side (two faces), as long as the shorter."""
    return [Frame(*(np.hstack([a, b]) for a, b in zip(fa.planes, fb.planes))) for fa, fb in zip(left, right)]
