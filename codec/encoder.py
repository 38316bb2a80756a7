"""The encoder: Y4M frames in, a .fcb stream out, a few frames in memory at a time (those held
until the next frame that carries levels, :mod:`codec.encoding.model_stream`).

``encode`` is the API behind ``fc-encode``.  Two modes:

* ``model`` (default): the face is found in the first frame and the face model fitted to it
  (sent with the keyframe); every frame the tracker measures the five feature points, the pose
  (θx, θy, θz, Tx, Ty) and the eye and lip contours, the pose is refined by rendering it as the
  decoder will (:mod:`codec.encoding.pose_search`), and the FRAME packet carries the quantised pose and
  contour coefficients (:mod:`codec.bitstream.params`) of every :data:`LEVEL_MS` of frames, the
  decoder interpolating those between.  When tracking is lost, or the face
  region's synthesis error jumps (:mod:`codec.encoding.refit`), the encoder re-initialises and
  sends a new keyframe.  While there is no face — from the first
  frame on, or once a lost face is not found again — it codes the scene: scene keyframes (an
  empty fit) and FRAME packets without parameters, refreshed when the scene changes, and looks
  for a face every half second (:mod:`codec.encoding.scene_policy`).
* ``freeze``: the keyframe and FRAME packets without parameters: the baseline every other mode
  is measured against.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from dataclasses import dataclass, field
from typing import BinaryIO, Iterable, Iterator

import numpy as np

from codec.bitstream.packets import Keyframe, StreamHeader, codable_info
from codec.bitstream.params import Quantiser
from codec.bitstream.picture import DEFAULT_QUALITY, encode_keyframe
from codec.bitstream.syntax import MAX_GROUP_FRAMES, Mode
from codec.bitstream.writer import FcbWriter
from codec.encoding.appearance import AppearanceLayer, plan_rate
from codec.encoding.model_stream import DEFAULT_INTRA_PERIOD, ModelStreamEncoder
from codec.encoding.pose_search import DEFAULT_ROUNDS
from codec.encoding.refit import MAX_DRIFT, SynthesisErrorWatch
from codec.encoding.scene_policy import ScenePolicy
from codec.errors import AnalysisError, DoubtfulFitError, Y4MError
from codec.face.fit import TRACKED_GROUPS, KeyframeFit, contour_coefficients
from codec.face.model import FaceModel, default_model
from codec.files.atomic import OutputFiles
from codec.files.progress import progress_bar
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import Frame, StreamInfo, kbit_per_s

MODES = ("appearance", "model", "freeze")
#: Default target rate of appearance mode, in bits per luma pixel per frame: 4 kbit/s for QCIF
#: (176 x 144) at 30 fps, proportionally more for larger pictures and higher frame rates.
#: Chosen by measurement (README, "The appearance channel").
DEFAULT_RATE_BITS_PER_PIXEL = 4000 / (176 * 144 * 30)
#: Default parameter quality (0-100): sets the quantiser steps (:func:`quantiser_for_quality`):
#: 25 is 24 mrad, 1.5 px and 3 px.  Measured as tools/clip_table.py measures (6-frame packets,
#: suzie / foreman): from 50 to 25 the total falls from 2.08 / 2.57 to 1.93 / 2.34 kbit/s and
#: the face PSNR moves from 22.16 / 20.75 to 21.84 / 20.76 dB: the coarser steps cost the face
#: little, since the hysteresis and the pose search (which renders) choose the levels.
DEFAULT_PARAM_QUALITY = 25
#: Default length of a FRAME packet's group, in milliseconds of frames (:func:`packet_frames`):
#: 6 frames at 30 fps.  Per frame, grouping saves the head, frame number, count and CRC of the
#: other packets of the group and the padding of each frame's bit string: on suzie (quality 25)
#: the steady state falls from 0.87 kbit/s at 3 frames a packet to 0.70 at 6, and 10 % lost
#: packets still cost the face under 1 dB with DEFAULT_INTRA_PERIOD (README, the packet-loss figures).
PACKET_MS = 200
#: Default time between the frames that carry levels in model mode, in milliseconds
#: (:func:`default_level_interval`; the frames between are interpolated by the decoder, spec §5.1): 3
#: frames at 25 and 30 fps.  A group holds its frames until its last anyway, so this adds no
#: delay.  Measured on the encoder's traces (``fc-encode --trace``, tracked pose against the
#: straight line between every k-th frame): foreman, the fastest head of the shared clips (a
#: median 0.05 inter-ocular distances a frame, 0.28 at the 95th percentile), strays from the
#: line by 0.04 / 0.075 / 0.09 iod rms at k = 2 / 3 / 4, where a translation step is 0.06 iod
#: and the hysteresis lets a level lag by up to one step; suzie and akiyo by 0.005-0.012.  As
#: tools/clip_table.py measures model mode, from k = 1 to 3 the steady state fell from 0.63 /
#: 0.53 / 0.40 to 0.45 / 0.39 / 0.30 kbit/s and the face PSNR moved by -0.11 / +0.14 / +0.19 dB
#: (foreman / suzie / akiyo); at k = 4 foreman's steady state is 0.39 at the same face PSNR.
LEVEL_MS = 100
#: Encoder-side hysteresis of the parameter quantiser, in steps (:func:`codec.encoding.param_coding.hold_levels`).
DEFAULT_HYSTERESIS = 0.5


def quantiser_for_quality(quality: int) -> Quantiser:
    """Quantiser steps for ``--quality`` 0-100: each 25 points halve every step.

    At 50: pose angles 12 mrad, translations 0.75 px, contour coefficients 1.5 px; on the shared
    clips face-region PSNR there is within 0.1 dB of that at steps twelve times finer (README).
    The default is DEFAULT_PARAM_QUALITY (25: twice those steps).
    """
    if not 0 <= quality <= 100:
        raise ValueError(f"quality {quality} is outside 0-100")
    f = 2.0 ** (-(quality - 50) / 25.0)
    return Quantiser(
        angle_step_urad=min(65535, max(1, round(12000 * f))),
        translation_step_mpx=min(65535, max(1, round(750 * f))),
        contour_step_mpx=min(65535, max(1, round(1500 * f))),
    )


def packet_frames(fps: float, frames_per_packet: int | None = None) -> int:
    """Frames per FRAME packet: ``frames_per_packet``, or by default PACKET_MS of frames (at
    least 1, at most MAX_GROUP_FRAMES)."""
    if frames_per_packet is not None:
        return frames_per_packet
    return int(min(MAX_GROUP_FRAMES, max(1, round(fps * PACKET_MS / 1000))))


def default_level_interval(fps: float) -> int:
    """Frames from one frame that carries levels to the next in model mode: LEVEL_MS of frames,
    rounded half up, at least 1."""
    return max(1, int(fps * LEVEL_MS / 1000 + 0.5))


@dataclass
class EncodeSummary:
    """What an encode produced: frame count, bytes by component, rate, speed, re-keys."""

    frames: int
    fps: float
    bytes_by_component: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    keyframes: int = 1
    #: The target rate in kbit/s (appearance mode), or None.
    target_kbps: float | None = None
    #: Base pictures sent (appearance mode).
    base_pictures: int = 0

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
        rate = f"{self.kbps:.2f} kbit/s" + (f" (target {self.target_kbps:g})" if self.target_kbps is not None else "")
        bases = f", {self.base_pictures} base pictures" if self.target_kbps is not None else ""
        return f"{self.frames} frames, {self.total_bytes} bytes, {rate}, {keys}{bases}, {speed:.1f} fps encoding"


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


def _scene_row(number: int, keyframe: bool) -> dict:
    """The trace row of a frame coded as the scene: no face, nothing tracked."""
    return {"frame": number, "keyframe": keyframe, "mode": "scene", "face_box": None, "points5": None, "pose": None, "pose_coded": None,
            "contour_coeffs_coded": None, "lost": True, "contours": None}


def find_face(tracker, frame: Frame, first: bool) -> tuple[KeyframeFit | None, bool]:
    """The face initialisation, the one place the encoder calls it: the fit to ``frame``
    (``tracker.start`` on the first frame, which honours ``--init``; ``restart`` later), or
    None when no face is found; and whether a face was found but its fit refused as doubtful
    (:class:`~codec.errors.DoubtfulFitError`: the next frame may give a better one)."""
    try:
        return (tracker.start(frame) if first else tracker.restart(frame)), False
    except DoubtfulFitError:
        return None, True
    except AnalysisError:
        return None, False


def _encode_freeze(writer: FcbWriter, info: StreamInfo, first: Frame, frames: Iterator[Frame],
                   keyframe_quality: int, bar) -> None:
    writer.header(StreamHeader.for_stream(info, Mode.FREEZE))
    writer.keyframe(Keyframe(0, encode_keyframe(first, keyframe_quality)))
    frame = first
    while frame is not None:
        writer.frame(writer.frames_written)
        bar.update()
        frame = next(frames, None)


def _encode_model(coder: ModelStreamEncoder, tracker, first: Frame, frames: Iterator[Frame],
                  fps: float, bar, trace, overlay: Y4MWriter | None) -> int:
    """Code every frame as the face (tracked, animated) or, while there is none, as the scene
    (scene keyframes, :mod:`codec.encoding.scene_policy`); returns the number of keyframes sent."""
    from codec.analysis.overlay import draw_overlay

    model, policy = coder.model, ScenePolicy(fps)
    watch, refit_due = SynthesisErrorWatch(), False
    # model mode re-fits a drifted face without a jump (codec.encoding.refit), not before this
    # frame: the scene policy's refresh time after a face keyframe, its face-check interval
    # after a re-fit that found no face
    drift_retry = 0
    held: dict[int, tuple] = {}  # what the trace rows of frames not yet given levels need

    def trace_row(number: int, pose_hat: np.ndarray, coeffs_hat: np.ndarray) -> None:
        analysis, is_key, shape = held.pop(number)
        trace.write(json.dumps(_trace_row(number, analysis, pose_hat, coeffs_hat, is_key, shape)) + "\n")

    if trace is not None:
        coder.on_levels = trace_row

    def face_keyframe(number: int, frame: Frame, found: KeyframeFit) -> KeyframeFit:
        nonlocal drift_retry
        drift_retry = number + policy.refresh_frames
        return coder.keyframe(number, frame, contour_only_fit(model, found))

    def scene_frame(number: int, frame: Frame, is_key: bool) -> None:
        if is_key:
            policy.keyframe(number, coder.scene_keyframe(number, frame))
        coder.scene_frame(number, frame)
        if trace is not None:
            trace.write(json.dumps(_scene_row(number, is_key)) + "\n")
        if overlay is not None:
            overlay.write(frame)

    fit, doubtful = find_face(tracker, first, first=True)
    if fit is not None:
        fit = face_keyframe(0, first, fit)
    keyframes, number, frame, is_key, lost_for = 1, 0, first, True, 0
    while frame is not None:
        # scene coding looks for a face now and then, and on the frame after a doubtful fit
        if fit is None and not is_key and (doubtful or policy.face_check_due(number)):
            found, doubtful = find_face(tracker, frame, first=False)
            if found is not None:
                fit, keyframes, is_key = face_keyframe(number, frame, found), keyframes + 1, True
                watch.reset()
        if fit is None:
            if not is_key and not coder.codes_scene and policy.stale(number, frame):
                keyframes, is_key = keyframes + 1, True
            scene_frame(number, frame, is_key)
            bar.update()
            number, frame, is_key = number + 1, next(frames, None), False
            continue
        analysis = tracker.track(frame)
        lost_for = lost_for + 1 if analysis.lost else 0
        if (analysis.lost or refit_due) and not is_key:
            found, doubtful = find_face(tracker, frame, first=False)
            if found is not None:
                watch.reset()
                fit, keyframes, is_key, lost_for = face_keyframe(number, frame, found), keyframes + 1, True, 0
                analysis = tracker.track(frame)
            elif analysis.lost and (lost_for >= policy.lost_frames or watch.off):
                # the face is gone, or the last render missed it: code the scene
                fit, keyframes, lost_for = None, keyframes + 1, 0
                scene_frame(number, frame, True)
                bar.update()
                number, frame, is_key = number + 1, next(frames, None), False
                continue
            elif refit_due:
                watch.relearn()  # a failed re-fit waits for another jump
                drift_retry = number + policy.check_frames
        coeffs = contour_coefficients(model, fit, analysis.pose, analysis.contours)
        if trace is not None:
            held[number] = (analysis, is_key, frame.y.shape)
        coder.frame(number, analysis.pose, coeffs, frame)
        jumps = [watch.observe(error) for error in coder.take_face_errors()]  # the frames just given levels
        drifted = tracker.drift() > MAX_DRIFT
        if coder.codes_scene:  # appearance mode: base pictures bring what a drift uncovers
            refit_due = any(jumps) and (drifted or tracker.detector_disagrees(frame))
        else:
            refit_due = (drifted and number >= drift_retry) or (any(jumps) and tracker.detector_disagrees(frame))
        if overlay is not None:
            overlay.write(draw_overlay(frame, analysis, model, fit))
        bar.update()
        number, frame, is_key = number + 1, next(frames, None), False
    return keyframes


def default_rate(info: StreamInfo) -> float:
    """Appearance mode's default target rate for a stream, in kbit/s (DEFAULT_RATE_BITS_PER_PIXEL)."""
    return DEFAULT_RATE_BITS_PER_PIXEL * info.width * info.height * float(info.fps) / 1000


def appearance_layer(info: StreamInfo, rate: float | None) -> AppearanceLayer:
    """The appearance channel of a stream targeting ``rate`` kbit/s (None: :func:`default_rate`)."""
    target = 1000 * (default_rate(info) if rate is None else rate)
    fps = float(info.fps)
    return AppearanceLayer(info.width, info.height, fps, target, plan_rate(target, info.width, info.height, fps))


def encode(
    source: str | os.PathLike | BinaryIO | Iterable[Frame],
    out: str | os.PathLike,
    *,
    info: StreamInfo | None = None,
    mode: str = "appearance",
    rate: float | None = None,
    keyframe_quality: int = DEFAULT_QUALITY,
    quality: int = DEFAULT_PARAM_QUALITY,
    intra_period: int = DEFAULT_INTRA_PERIOD,
    frames_per_packet: int | None = None,
    level_interval: int | None = None,
    init: dict | None = None,
        face: int = 0,
    trace: str | os.PathLike | None = None,
    overlay: str | os.PathLike | None = None,
    search_rounds: int | None = DEFAULT_ROUNDS,
    quiet: bool = True,
) -> EncodeSummary:
    """Encode Y4M input (a path, ``-``, a binary stream, or frames with ``info``) to ``out``.

    ``out`` is a path or ``-``; a path appears only when the stream is complete.  In ``model``
    mode, ``init`` gives the initial feature points by hand (see
    :func:`codec.analysis.face_tracker.load_init`); frames without a face (from the first on,
    or after the face is lost) are coded as the scene, with scene keyframes
    (:mod:`codec.encoding.scene_policy`); ``face`` picks which detected face is coded (0: the
    largest, 1: the next largest, ...).  ``trace`` writes one JSON line per frame (mode,
    points, pose, contours; null where the scene is coded); ``overlay`` writes the input with
    the tracked features drawn on it.  Both need model mode (``freeze`` with either raises
    ``ValueError``).  All outputs appear together when the stream is complete (:class:`OutputFiles`); one
    file named for two of them raises :class:`codec.errors.CodecError`.  ``frames_per_packet``
    groups frames into FRAME packets (default :func:`packet_frames`); in model mode every
    ``level_interval``-th frame of a group and its last carry levels, the decoder interpolating
    the rest (default :func:`default_level_interval`; 1 in appearance mode, which needs it).  ``search_rounds`` is the pose
    search by synthesis (:mod:`codec.encoding.pose_search`): at most that many quantiser-step moves per frame,
    or ``None`` to code the tracked pose as measured.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; choose from {', '.join(MODES)}")
    if rate is not None and mode != "appearance":
        raise ValueError("a target rate needs appearance mode: the other modes have no rate control")
    if rate is not None and not rate > 0:
        raise ValueError(f"target rate {rate} kbit/s must be positive")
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
        outputs = stack.enter_context(OutputFiles())
        writer = FcbWriter(outputs.open(out), packet_frames(float(info.fps), frames_per_packet))
        trace_file = outputs.open(trace, encoding="utf-8") if trace is not None else None
        overlay_writer = Y4MWriter(outputs.open(overlay), info) if overlay is not None else None
        bar = stack.enter_context(progress_bar(total, "fc-encode", quiet))
        appearance = None
        if mode == "freeze":
            _encode_freeze(writer, info, first, frames, keyframe_quality, bar)
            keyframes = 1
        else:
            from codec.analysis.face_tracker import FaceTracker

            model = default_model()
            if mode == "appearance":
                appearance = appearance_layer(info, rate)
                stack.callback(appearance.close)
            if level_interval is None:
                level_interval = 1 if appearance is not None else default_level_interval(float(info.fps))
            coder = ModelStreamEncoder(writer, info, model, quantiser_for_quality(quality), keyframe_quality, intra_period,
                                       DEFAULT_HYSTERESIS, search_rounds, appearance, level_interval)
            keyframes = _encode_model(coder, FaceTracker(model, init=init, face=face), first, frames, float(info.fps), bar,
                                      trace_file, overlay_writer)
            coder.finish()
        writer.end()
    return EncodeSummary(writer.frames_written, float(info.fps), dict(writer.bytes_by_component),
                         time.perf_counter() - start, keyframes,
                         appearance.target / 1000 if appearance is not None else None,
                         appearance.pictures if appearance is not None else 0)
