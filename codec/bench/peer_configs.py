"""The knobs a user of a waveform codec has besides its CRF: frame rate and picture size.

A configuration keeps every ``fps_divisor``-th frame of the source (frames 0, d, 2d, ...; ffmpeg's
``framestep``, which also divides the frame rate the encoder is told) and scales the picture to
1/``scale_divisor`` of its width and height (bicubic, rounded down to even sides for 4:2:0).
The decode is brought back to the source for measurement: scaled to the source's size (bicubic)
and each decoded frame repeated ``fps_divisor`` times, up to the source's frame count; its rate
is its bytes over the source's duration.

A configuration is *conversational* when it keeps at least :data:`CALL_MIN_FPS` frames a second
and at least half the source's width and height: below that, lips and gaze are lost, and a
44x36 picture is not a video call.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Iterable, Iterator

from codec.frame import Frame

__all__ = [
    "CALL_MIN_FPS", "CALL_MAX_SCALE_DIVISOR", "FPS_DIVISORS", "SCALE_DIVISORS", "Config", "repeat_frames",
]

#: Frame-rate divisors swept: 30 fps becomes 30, 15, 10, 7.5, 5 and 2.5 fps.
FPS_DIVISORS = (1, 2, 3, 4, 6, 12)
#: Picture-size divisors swept (width and height each): full, half and quarter size.
SCALE_DIVISORS = (1, 2, 4)
#: The least frame rate of a video call (lip movement and gaze are lost below it), in frames/s.
CALL_MIN_FPS = 10.0
#: The largest size divisor of a video call: half the source's width and height.
CALL_MAX_SCALE_DIVISOR = 2
#: The bicubic scaler of every resize, at both ends.
SCALER = "flags=bicubic"


@dataclass(frozen=True)
class Config:
    """One frame-rate divisor and size divisor, for a source of ``width`` x ``height`` at ``fps``."""

    fps_divisor: int
    scale_divisor: int
    width: int
    height: int
    fps: Fraction

    @property
    def coded_size(self) -> tuple[int, int]:
        """Width and height the encoder sees."""
        return (self.width // self.scale_divisor) & ~1, (self.height // self.scale_divisor) & ~1

    @property
    def coded_fps(self) -> float:
        return float(self.fps) / self.fps_divisor

    @property
    def full(self) -> bool:
        """Whether this is the source's own rate and size."""
        return self.fps_divisor == 1 and self.scale_divisor == 1

    @property
    def conversational(self) -> bool:
        return self.coded_fps >= CALL_MIN_FPS and self.scale_divisor <= CALL_MAX_SCALE_DIVISOR

    def coded_frames(self, frames: int) -> int:
        """How many of ``frames`` source frames are encoded."""
        return -(-frames // self.fps_divisor)

    def encode_filter(self) -> str | None:
        """The ffmpeg ``-vf`` chain before the encoder (None at the source's rate and size)."""
        steps = []
        if self.fps_divisor > 1:
            steps.append(f"framestep={self.fps_divisor}")
        if self.scale_divisor > 1:
            w, h = self.coded_size
            steps.append(f"scale={w}:{h}:{SCALER}")
        return ",".join(steps) or None

    def decode_filter(self) -> str | None:
        """The ffmpeg ``-vf`` chain after the decoder: back to the source's size."""
        return f"scale={self.width}:{self.height}:{SCALER}" if self.scale_divisor > 1 else None

    def label(self) -> str:
        """``5 fps 88x72``: the coded frame rate and size."""
        w, h = self.coded_size
        return f"{self.coded_fps:.3g} fps {w}x{h}"

    def params(self) -> dict:
        return {"fps_divisor": self.fps_divisor, "scale": 1 / self.scale_divisor}

    def tag(self) -> str:
        """A file-name part: ``d6s2``."""
        return f"d{self.fps_divisor}s{self.scale_divisor}"


def repeat_frames(decoded: Iterable[Frame], times: int, frames: int) -> Iterator[Frame]:
    """Each decoded frame ``times`` times over, up to ``frames`` frames: the frame-rate bring-back."""
    n = 0
    for frame in decoded:
        for _ in range(times):
            if n == frames:
                return
            yield frame
            n += 1
