"""MODEL-mode parameters, the normative part: the quantiser, the coding and prediction of the
pose and contour levels of each frame (FRAME ``params``, spec §5.1), and the keyframe fit
(KEYFRAME ``fit``, spec §4.2).

Values are coded relative to the keyframe (the pose is the motion since the initial frame, as
eq. 3.13-3.14 measure it), quantised with the steps in the stream header.  An *intra* packet
sends the levels themselves; an *inter* packet sends their difference from the previous frame's
levels, which are small for a talking head.  How the encoder picks levels and when it sends an
intra packet is its own policy (:mod:`codec.encoding.param_coding`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from codec.bitstream.arith import BinTally, signed_cost
from codec.bitstream.contexts import PROBABILITIES
from codec.bitstream.syntax import (
    COEFFS_PER_GROUP,
    CONTOUR_GROUPS,
    FIT_OFFSET_STEP,
    FIT_ORIGIN_STEP,
    FIT_ROLL_STEP,
    FIT_SCALE_STEP,
    POSE_PARAMS,
    FitPayload,
    ModelGroup,
    parse_payload,
)
from codec.errors import BitstreamError
from codec.face.fit import KeyframeFit

if TYPE_CHECKING:
    from codec.bitstream.packets import StreamHeader


@dataclass(frozen=True)
class Quantiser:
    """Quantiser steps of a MODEL stream (header fields angle_step_urad, ... in their units)."""

    angle_step_urad: int
    translation_step_mpx: int
    contour_step_mpx: int

    def __post_init__(self) -> None:
        if min(self.angle_step_urad, self.translation_step_mpx, self.contour_step_mpx) <= 0:
            raise ValueError(f"quantiser steps must be positive, not {self}")

    @classmethod
    def from_header(cls, header: "StreamHeader", name: str) -> "Quantiser":
        """The quantiser of a MODEL stream's header; a zero step is refused (spec §3)."""
        steps = (header.angle_step_urad, header.translation_step_mpx, header.contour_step_mpx)
        if 0 in steps:
            raise BitstreamError(f"{name}: MODEL stream with a zero quantiser step")
        return cls(*steps)

    @property
    def pose_steps(self) -> np.ndarray:
        """Steps of (θx, θy, θz) in radians and (Tx, Ty) in pixels."""
        a, t = self.angle_step_urad * 1e-6, self.translation_step_mpx * 1e-3
        return np.array([a, a, a, t, t])

    @property
    def contour_step(self) -> float:
        """Step of the contour coefficients, pixels."""
        return self.contour_step_mpx * 1e-3

    def dequantise(self, q_pose: np.ndarray, q_coef: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reconstructed pose (5,) and coefficients (G, 4) from integer levels."""
        return q_pose * self.pose_steps, q_coef * self.contour_step


def frame_fields(intra: bool, pose_levels: np.ndarray, coeff_levels: np.ndarray) -> dict:
    """One frame's :data:`ModelFrame` fields for already-predicted integer levels;
    :func:`pack_group` codes a packet's frames."""
    return {
        "intra": bool(intra),
        "pose": [int(v) for v in pose_levels],
        "contours": [
            {"changed": bool(np.any(c)), "coeffs": [int(v) for v in c] if np.any(c) else None}
            for c in coeff_levels
        ],
    }


#: What a writer is given for a MODEL frame that carries no levels (interpolated, spec §5.1).
INTERPOLATED = "interpolated"


def level_frames(frame_count: int, interval: int) -> list[int]:
    """The frames of a group of ``frame_count`` that carry levels (spec §5.1), as indices into
    the group: every ``interval``-th frame counted from the group's first, and its last.  The
    frames between are interpolated, so a writer may close a group early (before a keyframe)
    without changing which of its earlier frames carry levels."""
    if interval < 1:
        raise ValueError(f"level interval {interval} must be at least 1")
    return [i for i in range(frame_count) if i % interval == interval - 1 or i == frame_count - 1]


def pack_group(frames: list[dict], frame_count: int, group_frames: int) -> bytes:
    """The FRAME ``params`` bytes of a group of ``frame_count`` frames in a stream of
    ``group_frames`` to a full group, with the fields (:func:`frame_fields`) of its frames that
    carry levels (none: FREEZE, or a scene): one arithmetic code (spec §5.3, §5.1)."""
    short = frame_count != group_frames
    length = {"short": short, "frame_count": frame_count if short else None}
    return ModelGroup.build({"length": length, "frames": frames}, coded_count=len(frames))


class FrameLevels(NamedTuple):
    """The levels of one frame's params: as coded, or after prediction (spec §5.1)."""

    #: True or False for a frame that carries levels; None for one interpolated between two
    intra: bool | None
    pose: np.ndarray  #: (5,) θx, θy, θz, Tx, Ty: int64, or float64 where interpolated
    coeffs: np.ndarray  #: (G, 4) c_dx, c_dy, c_sx, c_sy of each contour group, as ``pose``


def parse_group(data: bytes, coded_count: int, name: str) -> list[FrameLevels]:
    """The levels as coded in a FRAME packet's ``params`` bytes (differences when not intra),
    one per frame that carries levels (:func:`level_frames`)."""
    frames = parse_payload(ModelGroup, data, name, "frame parameters", coded_count=coded_count).frames
    return [
        FrameLevels(
            bool(p.intra),
            np.array(p.pose, dtype=np.int64),
            np.array([c.coeffs if c.changed else [0] * COEFFS_PER_GROUP for c in p.contours], dtype=np.int64),
        )
        for p in frames
    ]


def interpolated(start: np.ndarray, end: np.ndarray, steps: int) -> list[np.ndarray]:
    """The ``steps - 1`` levels strictly between ``start`` and ``end`` on the straight line
    from one to the other, at equal intervals (spec §5.1: the frames that carry no levels)."""
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    return [start + (end - start) * (j / steps) for j in range(1, steps)]


def pose_inter_bits(values: np.ndarray) -> np.ndarray:
    """Bits (information content) of inter-coded pose values (..., 5): what the pose search
    charges a candidate."""
    values = np.asarray(values, dtype=np.int64)
    return sum(signed_cost(values[..., i], PROBABILITIES[f"pose.inter.{i}"]) for i in range(POSE_PARAMS))


#: Contexts whose bins code the pose (with the intra flag), the rest coding the contours.
POSE_CONTEXTS = ("intra", "pose.")


def params_bits(data: bytes, coded_count: int, name: str) -> dict[str, float]:
    """Bits of a FRAME packet's ``params`` (of ``coded_count`` frames that carry
    levels) spent on the pose (with the intra flags) and on the
    contours: the code's 8 x len(data) bits shared in proportion to the information content of
    each one's bins."""
    group = parse_payload(ModelGroup, data, name, "frame parameters", coded_count=coded_count)
    tally = BinTally()
    ModelGroup.build(group, coded_count=coded_count, arith_encoder=lambda: tally)
    pose = sum(b for c, b in tally.bits.items() if c.startswith(POSE_CONTEXTS))
    total = sum(tally.bits.values())
    share = pose / total if total else 1.0
    return {"pose": 8 * len(data) * share, "contours": 8 * len(data) * (1 - share)}


def zero_levels() -> tuple[np.ndarray, np.ndarray]:
    """Pose (5,) and contour (G, 4) levels of zero: the prediction after a keyframe (spec §5.1)."""
    return np.zeros(POSE_PARAMS, np.int64), np.zeros((CONTOUR_GROUPS, COEFFS_PER_GROUP), np.int64)


class ParamDecoder:
    """Decodes each frame's parameter levels (spec §5.1): a frame that carries levels predicts
    an inter frame's from the previous such frame's (L = values if intra, else L' + values;
    then L' = L); the frames between two of them lie on the straight line between their levels.

    ``interval`` is the stream header's level_interval (:func:`level_frames`).
    """

    def __init__(self, interval: int = 1):
        self.interval = interval
        self.levels = zero_levels()  #: L': the pose and contour levels of the last decoded frame

    def reset(self) -> None:
        """Forget the prediction state (at a new keyframe)."""
        self.levels = zero_levels()

    def decode(self, data: bytes, frame_count: int, name: str) -> list[FrameLevels]:
        """The levels after prediction of each frame of one FRAME packet's params.  Params that
        do not parse raise :class:`BitstreamError` and leave the prediction state as it was."""
        carriers = level_frames(frame_count, self.interval)
        decoded, before = [], -1  # the group index of the last frame with levels (-1: L')
        for index, coded in zip(carriers, parse_group(data, len(carriers), name)):
            pose, coeffs = coded.pose, coded.coeffs
            if not coded.intra:
                pose, coeffs = pose + self.levels[0], coeffs + self.levels[1]
            steps = index - before
            decoded += [FrameLevels(None, p, c) for p, c in zip(interpolated(self.levels[0], pose, steps),
                                                                 interpolated(self.levels[1], coeffs, steps))]
            self.levels, before = (pose, coeffs), index
            decoded.append(FrameLevels(coded.intra, pose, coeffs))
        return decoded


def _clamped(value: float, step: float, lo: int, hi: int, what: str) -> int:
    q = int(np.rint(value / step))
    if not lo <= q <= hi:
        raise BitstreamError(f"keyframe fit: {what} {value:.4g} is outside the codable range")
    return q


def encode_fit(fit: KeyframeFit) -> bytes:
    """KEYFRAME ``fit`` bytes of a keyframe fit (quantised with the fixed FIT_* steps); each
    moved vertex codes its offset's difference from the previous vertex's (spec §4.2)."""
    levels = np.rint(fit.offsets / FIT_OFFSET_STEP).astype(np.int64)
    previous = np.vstack([np.zeros((1, 2), np.int64), levels[:-1]])
    return FitPayload.build(
        {
            "scale_q": _clamped(fit.scale, FIT_SCALE_STEP, 1, 65535, "scale"),
            "roll_q": _clamped(fit.roll, FIT_ROLL_STEP, -32768, 32767, "roll"),
            "origin_x_q": _clamped(fit.origin[0], FIT_ORIGIN_STEP, -32768, 32767, "origin x"),
            "origin_y_q": _clamped(fit.origin[1], FIT_ORIGIN_STEP, -32768, 32767, "origin y"),
            "vertex_count": len(levels),
            "offsets": [
                {"moved": bool(np.any(d)), "d": [int(v) for v in d - p] if np.any(d) else None}
                for d, p in zip(levels, previous)
            ],
        }
    )


def parse_fit(data: bytes, name: str):
    """The §4.2 fields of KEYFRAME ``fit`` bytes, as levels (a construct Container)."""
    return parse_payload(FitPayload, data, name, "keyframe fit")


def fit_offset_levels(parsed) -> np.ndarray:
    """The offsets (vertex_count, 2) in levels of a parsed fit: each moved vertex's coded
    difference added to the previous vertex's offset, zero where not moved (spec §4.2)."""
    offsets, previous = [], np.zeros(2, np.int64)
    for o in parsed.offsets:
        previous = previous + np.array(o.d, np.int64) if o.moved else np.zeros(2, np.int64)
        offsets.append(previous)
    return np.array(offsets, dtype=np.int64).reshape(-1, 2)


def decode_fit(data: bytes, name: str, vertex_count: int | None = None) -> KeyframeFit:
    """The keyframe fit of KEYFRAME ``fit`` bytes; with ``vertex_count`` (the face model's), a fit
    of another count is refused (spec §4.2)."""
    p = parse_fit(data, name)
    if vertex_count is not None and p.vertex_count != vertex_count:
        raise BitstreamError(f"{name}: keyframe fit has {p.vertex_count} vertices, the model {vertex_count}")
    if p.scale_q == 0:
        raise BitstreamError(f"{name}: keyframe fit has a zero scale")
    return KeyframeFit(
        p.scale_q * FIT_SCALE_STEP,
        p.roll_q * FIT_ROLL_STEP,
        np.array([p.origin_x_q, p.origin_y_q]) * FIT_ORIGIN_STEP,
        fit_offset_levels(p) * FIT_OFFSET_STEP,
    )


def quantised_fit(fit: KeyframeFit) -> KeyframeFit:
    """The fit as a decoder will see it (what the encoder must work from)."""
    return decode_fit(encode_fit(fit), "fit")
