"""Per-frame quality of a decoded clip against its reference: the one measurement loop behind
fc-report (:func:`codec.report.report.measure`) and the peer comparison.

Each frame gives PSNR of Y, U and V, SSIM of Y (:mod:`codec.metrics`) and, with a face box
``(x0, y0, x1, y1)`` (end-exclusive), PSNR of Y inside it. ``perceptual`` adds MS-SSIM of Y on
the frame and in the box, and PSNR of U and V in the box (the box's chroma samples: halved,
rounded outwards); ``vmaf`` adds VMAF (:mod:`codec.report.vmaf`) on the frame and in the box,
over the clip. Means are arithmetic means of the per-frame values, as x264 reports them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from codec.errors import CodecError
from codec.frame import Frame
from codec.metrics import ms_ssim, mse, psnr_from_mse, ssim

__all__ = ["FrameComparison", "check_box", "chroma_box", "compare_frames"]

Box = tuple[int, int, int, int]


@dataclass
class FrameComparison:
    """The per-frame rows of a comparison, the clip's VMAF and what was left over.

    ``rows`` hold ``psnr_y``, ``psnr_u``, ``psnr_v``, ``ssim_y``; with a box ``face_psnr_y``;
    when perceptual also ``msssim_y`` and, with a box, ``face_msssim_y``, ``face_psnr_u`` and
    ``face_psnr_v``. ``mse_y_sum`` is the sum of the frames' Y mean squared errors; ``vmaf`` and
    ``face_vmaf`` the clip's VMAF (None when not measured); ``longer`` names the side that had
    frames left when the other ended (``"reference"`` or ``"decoded clip"``), None when both
    ended together.
    """

    rows: list[dict] = field(default_factory=list)
    mse_y_sum: float = 0.0
    vmaf: float | None = None
    face_vmaf: float | None = None
    longer: str | None = None

    def mean(self, key: str) -> float:
        """The mean over the frames of one row key."""
        return float(np.mean([r[key] for r in self.rows]))

    def perceptual_means(self) -> dict:
        """The means of the perceptual measures and chroma in the box, and the VMAFs (None where
        not measured)."""
        keys = ("msssim_y", "face_msssim_y", "face_psnr_u", "face_psnr_v")
        out = {k: self.mean(k) if self.rows and k in self.rows[0] else None for k in keys}
        return {**out, "vmaf": self.vmaf, "face_vmaf": self.face_vmaf}


def check_box(box: Box, width: int, height: int) -> None:
    """Raise :class:`CodecError` unless ``box`` is a non-empty box inside a ``width`` x ``height`` frame."""
    x0, y0, x1, y1 = box
    if not (0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height):
        raise CodecError(f"face box {box} is not inside the {width}x{height} frame")


def chroma_box(box: Box) -> Box:
    """The 4:2:0 chroma samples that cover a luma box: halved, rounded outwards."""
    x0, y0, x1, y1 = box
    return x0 // 2, y0 // 2, (x1 + 1) // 2, (y1 + 1) // 2


def _crop(plane: np.ndarray, box: Box) -> np.ndarray:
    x0, y0, x1, y1 = box
    return plane[y0:y1, x0:x1]


def frame_row(a: Frame, b: Frame, box: Box | None, perceptual: bool = False) -> tuple[dict, float]:
    """The quality row of decoded frame ``b`` against reference ``a``, and its Y mean squared error."""
    errs = [mse(p, q) for p, q in zip(a.planes, b.planes)]
    row = {
        "psnr_y": psnr_from_mse(errs[0]),
        "psnr_u": psnr_from_mse(errs[1]),
        "psnr_v": psnr_from_mse(errs[2]),
        "ssim_y": ssim(a.y, b.y),
    }
    if box is not None:
        row["face_psnr_y"] = psnr_from_mse(mse(_crop(a.y, box), _crop(b.y, box)))
    if perceptual:
        row["msssim_y"] = ms_ssim(a.y, b.y)
        if box is not None:
            row["face_msssim_y"] = ms_ssim(_crop(a.y, box), _crop(b.y, box))
            cbox = chroma_box(box)
            row["face_psnr_u"] = psnr_from_mse(mse(_crop(a.u, cbox), _crop(b.u, cbox)))
            row["face_psnr_v"] = psnr_from_mse(mse(_crop(a.v, cbox), _crop(b.v, cbox)))
    return row, errs[0]


def compare_frames(reference: Iterable[Frame], decoded: Iterable[Frame], box: Box | None = None,
                   perceptual: bool = False, vmaf: bool = False) -> FrameComparison:
    """Measure ``decoded`` against ``reference`` frame by frame, up to the shorter of the two."""
    out = FrameComparison()
    vmaf_frame = vmaf_face = None
    if vmaf:
        from codec.report.vmaf import VmafAccumulator

        vmaf_frame = VmafAccumulator()
        vmaf_face = VmafAccumulator() if box is not None else None
    ref_it, dec_it = iter(reference), iter(decoded)
    while True:
        a = next(ref_it, None)
        b = next(dec_it, None)
        if a is None or b is None:
            if a is not None or b is not None:
                out.longer = "reference" if a is not None else "decoded clip"
            break
        row, err_y = frame_row(a, b, box, perceptual)
        out.rows.append(row)
        out.mse_y_sum += err_y
        if vmaf_frame is not None:
            vmaf_frame.add(a.y, b.y)
        if vmaf_face is not None:
            vmaf_face.add(_crop(a.y, box), _crop(b.y, box))
    if vmaf_frame is not None:
        out.vmaf = vmaf_frame.score()
    if vmaf_face is not None:
        out.face_vmaf = vmaf_face.score()
    return out
