"""The encoder: Y4M frames in, a .fcb stream out, a few frames in memory at a time (those held
until the next frame that carries levels, :mod:`codec.encoding.model_stream`).

``encode`` is the API behind ``fc-encode``.  Its settings are an
:class:`~codec.encoding.config.EncoderConfig` (or its fields as keywords), one of three modes:

* ``appearance`` (default): the face is tracked and its parameters coded every frame, and base
  pictures (a low-delay AV1 sequence, :mod:`codec.encoding.appearance`) refresh the picture the
  face model animates, at a reduced frame rate held to a target rate.
* ``model``: the thesis's mode: one keyframe picture and the face model fitted to it; every
  frame the quantised pose (θx, θy, θz, Tx, Ty) and contour coefficients, of every
  :data:`~codec.encoding.config.LEVEL_MS` of frames, the decoder interpolating those between.
* ``freeze``: the keyframe and FRAME packets without parameters: the baseline.

In both face modes the loop (:mod:`codec.encoding.loop`) re-fits the face when the track is
lost or the synthesis error jumps, and codes the scene while there is no face.
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass, field
from typing import BinaryIO, Iterable

from codec.bitstream.packets import codable_info
from codec.bitstream.writer import FcbWriter
from codec.encoding.config import DEFAULT_HYSTERESIS, ConfigError, EncoderConfig
from codec.encoding.trace import TraceWriter
from codec.errors import Y4MError
from codec.files.atomic import OutputFiles
from codec.files.progress import progress_bar
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import Frame, StreamInfo, kbit_per_s

__all__ = ["EncodeSummary", "encode"]


@dataclass
class EncodeSummary:
    """What an encode produced: frame count, bytes by component, rate, speed, re-keys."""

    frames: int
    fps: float
    bytes_by_component: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    keyframes: int = 1
    #: The target rate in bits per second (appearance mode), or None.
    target_bit_rate: float | None = None
    #: Base pictures sent (appearance mode).
    base_pictures: int = 0

    @property
    def total_bytes(self) -> int:
        return sum(self.bytes_by_component.values())

    @property
    def kbps(self) -> float:
        return kbit_per_s(self.total_bytes, self.frames, self.fps)

    @property
    def target_kbps(self) -> float | None:
        return None if self.target_bit_rate is None else self.target_bit_rate / 1000

    @property
    def keyframes_per_minute(self) -> float:
        """Keyframes per minute of video (frames / fps is the duration)."""
        return self.keyframes * 60.0 * self.fps / self.frames if self.frames else 0.0

    def line(self) -> str:
        speed = self.frames / self.seconds if self.seconds > 0 else float("inf")
        keys = f"{self.keyframes} keyframe{'s' if self.keyframes != 1 else ''} ({self.keyframes_per_minute:.1f}/min)"
        rate = f"{self.kbps:.2f} kbit/s" + (f" (target {self.target_kbps:g})" if self.target_kbps is not None else "")
        bases = f", {self.base_pictures} base pictures" if self.target_kbps is not None else ""
        return f"{self.frames} frames, {self.total_bytes} bytes, {rate}, {keys}{bases}, {speed:.1f} fps encoding"


def _coder(config: EncoderConfig, writer: FcbWriter, info: StreamInfo, on_levels, stack: contextlib.ExitStack):
    """The stream coder of ``config``'s mode and its picture strategy."""
    if config.mode == "freeze":
        from codec.encoding.freeze_stream import FreezeStreamEncoder

        return FreezeStreamEncoder(writer, info, config.keyframe_quality)
    from codec.encoding.model_stream import KeyframePictures, ModelStreamEncoder
    from codec.face.model import default_model

    if config.mode == "appearance":
        from codec.encoding.appearance import AppearanceLayer, plan_rate

        target = config.target_bit_rate(info)
        plan = plan_rate(target, info.width, info.height, float(info.fps))
        pictures = AppearanceLayer(info.width, info.height, float(info.fps), target, plan,
                                   recovery_s=config.recovery_seconds(plan.half))
    else:
        pictures = KeyframePictures(config.keyframe_quality)
    coder = ModelStreamEncoder(writer, info, default_model(), config.quantiser, intra_period=config.intra_period,
                               hysteresis=DEFAULT_HYSTERESIS, search_rounds=config.search_rounds, pictures=pictures,
                               level_interval=config.levels_every(float(info.fps)), on_levels=on_levels)
    stack.callback(coder.close)
    return coder


def encode(
    source: str | os.PathLike | BinaryIO | Iterable[Frame],
    out: str | os.PathLike,
    config: EncoderConfig | None = None,
    *,
    info: StreamInfo | None = None,
    trace: str | os.PathLike | None = None,
    overlay: str | os.PathLike | None = None,
    quiet: bool = True,
    **options,
) -> EncodeSummary:
    """Encode Y4M input (a path, ``-``, a binary stream, or frames with ``info``) to ``out``.

    ``config`` holds the settings; without it, ``options`` are its fields
    (``encode(clip, out, mode="model")``); an option its mode does not take, or out of range,
    raises :class:`~codec.encoding.config.ConfigError`.  ``out`` is a path or ``-``; a path
    appears only when the stream is complete.  ``trace`` writes one JSON line per frame
    (:mod:`codec.encoding.trace`); ``overlay`` writes the input with the tracked features drawn on
    it; both need a mode that tracks the face.  All outputs appear together when the stream is
    complete (:class:`OutputFiles`); one file named for two of them raises
    :class:`codec.errors.CodecError`.
    """
    from codec.encoding.loop import EncodeLoop

    if config is None:
        config = EncoderConfig(**options)
    elif options:
        raise TypeError(f"give either a config or its options, not both ({', '.join(options)})")
    if not config.tracks_face and (trace is not None or overlay is not None):
        raise ConfigError("trace and overlay need appearance or model mode: a freeze stream tracks nothing")
    start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if info is None:
            reader = stack.enter_context(Y4MReader(source))
            info, frames, total, name = reader.info, iter(reader), reader.estimated_frames(), reader.name
        else:
            frames, total, name = iter(source), None, "input"
        info = codable_info(info, name)
        first = next(frames, None)
        if first is None:
            raise Y4MError(f"{name}: the input has no complete frame")
        outputs = stack.enter_context(OutputFiles())
        writer = FcbWriter(outputs.open(out), config.packet_frames(float(info.fps)))
        trace_writer = TraceWriter(outputs.open(trace, encoding="utf-8"), config.face) if trace is not None else None
        overlay_writer = Y4MWriter(outputs.open(overlay), info) if overlay is not None else None
        bar = stack.enter_context(progress_bar(total, "fc-encode", quiet))
        coder = _coder(config, writer, info, trace_writer.levels if trace_writer else None, stack)
        tracker = None
        if config.tracks_face:
            from codec.analysis.face_tracker import FaceTracker

            tracker = FaceTracker(coder.model, init=config.init, face=config.face)
        loop = EncodeLoop(coder, tracker, float(info.fps), trace_writer, overlay_writer)
        keyframes = loop.run(_chain(first, frames), bar)
        writer.end()
    return EncodeSummary(writer.frames_written, float(info.fps), dict(writer.bytes_by_component),
                         time.perf_counter() - start, keyframes,
                         config.target_bit_rate(info) if config.mode == "appearance" else None,
                         coder.pictures.pictures)


def _chain(first: Frame, rest: Iterable[Frame]) -> Iterable[Frame]:
    yield first
    yield from rest
