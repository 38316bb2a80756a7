"""Streaming YUV4MPEG2 (Y4M) reading and writing, one frame in memory at a time.

The codec works on 8-bit 4:2:0 frames.  The reader accepts every 4:2:0 chroma-siting tag
(``C420jpeg``, ``C420paldv``, ``C420mpeg2``, ``C420`` or no tag), and converts 4:4:4, 4:2:2 and
mono input to 4:2:0 with a :class:`Y4MWarning`.  It refuses, with a :class:`codec.errors.Y4MError`
that says why: interlaced input, more than 8 bits per sample, odd, zero or oversized dimensions
(checked before anything is allocated), and a bad magic or header.  A truncated last frame is
reported with a warning and dropped; the complete frames before it are kept.

A path of ``-`` means standard input (reader) or standard output (writer), so the codec sits in
ffmpeg pipes::

    ffmpeg -i talk.mp4 -f yuv4mpegpipe - | fc-encode - talk.fcb
"""

from __future__ import annotations

import os
import warnings
from fractions import Fraction
from typing import BinaryIO, Iterator

import cv2
import numpy as np

from codec.errors import CodecWarning, Y4MError, quoted
from codec.files.atomic import InputFile
from codec.frame import CHROMA_420_SITINGS, MAX_SIDE, Frame, StreamInfo, check_dimensions

MAGIC = b"YUV4MPEG2"
#: Longest accepted stream or frame header line, in bytes.
MAX_HEADER_LINE = 4096

#: Chroma tags read as 8-bit 4:2:0 without conversion (:data:`codec.frame.CHROMA_420_SITINGS`).
#: The siting differs between them; the codec keeps the tag and writes it back out, it does not
#: resample.
CHROMA_420 = tuple(CHROMA_420_SITINGS)
#: Tags converted to 4:2:0 on input (with a warning).
CHROMA_CONVERTED = ("444", "422", "mono")


class Y4MWarning(CodecWarning):
    """Input that was accepted with a change (converted chroma, dropped truncated frame)."""


#: Most digits of a frame side worth reading: six, well past MAX_SIDE's four (leading zeros aside).
MAX_SIDE_DIGITS = 6
def _parse_ratio(token: str, what: str, source: str) -> tuple[int, int]:
    try:
        num, den = token.split(":")
        return int(num), int(den)
    except ValueError:
        raise Y4MError(f"{source}: bad {what} '{quoted(token)}' in the Y4M header") from None


def _read_line(stream: BinaryIO, source: str, what: str) -> tuple[bytes, bool] | None:
    """One header line without its newline and whether it was complete; None at end of stream."""
    line = stream.readline(MAX_HEADER_LINE + 1)
    if not line:
        return None
    if line.endswith(b"\n"):
        return line[:-1], True
    if len(line) > MAX_HEADER_LINE:
        raise Y4MError(f"{source}: {what} is longer than {MAX_HEADER_LINE} bytes")
    return line, False  # a partial line at the end of the stream


def parse_stream_header(line: bytes, source: str = "input") -> tuple[StreamInfo, str]:
    """Parse a ``YUV4MPEG2 ...`` header line into a :class:`StreamInfo` and the input chroma tag."""
    if not line.startswith(MAGIC + b" ") and line != MAGIC:
        raise Y4MError(f"{source}: not a YUV4MPEG2 stream (bad magic)")
    try:
        tokens = line.decode("ascii").split()[1:]
    except UnicodeDecodeError:
        raise Y4MError(f"{source}: the Y4M header is not ASCII") from None
    width = height = None
    fps = None
    aspect = (0, 0)
    chroma = "420jpeg"
    interlace = "p"
    extra = []
    for tok in tokens:
        key, val = tok[0], tok[1:]
        shown = quoted(val)
        if key == "W" or key == "H":
            if not val.isdigit():
                raise Y4MError(f"{source}: bad frame {'width' if key == 'W' else 'height'} '{shown}'")
            if len(val.lstrip("0")) > MAX_SIDE_DIGITS:
                raise Y4MError(f"{source}: frame size '{shown}' exceeds the limit of {MAX_SIDE}x{MAX_SIDE}")
            if key == "W":
                width = int(val)
            else:
                height = int(val)
        elif key == "F":
            num, den = _parse_ratio(val, "frame rate", source)
            if num <= 0 or den <= 0:
                raise Y4MError(f"{source}: frame rate {shown} is not positive")
            fps = Fraction(num, den)
        elif key == "A":
            aspect = _parse_ratio(val, "pixel aspect", source)
            if aspect[0] < 0 or aspect[1] < 0:
                raise Y4MError(f"{source}: pixel aspect {shown} is negative")
        elif key == "I":
            interlace = val
        elif key == "C":
            chroma = val
        elif key == "X":
            extra.append(tok)
        # Unknown keys are ignored, as the format asks of readers.
    if width is None or height is None:
        raise Y4MError(f"{source}: the Y4M header has no frame size (W and H are required)")
    if fps is None:
        raise Y4MError(f"{source}: the Y4M header has no frame rate (F is required)")
    check_dimensions(width, height, source)
    if interlace not in ("p", "?"):
        raise Y4MError(f"{source}: interlaced input (I{quoted(interlace)}) is not supported; deinterlace first")
    if chroma not in CHROMA_420 + CHROMA_CONVERTED:
        if "p" in chroma and chroma.split("p")[-1].isdigit():
            raise Y4MError(f"{source}: {quoted(chroma)} has more than 8 bits per sample; only 8-bit input is supported")
        raise Y4MError(f"{source}: unsupported colour space C{quoted(chroma)}; use 4:2:0 (C420jpeg)")
    out_chroma = chroma if chroma in CHROMA_420 else "420jpeg"
    return StreamInfo(width, height, fps, aspect, out_chroma, extra), chroma


def _plane_shapes(chroma: str, width: int, height: int) -> list[tuple[int, int]]:
    if chroma == "mono":
        return [(height, width)]
    if chroma == "444":
        return [(height, width)] * 3
    if chroma == "422":
        return [(height, width)] + [(height, width // 2)] * 2
    return [(height, width)] + [(height // 2, width // 2)] * 2


class Y4MReader(InputFile):
    """Iterate over the frames of a Y4M file or stream, holding one frame at a time.

    >>> with Y4MReader("clip.y4m") as reader:      # doctest: +SKIP
    ...     for frame in reader:
    ...         print(frame.y.shape)

    ``path`` may be ``-`` for standard input or an open binary file.  ``info`` holds the stream
    parameters; ``frames_read`` counts the complete frames delivered so far.
    """

    def __init__(self, path: str | os.PathLike | BinaryIO):
        super().__init__(path, Y4MError)
        try:
            got = _read_line(self._stream, self.name, "the stream header")
            if got is None:
                raise Y4MError(f"{self.name}: empty input, not a YUV4MPEG2 stream")
            self.info, self.input_chroma = parse_stream_header(got[0], self.name)
        except BaseException:
            self.close()
            raise
        if self.input_chroma in CHROMA_CONVERTED:
            warnings.warn(f"{self.name}: converting C{self.input_chroma} input to 4:2:0", Y4MWarning, stacklevel=2)
        self._shapes = _plane_shapes(self.input_chroma, self.info.width, self.info.height)
        self._frame_size = sum(h * w for h, w in self._shapes)
        self.frames_read = 0

    def estimated_frames(self) -> int | None:
        """Frame count from the file size for a regular file (for progress bars), else None."""
        try:
            st = os.fstat(self._stream.fileno())
        except (OSError, AttributeError, ValueError):
            return None
        if not os.path.isfile(self.name) or st.st_size <= 0:
            return None
        return int(st.st_size // (self._frame_size + 6))

    def __iter__(self) -> Iterator[Frame]:
        while True:
            frame = self.read_frame()
            if frame is None:
                return
            yield frame

    def read_frame(self) -> Frame | None:
        """The next frame, or None at the end of the stream (a truncated frame is dropped)."""
        got = _read_line(self._stream, self.name, "a frame header")
        if got is None:
            return None
        line, complete = got
        if not complete and (b"FRAME".startswith(line) or line.startswith(b"FRAME")):
            self._warn_truncated()
            return None
        if not line.startswith(b"FRAME"):
            raise Y4MError(f"{self.name}: frame {self.frames_read}: expected a FRAME header")
        data = self._stream.read(self._frame_size)
        if len(data) < self._frame_size:
            self._warn_truncated()
            return None
        planes = []
        pos = 0
        for h, w in self._shapes:
            planes.append(np.frombuffer(data, np.uint8, h * w, pos).reshape(h, w))
            pos += h * w
        self.frames_read += 1
        return self._to_420(planes)

    def _warn_truncated(self) -> None:
        warnings.warn(
            f"{self.name}: the last frame (frame {self.frames_read}) is truncated and was dropped; "
            f"{self.frames_read} complete frames kept",
            Y4MWarning,
            stacklevel=3,
        )

    def _to_420(self, planes: list[np.ndarray]) -> Frame:
        h2, w2 = self.info.height // 2, self.info.width // 2
        if self.input_chroma == "mono":
            grey = np.full((h2, w2), 128, np.uint8)
            return Frame(planes[0], grey, grey.copy())
        if self.input_chroma in ("444", "422"):
            u, v = (cv2.resize(p, (w2, h2), interpolation=cv2.INTER_AREA) for p in planes[1:])
            return Frame(planes[0], u, v)
        return Frame(*planes)



def format_stream_header(info: StreamInfo) -> bytes:
    """The ``YUV4MPEG2 ...`` header line (with newline) for ``info``."""
    tokens = [
        "YUV4MPEG2",
        f"W{info.width}",
        f"H{info.height}",
        f"F{info.fps.numerator}:{info.fps.denominator}",
        "Ip",
        f"A{info.aspect[0]}:{info.aspect[1]}",
        f"C{info.chroma}",
        *info.extra,
    ]
    return (" ".join(tokens) + "\n").encode("ascii")


class Y4MWriter:
    """Write 4:2:0 frames as Y4M to a binary stream (``-`` is standard output).

    The writer writes straight to the stream it is given; use :func:`codec.files.atomic.atomic_output`
    to get a file that appears only when complete.
    """

    def __init__(self, stream: BinaryIO, info: StreamInfo):
        self._stream = stream
        self.info = info
        self._stream.write(format_stream_header(info))
        self.frames_written = 0

    def write(self, frame: Frame) -> None:
        h, w = self.info.height, self.info.width
        if frame.y.shape != (h, w) or frame.u.shape != (h // 2, w // 2) or frame.v.shape != (h // 2, w // 2):
            raise ValueError(f"frame planes {frame.y.shape}/{frame.u.shape} do not match {w}x{h} 4:2:0")
        self._stream.write(b"FRAME\n")
        for plane in frame.planes:
            self._stream.write(np.ascontiguousarray(plane, dtype=np.uint8).tobytes())
        self.frames_written += 1
