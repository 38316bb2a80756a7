"""Synthetic talking heads with known motion: the API behind ``fc-synth``.

A real face picture is fitted with the face model (the encoder's automatic initialisation),
then animated by the decoder's own synthesis (:class:`codec.synthesis.animator.FaceAnimator`)
along a trajectory of poses and contour coefficients, so every frame comes with its ground
truth.  It is the test bed for the encoder: track the rendered clip and compare.

Trajectory file (JSON)::

    {
      "frames": 60,                  # number of frames (required)
      "fps": "25/1",                 # frame rate, a number or "num/den" (default 25)
      "pose": {                      # each of theta_x, theta_y, theta_z (rad), t_x, t_y (px):
        "theta_y": {"amplitude": 0.15, "period": 40},     #   a sinusoid a*sin(2*pi*(f/period) + phase) + offset
        "t_x": [0, 0.5, 1.0, ...]                          #   or one value per frame
      },
      "contours": {                  # "<group>.<coefficient>", group in right_eye, left_eye,
        "outer_lips.sy": {"amplitude": 1.5, "period": 20}  #   outer_lips, inner_lips; coefficient
      }                                                    #   dx, dy, sx, sy (px); same forms
    }

Missing entries are zero.  Ground truth (``*.truth.json`` beside the clip)::

    {"fps": "25/1", "frames": N, "fit": {"scale", "roll", "origin"},
     "per_frame": [{"frame": f, "pose": [5], "contour_coeffs": [[4] x 4], "points5": [[x, y] x 5]}]}

``points5`` are the model's five feature points (eye-contour means, nose tip, mouth corners)
where the frame shows them, in the order of the encoder's trace.
"""

from __future__ import annotations

import json
import os
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np

from codec.errors import CodecError
from codec.face.fit import COEFFS_PER_GROUP, TRACKED_GROUPS, KeyframeFit
from codec.face.model import FEATURE_GROUPS, FaceModel, default_model
from codec.files.atomic import atomic_output
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import Frame, StreamInfo
from codec.synthesis.animator import FaceAnimator

POSE_KEYS = ("theta_x", "theta_y", "theta_z", "t_x", "t_y")
COEFF_KEYS = ("dx", "dy", "sx", "sy")


def _series(spec, frames: int, what: str) -> np.ndarray:
    if isinstance(spec, list):
        values = np.asarray(spec, dtype=np.float64)
        if values.shape != (frames,):
            raise CodecError(f"trajectory: {what} has {values.size} values for {frames} frames")
        return values
    if isinstance(spec, dict):
        unknown = set(spec) - {"amplitude", "period", "phase", "offset"}
        if unknown or "period" not in spec or float(spec["period"]) <= 0:
            raise CodecError(f"trajectory: {what} must be a list or {{amplitude, period > 0, phase, offset}}")
        f = np.arange(frames)
        return (float(spec.get("amplitude", 0.0))
                * np.sin(2 * np.pi * f / float(spec["period"]) + float(spec.get("phase", 0.0)))
                + float(spec.get("offset", 0.0)))
    raise CodecError(f"trajectory: {what} must be a list or a sinusoid object")


def parse_trajectory(data: dict) -> tuple[Fraction, np.ndarray, np.ndarray]:
    """(fps, poses (F, 5), contour coefficients (F, 4, 4)) of a trajectory dict."""
    try:
        frames = int(data["frames"])
        fps = Fraction(str(data.get("fps", 25)))
    except (KeyError, ValueError, TypeError, ZeroDivisionError):
        raise CodecError("trajectory: needs 'frames' (a whole number) and a valid 'fps'") from None
    if not 1 <= frames <= 100_000 or fps <= 0:
        raise CodecError("trajectory: frames must be 1-100000 and fps positive")
    poses = np.zeros((frames, 5))
    for key, spec in data.get("pose", {}).items():
        if key not in POSE_KEYS:
            raise CodecError(f"trajectory: unknown pose parameter {key!r}; use {', '.join(POSE_KEYS)}")
        poses[:, POSE_KEYS.index(key)] = _series(spec, frames, key)
    coeffs = np.zeros((frames, len(TRACKED_GROUPS), COEFFS_PER_GROUP))
    for key, spec in data.get("contours", {}).items():
        group, _, coef = key.partition(".")
        if group not in TRACKED_GROUPS or coef not in COEFF_KEYS:
            raise CodecError(f"trajectory: unknown contour parameter {key!r}; use <group>.<dx|dy|sx|sy>")
        coeffs[:, TRACKED_GROUPS.index(group), COEFF_KEYS.index(coef)] = _series(spec, frames, key)
    return fps, poses, coeffs


def load_texture(path: str | os.PathLike, frame_number: int = 0) -> Frame:
    """A face picture: a PNG/JPEG (converted to 4:2:0, cropped to even size) or a Y4M frame."""
    path = str(path)
    if path.endswith(".y4m"):
        with Y4MReader(path) as reader:
            for i, frame in enumerate(reader):
                if i == frame_number:
                    return frame
        raise CodecError(f"{path}: has no frame {frame_number}")
    bgr = cv2.imread(path, cv2.IMREAD_COLOR)
    if bgr is None:
        raise CodecError(f"{path}: cannot read the picture")
    h, w = bgr.shape[:2]
    h, w = h - h % 2, w - w % 2
    i420 = cv2.cvtColor(np.ascontiguousarray(bgr[:h, :w]), cv2.COLOR_BGR2YUV_I420).ravel()
    n, c = h * w, (h // 2) * (w // 2)
    return Frame(i420[:n].reshape(h, w), i420[n : n + c].reshape(h // 2, w // 2), i420[n + c :].reshape(h // 2, w // 2))


def feature_points(model: FaceModel, vertices: np.ndarray) -> np.ndarray:
    """The five feature points (5, 2) of a frame's vertex positions."""
    return np.stack([vertices[model.groups[g]].mean(axis=0) for g in FEATURE_GROUPS])


def synthesise(texture: Frame, fit: KeyframeFit, poses: np.ndarray, coeffs: np.ndarray, model: FaceModel | None = None):
    """Yield (frame, vertices (N, 2)) for each pose and coefficient set, as the decoder renders them."""
    model = model or default_model()
    animator = FaceAnimator(texture, model, fit)
    for pose, c in zip(poses, coeffs):
        vertices = animator.vertices(pose, c)
        yield Frame(*animator.renderer.render(vertices)), vertices


def fit_texture(texture: Frame, init: dict | None = None) -> KeyframeFit:
    """Fit the face model to a texture picture with the encoder's initialisation."""
    from codec.analysis.face_tracker import FaceTracker

    return FaceTracker(default_model(), init=init).start(texture)


def encode_truth(texture: Frame, fit: KeyframeFit, trajectory: dict, out: str | os.PathLike, *,
                 quality: int, keyframe_quality: int) -> None:
    """Encode a trajectory's ground-truth parameters as a MODEL stream (no tracking)."""
    from codec.bitstream.writer import FcbWriter
    from codec.encoding.config import quantiser_for_quality
    from codec.encoding.model_stream import ModelStreamEncoder

    fps, poses, coeffs = parse_trajectory(trajectory)
    h, w = texture.y.shape
    with atomic_output(out) as stream:
        writer = FcbWriter(stream)
        coder = ModelStreamEncoder(writer, StreamInfo(w, h, fps, (1, 1), "420jpeg"), default_model(),
                                   quantiser_for_quality(quality), keyframe_quality)
        coder.keyframe(0, texture, fit)
        for i, (pose, c) in enumerate(zip(poses, coeffs)):
            coder.frame(i, pose, c)
        writer.end()


def write_synthetic(texture: Frame, fit: KeyframeFit, trajectory: dict, out: str | os.PathLike,
                    truth: str | os.PathLike | None = None) -> dict:
    """Render a trajectory to ``out`` (Y4M) and its ground truth to ``truth`` (JSON); returns the truth."""
    model = default_model()
    fps, poses, coeffs = parse_trajectory(trajectory)
    h, w = texture.y.shape
    info = StreamInfo(w, h, fps, (1, 1), "420jpeg")
    per_frame = []
    with atomic_output(out) as stream:
        writer = Y4MWriter(stream, info)
        for f, (frame, vertices) in enumerate(synthesise(texture, fit, poses, coeffs, model)):
            writer.write(frame)
            per_frame.append({
                "frame": f,
                "pose": poses[f].tolist(),
                "contour_coeffs": coeffs[f].tolist(),
                "points5": np.round(feature_points(model, vertices), 4).tolist(),
            })
    result = {
        "fps": f"{fps.numerator}/{fps.denominator}",
        "frames": len(per_frame),
        "fit": {"scale": fit.scale, "roll": fit.roll, "origin": fit.origin.tolist()},
        "per_frame": per_frame,
    }
    truth = Path(truth) if truth is not None else Path(str(out)).with_suffix(".truth.json")
    with atomic_output(truth) as stream:
        stream.write(json.dumps(result).encode())
    return result
