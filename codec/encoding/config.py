"""The encoder's configuration: a mode and the options it takes, checked once.

``fc-encode``'s flags, :func:`codec.encode`'s keywords and the comparison's sweep all build an
:class:`EncoderConfig`; it refuses an option that its mode does not use (a ``--rate`` in model
mode, a ``--keyframe-quality`` in appearance mode, whose keyframe is its base layer's first
picture) and a value out of range, with one :class:`ConfigError`, and resolves what depends on
the stream (the default rate, the group length, the level interval).  Rates are given in
kbit/s, the user's unit, and become bits per second once, in :meth:`EncoderConfig.target_bit_rate`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from codec.bitstream.params import Quantiser
from codec.bitstream.syntax import MAX_GROUP_FRAMES
from codec.encoding.pictures import DEFAULT_QUALITY
from codec.encoding.pose_search import DEFAULT_ROUNDS
from codec.errors import CodecError
from codec.frame import StreamInfo

__all__ = ["MODES", "MODE_OPTIONS", "ConfigError", "EncoderConfig", "quantiser_for_quality"]

MODES = ("appearance", "model", "freeze")
#: The options of each mode (:class:`EncoderConfig`'s fields besides ``mode``).
MODE_OPTIONS = {
    "appearance": ("rate", "recovery_period", "quality", "intra_period", "frames_per_packet", "init", "face",
                   "search_rounds"),
    "model": ("keyframe_quality", "quality", "intra_period", "frames_per_packet", "level_interval", "init", "face",
              "search_rounds"),
    "freeze": ("keyframe_quality", "frames_per_packet"),
}
#: Default target rate of appearance mode, in bits per luma pixel per frame: 4 kbit/s for QCIF
#: (176 x 144) at 30 fps, in proportion for larger pictures and higher frame rates
#: (docs/appearance.md).
DEFAULT_RATE_BITS_PER_PIXEL = 4000 / (176 * 144 * 30)
#: Highest target rate, kbit/s (100 Mbit/s): a bound on what is asked, far above what the base
#: layer's finest pictures take at 15 a second.
MAX_RATE_KBPS = 100_000
#: Default parameter quality (0-100, :func:`quantiser_for_quality`): 24 mrad, 1.5 px and 3 px
#: steps.  The hysteresis and the pose search choose the levels, so coarse steps cost the face
#: little (docs/experiments.md).
DEFAULT_PARAM_QUALITY = 25
#: Default distance between intra-coded frames: after a lost packet the inter prediction is
#: wrong until the next intra frame (docs/failure.md measures 10 against 20).
DEFAULT_INTRA_PERIOD = 10
#: Default length of a FRAME packet's group, in milliseconds of frames (6 at 30 fps): grouping
#: saves each packet's framing and padding, and a lost packet still costs under 1 dB.
PACKET_MS = 200
#: Default time between the frames that carry levels in model mode, ms (3 frames at 25-30 fps):
#: the decoder interpolates the frames between (spec §5.1), and a group waits for its last
#: frame anyway, so this adds no delay; the fastest shared head strays from the straight line by
#: less than a quantiser step over 100 ms (docs/experiments.md).
LEVEL_MS = 100
#: Time between the base layer's recovery points (spec §4.4) where the base layer codes
#: half-size pictures, as at the default rate of QCIF and every rate under 5 kbit/s at 30 fps:
#: after a lost BASE packet the base layer begins again at the next one.  They cut what 10 % of
#: packets lost costs from 2.9 to 0.6 dB on suzie at no clean cost.  Full-size pictures have
#: none unless asked for: there one a second costs 1.0 dB clean on akiyo_cif_300f and still
#: leaves 4.1 dB lost at 10 % loss (docs/failure.md).
RECOVERY_PERIOD_S = 0.25
#: Encoder-side hysteresis of the parameter quantiser, in steps
#: (:func:`codec.encoding.param_coding.hold_levels`).
DEFAULT_HYSTERESIS = 0.5


class ConfigError(CodecError, ValueError):
    """An encoder option out of range, or one its mode does not take."""


def quantiser_for_quality(quality: int) -> Quantiser:
    """Quantiser steps for ``--quality`` 0-100: each 25 points halve every step.

    At 50: pose angles 12 mrad, translations 0.75 px, contour coefficients 1.5 px.
    """
    if not 0 <= quality <= 100:
        raise ConfigError(f"quality {quality} is outside 0-100")
    f = 2.0 ** (-(quality - 50) / 25.0)
    return Quantiser(
        angle_step_urad=min(65535, max(1, round(12000 * f))),
        translation_step_mpx=min(65535, max(1, round(750 * f))),
        contour_step_mpx=min(65535, max(1, round(1500 * f))),
    )


def _check_range(name: str, value, lo, hi=None) -> None:
    if value is not None and (value < lo or (hi is not None and value > hi)):
        raise ConfigError(f"{name} {value} is outside {lo}-{hi if hi is not None else 'any'}")


@dataclass(frozen=True)
class EncoderConfig:
    """One encode's settings (``fc-encode --help`` says what each does).

    ``rate``: appearance mode's target in kbit/s, keyframes included (None: in proportion to
    the stream's pixels, :data:`DEFAULT_RATE_BITS_PER_PIXEL`).  ``recovery_period``: seconds
    between the base layer's recovery points (0: none, a lost base picture then costs the base
    layer until the next keyframe; None: :data:`RECOVERY_PERIOD_S` for half-size base pictures
    and none for full-size ones, :meth:`recovery_seconds`).  ``frames_per_packet`` and
    ``level_interval``: None for :data:`PACKET_MS` and :data:`LEVEL_MS` of frames.
    ``search_rounds``: the pose search by synthesis, at most that many quantiser-step moves a
    frame (None: code the tracked pose as measured).  ``init``: hand-given initial points
    (:func:`codec.analysis.init_file.load_init`); ``face``: which detected face (0: the largest).
    """

    mode: str = "appearance"
    rate: float | None = None
    recovery_period: float | None = None
    keyframe_quality: int = DEFAULT_QUALITY
    quality: int = DEFAULT_PARAM_QUALITY
    intra_period: int = DEFAULT_INTRA_PERIOD
    frames_per_packet: int | None = None
    level_interval: int | None = None
    init: dict | None = None
    face: int = 0
    search_rounds: int | None = DEFAULT_ROUNDS

    def __post_init__(self):
        if self.mode not in MODES:
            raise ConfigError(f"unknown mode {self.mode!r}; choose from {', '.join(MODES)}")
        for f in fields(self):
            if f.name != "mode" and f.name not in MODE_OPTIONS[self.mode] and getattr(self, f.name) != f.default:
                takers = " and ".join(m for m in MODES if f.name in MODE_OPTIONS[m])
                raise ConfigError(f"{f.name.replace('_', ' ')} is an option of {takers} mode, not of {self.mode} mode")
        if self.rate is not None and not self.rate > 0:
            raise ConfigError(f"target rate {self.rate:g} kbit/s must be positive")
        _check_range("target rate (kbit/s)", self.rate, 0, MAX_RATE_KBPS)
        if self.recovery_period is not None and not self.recovery_period >= 0:
            raise ConfigError(f"recovery period {self.recovery_period:g} s is negative (0: no recovery points)")
        _check_range("keyframe quality", self.keyframe_quality, 1, 100)
        _check_range("quality", self.quality, 0, 100)
        _check_range("intra period", self.intra_period, 1)
        _check_range("frames per packet", self.frames_per_packet, 1, MAX_GROUP_FRAMES)
        _check_range("level interval", self.level_interval, 1, MAX_GROUP_FRAMES)
        _check_range("face", self.face, 0)
        _check_range("pose search rounds", self.search_rounds, 0)

    @classmethod
    def options_of(cls, mode: str) -> dict:
        """The defaults of the options ``mode`` takes."""
        return {f.name: f.default for f in fields(cls) if f.name in MODE_OPTIONS[mode]}

    @property
    def tracks_face(self) -> bool:
        """Whether the encoder tracks a face (and can write a trace and an overlay)."""
        return self.mode != "freeze"

    @property
    def quantiser(self) -> Quantiser:
        return quantiser_for_quality(self.quality)

    def packet_frames(self, fps: float) -> int:
        """Frames per FRAME packet: ``frames_per_packet``, or :data:`PACKET_MS` of frames."""
        if self.frames_per_packet is not None:
            return self.frames_per_packet
        return int(min(MAX_GROUP_FRAMES, max(1, round(fps * PACKET_MS / 1000))))

    def levels_every(self, fps: float) -> int:
        """Frames from one frame that carries levels to the next: 1 in appearance mode (a base
        picture is animated from its own frame's mesh), else ``level_interval`` or
        :data:`LEVEL_MS` of frames, rounded half up."""
        if self.mode == "appearance":
            return 1
        return self.level_interval or max(1, int(fps * LEVEL_MS / 1000 + 0.5))

    def recovery_seconds(self, half_size: bool) -> float | None:
        """Seconds between recovery points for a base layer of half-size pictures or not (None:
        none), from ``recovery_period``."""
        if self.recovery_period is None:
            return RECOVERY_PERIOD_S if half_size else None
        return self.recovery_period or None

    def target_bit_rate(self, info: StreamInfo) -> float:
        """Appearance mode's target, in bits per second: ``rate`` or the default for ``info``."""
        if self.rate is not None:
            return 1000 * self.rate
        return DEFAULT_RATE_BITS_PER_PIXEL * info.width * info.height * float(info.fps)
