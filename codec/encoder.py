"""The encoder: Y4M frames in, a .fcb stream out, one frame in memory at a time.

``encode`` is the API behind ``fc-encode``.  Two modes:

* ``model`` (default): the face is found in the first frame and the face model fitted to it
  (sent with the keyframe); every frame the tracker measures the five feature points, the pose
  (θx, θy, θz, Tx, Ty) and the eye and lip contours, the pose is refined by rendering it as the
  decoder will (:mod:`codec.encoding.pose_search`), and the FRAME packet carries the quantised pose and
  contour coefficients (:mod:`codec.bitstream.params`).  When tracking is lost, or the face
  region's synthesis error jumps (:mod:`codec.encoding.refit`), the encoder re-initialises and
  sends a new keyframe.
* ``freeze``: the keyframe and one empty FRAME packet per frame: the baseline every other mode
  is measured against.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
import warnings
from dataclasses import dataclass, field
from typing import BinaryIO, Iterable, Iterator

import numpy as np

from codec.bitstream.packets import Keyframe, StreamHeader, codable_info
from codec.bitstream.params import Quantiser, encode_fit, quantised_fit
from codec.bitstream.picture import DEFAULT_QUALITY, decode_keyframe, encode_keyframe
from codec.bitstream.syntax import Mode
from codec.bitstream.writer import FcbWriter
from codec.encoding.param_coding import ParamEncoder
from codec.encoding.pose_search import DEFAULT_ROUNDS, PoseRefiner
from codec.encoding.refit import SynthesisErrorWatch
from codec.errors import AnalysisError, CodecWarning, Y4MError
from codec.face.fit import TRACKED_GROUPS, KeyframeFit, contour_coefficients
from codec.face.model import FaceModel, default_model
from codec.files.atomic import OutputFiles
from codec.files.progress import progress_bar
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import Frame, StreamInfo, kbit_per_s
from codec.synthesis.animator import FaceAnimator

MODES = ("model", "freeze")
#: Default parameter quality (0-100): sets the quantiser steps (:func:`quantiser_for_quality`).
DEFAULT_PARAM_QUALITY = 50
#: Default distance between intra-coded FRAME packets, in frames.
DEFAULT_INTRA_PERIOD = 20
#: Encoder-side hysteresis of the parameter quantiser, in steps (:func:`codec.encoding.param_coding.hold_levels`).
DEFAULT_HYSTERESIS = 0.5


def quantiser_for_quality(quality: int) -> Quantiser:
    """Quantiser steps for ``--quality`` 0-100: each 25 points halve every step.

    At the default 50: pose angles 12 mrad, translations 0.75 px, contour coefficients 1.5 px —
    chosen by measurement: on the shared clips face-region PSNR is within 0.1 dB of that at
    steps twelve times finer, and the parameter stream stays under 1 kbit/s at 30 fps even on
    foreman's camera shake (README).
    """
    if not 0 <= quality <= 100:
        raise ValueError(f"quality {quality} is outside 0-100")
    f = 2.0 ** (-(quality - 50) / 25.0)
    return Quantiser(
        angle_step_urad=min(65535, max(1, round(12000 * f))),
        translation_step_mpx=min(65535, max(1, round(750 * f))),
        contour_step_mpx=min(65535, max(1, round(1500 * f))),
    )


def model_header_fields(model: FaceModel, quantiser: Quantiser) -> dict:
    """The HEADER fields that name the face model and the quantiser of a MODEL stream."""
    return {
        "model_id": model.model_id,
        "model_hash": bytes.fromhex(model.content_hash)[:8],
        "angle_step_urad": quantiser.angle_step_urad,
        "translation_step_mpx": quantiser.translation_step_mpx,
        "contour_step_mpx": quantiser.contour_step_mpx,
    }


class ModelStreamEncoder:
    """Writes the packets of a MODEL stream from measured parameters.

    The tracker-driven :func:`encode` uses it, and so does ``fc-synth`` to encode a synthetic
    sequence from its ground truth.  ``keyframe`` returns the fit as the decoder will see it,
    which is what the contour coefficients must be measured against.
    """

    def __init__(self, writer: FcbWriter, info: StreamInfo, model: FaceModel, quantiser: Quantiser,
                 keyframe_quality: int = DEFAULT_QUALITY, intra_period: int = DEFAULT_INTRA_PERIOD,
                 hysteresis: float = 0.0, search_rounds: int | None = None):
        self.writer, self.model, self.keyframe_quality = writer, model, keyframe_quality
        self.chroma, self.search_rounds = info.chroma, search_rounds
        self.params = ParamEncoder(quantiser, intra_period, hysteresis)
        self.refiner: PoseRefiner | None = None
        writer.header(StreamHeader.for_stream(info, Mode.MODEL, **model_header_fields(model, quantiser)))

    def keyframe(self, number: int, frame: Frame, fit: KeyframeFit) -> KeyframeFit:
        fit = quantised_fit(fit)
        picture = encode_keyframe(frame, self.keyframe_quality)
        self.writer.keyframe(Keyframe(number, picture, encode_fit(fit)))
        self.params.force_intra()
        if self.search_rounds is not None:  # the decoder's texture and mesh, from what it receives
            texture = decode_keyframe(picture, frame.y.shape[1], frame.y.shape[0])
            animator = FaceAnimator(texture, self.model, fit, self.chroma)
            self.refiner = PoseRefiner(animator, self.params.quantiser.pose_steps, self.search_rounds)
        return fit

    def frame(self, number: int, pose: np.ndarray, coeffs: np.ndarray,
              source: Frame | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Code one frame; returns the reconstructed (pose, coeffs) a decoder will use.

        With a pose search (``search_rounds``) and the ``source`` frame, the pose levels are
        chosen by rendering (:class:`codec.encoding.pose_search.PoseRefiner`), starting from ``pose``.
        """
        q_coef = self.params.coeff_levels(coeffs)
        q_pose = self.params.pose_levels(pose)
        if self.refiner is not None and source is not None:
            _, coeffs_hat = self.params.quantiser.dequantise(q_pose, q_coef)
            face = self.refiner.animator.targets(coeffs_hat)
            q_pose = self.refiner.choose(source, face, q_pose, self.params.previous_levels[0])
        data, pose_hat, coeffs_hat = self.params.encode_levels(q_pose, q_coef)
        self.writer.frame(number, data)
        return pose_hat, coeffs_hat


@dataclass
class EncodeSummary:
    """What an encode produced: frame count, bytes by component, rate, speed, re-keys."""

    frames: int
    fps: float
    bytes_by_component: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    keyframes: int = 1

    @property
    def total_bytes(self) -> int:
        return sum(self.bytes_by_component.values())

    @property
    def kbps(self) -> float:
        return kbit_per_s(self.total_bytes, self.frames, self.fps)

    @property
    def keyframes_per_minute(self) -> float:
        """Keyframes per minute of video (frames / fps is the duration)."""
        return self.keyframes * 60.0 * self.fps / self.frames if self.frames else 0.0

    def line(self) -> str:
        speed = self.frames / self.seconds if self.seconds > 0 else float("inf")
        keys = f"{self.keyframes} keyframe{'s' if self.keyframes != 1 else ''} ({self.keyframes_per_minute:.1f}/min)"
        return f"{self.frames} frames, {self.total_bytes} bytes, {self.kbps:.2f} kbit/s, {keys}, {speed:.1f} fps encoding"


def contour_only_fit(model: FaceModel, fit: KeyframeFit) -> KeyframeFit:
    """The fit with per-vertex offsets kept only on the tracked contour groups.

    The contour coefficients are measured against those vertices, so they must sit on the face;
    elsewhere the model's own shape serves.  Measured on the shared clips (default settings):
    the dropped offsets cost 100-190 bytes and moved face-region PSNR by at most 0.02 dB.
    """
    keep = np.zeros(len(fit.offsets), bool)
    for group in TRACKED_GROUPS:
        keep[model.groups[group]] = True
    return KeyframeFit(fit.scale, fit.roll, fit.origin, np.where(keep[:, None], fit.offsets, 0.0))


def _trace_row(number: int, analysis, pose_hat: np.ndarray, coeffs_hat: np.ndarray, keyframe: bool,
               frame_shape: tuple[int, int]) -> dict:
    """One line of ``--trace``: what the encoder did with the frame and what it measured.

    ``mode`` is "face" (coded with the face model); ``face_box`` the tracked face region
    [x0, y0, x1, y1] (whole pixels, end-exclusive, as fc-report's ``--box``) and ``points5`` the
    five feature points, both null where no face is tracked (the tracker lost it and no new
    keyframe was found: the frame is coded from the last good measurement).
    """
    from codec.analysis.face_region import face_box

    tracked = not analysis.lost
    iod = float(np.hypot(*(analysis.points5[1] - analysis.points5[0])))
    return {
        "frame": number,
        "keyframe": keyframe,
        "mode": "face",
        "face_box": list(face_box(analysis.points5, iod, frame_shape)) if tracked else None,
        "points5": np.round(analysis.points5, 3).tolist() if tracked else None,
        "pose": np.round(analysis.pose, 5).tolist(),
        "pose_coded": np.round(pose_hat, 5).tolist(),
        "contour_coeffs_coded": np.round(coeffs_hat, 4).tolist(),
        "lost": bool(analysis.lost),
        "contours": {g: np.round(c, 3).tolist() for g, c in analysis.contours.items()},
    }


def _encode_freeze(writer: FcbWriter, info: StreamInfo, first: Frame, frames: Iterator[Frame],
                   keyframe_quality: int, bar) -> None:
    writer.header(StreamHeader.for_stream(info, Mode.FREEZE))
    writer.keyframe(Keyframe(0, encode_keyframe(first, keyframe_quality)))
    frame = first
    while frame is not None:
        writer.frame(writer.frames_written)
        bar.update()
        frame = next(frames, None)


def _encode_model(coder: ModelStreamEncoder, tracker, fit: KeyframeFit, first: Frame, frames: Iterator[Frame],
                  bar, trace, overlay: Y4MWriter | None) -> int:
    """Track and code every frame; returns the number of keyframes sent."""
    from codec.analysis.overlay import draw_overlay

    model = coder.model
    fit = coder.keyframe(0, first, contour_only_fit(model, fit))
    keyframes, number, frame, is_key = 1, 0, first, True
    watch, refit_due = SynthesisErrorWatch(), False
    while frame is not None:
        analysis = tracker.track(frame)
        if (analysis.lost or refit_due) and not is_key:
            watch.reset()               # a failed re-fit waits for another jump
            try:
                fit = coder.keyframe(number, frame, contour_only_fit(model, tracker.restart(frame)))
            except AnalysisError:
                pass  # no face here: code what the tracker holds and try again next frame
            else:
                keyframes, is_key = keyframes + 1, True
                analysis = tracker.track(frame)
        coeffs = contour_coefficients(model, fit, analysis.pose, analysis.contours)
        pose_hat, coeffs_hat = coder.frame(number, analysis.pose, coeffs, frame)
        refit_due = (coder.refiner is not None and watch.observe(coder.refiner.face_error)
                     and tracker.detector_disagrees(frame))
        if trace is not None:
            trace.write(json.dumps(_trace_row(number, analysis, pose_hat, coeffs_hat, is_key, frame.y.shape)) + "\n")
        if overlay is not None:
            overlay.write(draw_overlay(frame, analysis, model, fit))
        bar.update()
        number, frame, is_key = number + 1, next(frames, None), False
    return keyframes


def encode(
    source: str | os.PathLike | BinaryIO | Iterable[Frame],
    out: str | os.PathLike,
    *,
    info: StreamInfo | None = None,
    mode: str = "model",
    keyframe_quality: int = DEFAULT_QUALITY,
    quality: int = DEFAULT_PARAM_QUALITY,
    intra_period: int = DEFAULT_INTRA_PERIOD,
    init: dict | None = None,
    face: int = 0,
    fallback_freeze: bool = False,
    trace: str | os.PathLike | None = None,
    overlay: str | os.PathLike | None = None,
    search_rounds: int | None = DEFAULT_ROUNDS,
    quiet: bool = True,
) -> EncodeSummary:
    """Encode Y4M input (a path, ``-``, a binary stream, or frames with ``info``) to ``out``.

    ``out`` is a path or ``-``; a path appears only when the stream is complete.  In ``model``
    mode, ``init`` gives the initial feature points by hand (see
    :func:`codec.analysis.face_tracker.load_init`); ``face`` picks which detected face is coded
    (0: the largest, 1: the next largest, ...); when no face is found the encoder raises
    :class:`AnalysisError`, or with ``fallback_freeze`` sends a freeze stream with a warning.
    ``trace`` writes one JSON line per frame (points, pose, contours); ``overlay`` writes the
    input with the tracked features drawn on it.  Both need model mode (``freeze`` with either
    raises ``ValueError``); after a fallback to freeze neither is written, and the warning says
    so.  All outputs appear together when the stream is complete (:class:`OutputFiles`); one
    file named for two of them raises :class:`codec.errors.CodecError`.  ``search_rounds`` is the pose
    search by synthesis (:mod:`codec.encoding.pose_search`): at most that many quantiser-step moves per frame,
    or ``None`` to code the tracked pose as measured.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; choose from {', '.join(MODES)}")
    if mode == "freeze" and (trace is not None or overlay is not None):
        raise ValueError("trace and overlay need model mode: a freeze stream tracks nothing")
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
        tracker = fit = None
        if mode == "model":
            from codec.analysis.face_tracker import FaceTracker

            model = default_model()
            tracker = FaceTracker(model, init=init, face=face)
            try:
                fit = tracker.start(first)
            except AnalysisError as exc:
                if not fallback_freeze:
                    raise AnalysisError(f"{name}: {exc}") from None
                unwritten = " (no trace or overlay: nothing is tracked)" if trace is not None or overlay is not None else ""
                warnings.warn(f"{name}: {exc}; sending a freeze stream instead{unwritten}", CodecWarning, stacklevel=2)
                tracker = None
        outputs = stack.enter_context(OutputFiles())
        writer = FcbWriter(outputs.open(out))
        trace_file = outputs.open(trace, encoding="utf-8") if trace is not None and tracker is not None else None
        overlay_writer = Y4MWriter(outputs.open(overlay), info) if overlay is not None and tracker is not None else None
        bar = stack.enter_context(progress_bar(total, "fc-encode", quiet))
        if tracker is None:
            _encode_freeze(writer, info, first, frames, keyframe_quality, bar)
            keyframes = 1
        else:
            coder = ModelStreamEncoder(writer, info, model, quantiser_for_quality(quality), keyframe_quality, intra_period,
                                       DEFAULT_HYSTERESIS, search_rounds)
            keyframes = _encode_model(coder, tracker, fit, first, frames, bar, trace_file, overlay_writer)
        writer.end()
    return EncodeSummary(writer.frames_written, float(info.fps), dict(writer.bytes_by_component),
                         time.perf_counter() - start, keyframes)
