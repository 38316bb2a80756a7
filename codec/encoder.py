"""The encoder: Y4M frames in, a .fcb stream out, one frame in memory at a time.

``encode`` is the API behind ``fc-encode``.  In FREEZE mode it sends the keyframe and one
empty FRAME packet per frame: the baseline every other mode is measured against.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import BinaryIO, Iterable

from codec.bitstream.packets import Keyframe, StreamHeader
from codec.bitstream.syntax import Mode
from codec.bitstream.writer import FcbWriter
from codec.errors import Y4MError
from codec.fileio import atomic_output
from codec.keyframe import DEFAULT_QUALITY, encode_keyframe
from codec.progress import progress_bar
from codec.y4m import Frame, StreamInfo, Y4MReader

MODES = ("freeze",)


@dataclass
class EncodeSummary:
    """What an encode produced: frame count, bytes by component, rate and speed."""

    frames: int
    fps: float
    bytes_by_component: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def total_bytes(self) -> int:
        return sum(self.bytes_by_component.values())

    @property
    def kbps(self) -> float:
        return self.total_bytes * 8 / (self.frames / self.fps) / 1000 if self.frames else 0.0

    def line(self) -> str:
        speed = self.frames / self.seconds if self.seconds > 0 else float("inf")
        return f"{self.frames} frames, {self.total_bytes} bytes, {self.kbps:.2f} kbit/s, {speed:.1f} fps encoding"


def encode(
    source: str | os.PathLike | BinaryIO | Iterable[Frame],
    out: str | os.PathLike,
    *,
    info: StreamInfo | None = None,
    mode: str = "freeze",
    keyframe_quality: int = DEFAULT_QUALITY,
    quiet: bool = True,
) -> EncodeSummary:
    """Encode Y4M input (a path, ``-``, a binary stream, or frames with ``info``) to ``out``.

    ``out`` is a path or ``-``; a path appears only when the stream is complete.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; choose from {', '.join(MODES)}")
    start = time.perf_counter()
    reader = None
    if info is None:
        reader = Y4MReader(source)
        info, frames, total = reader.info, iter(reader), reader.estimated_frames()
    else:
        frames, total = iter(source), None
    try:
        first = next(frames, None)
        if first is None:
            raise Y4MError(f"{getattr(reader, 'name', 'input')}: the input has no complete frame")
        with atomic_output(out) as stream, progress_bar(total, "fc-encode", quiet) as bar:
            writer = FcbWriter(stream)
            writer.header(StreamHeader.for_stream(info, Mode.FREEZE))
            writer.keyframe(Keyframe(0, encode_keyframe(first, keyframe_quality)))
            frame = first
            while frame is not None:
                writer.frame(writer.frames_written)
                bar.update()
                frame = next(frames, None)
            writer.end()
    finally:
        if reader is not None:
            reader.close()
    return EncodeSummary(writer.frames_written, float(info.fps), dict(writer.bytes_by_component), time.perf_counter() - start)
