"""The picture types every part of the codec shares, apart from any file format.

:class:`Frame` is one 8-bit 4:2:0 picture, :class:`StreamInfo` the stream-level parameters kept
from input to output (size, frame rate, pixel aspect, chroma tag).  The frame-size limits and the
bit-rate formula live here too, so the Y4M reader, the bitstream and the reports agree on them,
and so does the table of 4:2:0 chroma sitings that the Y4M reader, the .fcb header and the
renderer share.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from codec.errors import Y4MError

__all__ = ["Frame", "StreamInfo", "MAX_SIDE", "CHROMA_420_SITINGS", "check_dimensions", "kbit_per_s"]

#: Largest accepted frame side, in pixels (checked before allocating a frame buffer).  4096
#: covers 4K UHD and DCI 4K, far above a talking head; it bounds what a hostile header can
#: make the reader allocate (4096 x 4096 x 1.5 = 24 MiB per frame).
MAX_SIDE = 4096

#: The YUV4MPEG2 4:2:0 chroma tags (without their ``C``), in the order of the .fcb HEADER's
#: chroma_siting codes (spec §3, :class:`codec.bitstream.syntax.ChromaSiting`), each with the luma
#: position (x, y) of chroma sample (0, 0) where one position holds for both chroma planes.  A
#: sample (i, j) then lies at luma (2i + x, 2j + y).  The codec keeps the tag from input to output;
#: only the renderer uses the positions.
CHROMA_420_SITINGS: dict[str, tuple[float, float] | None] = {
    "420jpeg": (0.5, 0.5),  # centred between 2x2 luma samples, as JPEG and MPEG-1: the Y4M default
    "420paldv": None,  # PAL DV: Cr sited on the even luma rows, Cb on the odd ones: no single position
    "420mpeg2": (0.0, 0.5),  # on the even luma columns, between two rows, as MPEG-2
    "420": (0.5, 0.5),  # siting not given: read as the Y4M default, centred
}


@dataclass
class Frame:
    """One 4:2:0 frame: ``y`` is (H, W) uint8, ``u`` and ``v`` are (H/2, W/2) uint8."""

    y: np.ndarray
    u: np.ndarray
    v: np.ndarray

    @property
    def planes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.y, self.u, self.v


@dataclass
class StreamInfo:
    """The stream-level parameters of a Y4M header, as kept through the codec.

    ``chroma`` is the 4:2:0 tag written on output (``420jpeg`` when the input was converted or
    had none).  ``aspect`` of 0:0 means unknown, as in the Y4M convention.
    """

    width: int
    height: int
    fps: Fraction
    aspect: tuple[int, int] = (0, 0)
    chroma: str = "420jpeg"
    extra: list[str] = field(default_factory=list)


def check_dimensions(width: int, height: int, source: str = "input") -> None:
    """Raise :class:`Y4MError` unless ``width`` x ``height`` is a size the codec accepts."""
    if width <= 0 or height <= 0:
        raise Y4MError(f"{source}: frame size {width}x{height} is empty")
    if width > MAX_SIDE or height > MAX_SIDE:
        raise Y4MError(f"{source}: frame size {width}x{height} exceeds the limit of {MAX_SIDE}x{MAX_SIDE}")
    if width % 2 or height % 2:
        raise Y4MError(f"{source}: frame size {width}x{height} is odd; 4:2:0 needs even width and height")


def kbit_per_s(nbytes: float, frames: int, fps: float | Fraction) -> float:
    """Rate in kbit/s of ``nbytes`` spread over ``frames`` frames at ``fps`` (0 for no frames).

    The duration is ``frames / fps``: every report, summary and comparison uses this one formula.
    """
    return nbytes * 8 / (frames / float(fps)) / 1000 if frames else 0.0
