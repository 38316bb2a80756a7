"""Per-frame quality of a decoded clip against its reference: the one measurement loop behind
fc-report (:func:`codec.eval.report.measure`) and the peer comparison.

Each frame gives PSNR of Y, U and V, SSIM of Y (:mod:`codec.eval.metrics`) and, with a face box
``(x0, y0, x1, y1)`` (end-exclusive), PSNR of Y inside it. Means are arithmetic means of the
per-frame values, as x264 reports them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from codec.errors import CodecError
from codec.eval.metrics import mse, psnr_from_mse, ssim
from codec.frame import Frame

__all__ = ["FrameComparison", "check_box", "compare_frames"]

Box = tuple[int, int, int, int]


@dataclass
class FrameComparison:
    """The per-frame rows of a comparison and what was left over.

    ``rows`` hold ``psnr_y``, ``psnr_u``, ``psnr_v``, ``ssim_y`` and, with a box,
    ``face_psnr_y``; ``mse_y_sum`` is the sum of the frames' Y mean squared errors; ``longer``
    names the side that had frames left when the other ended (``"reference"`` or
    ``"decoded clip"``), None when both ended together.
    """

    rows: list[dict] = field(default_factory=list)
    mse_y_sum: float = 0.0
    longer: str | None = None

    def mean(self, key: str) -> float:
        """The mean over the frames of one row key."""
        return float(np.mean([r[key] for r in self.rows]))


def check_box(box: Box, width: int, height: int) -> None:
    """Raise :class:`CodecError` unless ``box`` is a non-empty box inside a ``width`` x ``height`` frame."""
    x0, y0, x1, y1 = box
    if not (0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height):
        raise CodecError(f"face box {box} is not inside the {width}x{height} frame")


def frame_row(a: Frame, b: Frame, box: Box | None) -> tuple[dict, float]:
    """The quality row of decoded frame ``b`` against reference ``a``, and its Y mean squared error."""
    errs = [mse(p, q) for p, q in zip(a.planes, b.planes)]
    row = {
        "psnr_y": psnr_from_mse(errs[0]),
        "psnr_u": psnr_from_mse(errs[1]),
        "psnr_v": psnr_from_mse(errs[2]),
        "ssim_y": ssim(a.y, b.y),
    }
    if box is not None:
        x0, y0, x1, y1 = box
        row["face_psnr_y"] = psnr_from_mse(mse(a.y[y0:y1, x0:x1], b.y[y0:y1, x0:x1]))
    return row, errs[0]


def compare_frames(reference: Iterable[Frame], decoded: Iterable[Frame], box: Box | None = None) -> FrameComparison:
    """Measure ``decoded`` against ``reference`` frame by frame, up to the shorter of the two."""
    out = FrameComparison()
    ref_it, dec_it = iter(reference), iter(decoded)
    while True:
        a = next(ref_it, None)
        b = next(dec_it, None)
        if a is None or b is None:
            if a is not None or b is not None:
                out.longer = "reference" if a is not None else "decoded clip"
            return out
        row, err_y = frame_row(a, b, box)
        out.rows.append(row)
        out.mse_y_sum += err_y
