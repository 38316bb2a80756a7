"""MODEL-mode parameters: quantising, predicting and coding the pose and contour coefficients of
each frame (FRAME ``params``), and the keyframe fit (KEYFRAME ``fit``).

Values are coded relative to the keyframe (the pose is the motion since the initial frame, as
eq. 3.13-3.14 measure it), quantised with the steps in the stream header.  An *intra* packet
sends the quantised values themselves; an *inter* packet sends their difference from the
previous frame's quantised values, which are small for a talking head.  The encoder sends an
intra packet at least every ``intra_period`` frames, so a lost packet disturbs at most the frames
up to the next intra packet and errors never accumulate beyond it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from construct import ConstructError

from codec.bitstream.syntax import (
    COEFFS_PER_GROUP,
    CONTOUR_GROUPS,
    FIT_OFFSET_STEP,
    FIT_ORIGIN_STEP,
    FIT_ROLL_STEP,
    FIT_SCALE_STEP,
    POSE_PARAMS,
    FitPayload,
    ModelParams,
)
from codec.errors import BitstreamError
from codec.face.fit import KeyframeFit


@dataclass(frozen=True)
class Quantiser:
    """Quantiser steps of a MODEL stream (header fields angle_step_urad, ... in their units)."""

    angle_step_urad: int
    translation_step_mpx: int
    contour_step_mpx: int

    def __post_init__(self) -> None:
        if min(self.angle_step_urad, self.translation_step_mpx, self.contour_step_mpx) <= 0:
            raise BitstreamError("MODEL stream with a zero quantiser step")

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


def build_params(intra: bool, pose_levels: np.ndarray, coeff_levels: np.ndarray) -> bytes:
    """The FRAME ``params`` bytes for already-predicted integer levels."""
    return ModelParams.build(
        {
            "intra": bool(intra),
            "pose": [int(v) for v in pose_levels],
            "contours": [
                {"changed": bool(np.any(c)), "coeffs": [int(v) for v in c] if np.any(c) else None}
                for c in coeff_levels
            ],
        }
    )


def parse_params(data: bytes, name: str) -> tuple[bool, np.ndarray, np.ndarray]:
    """(intra, pose levels (5,), coefficient levels (G, 4)) of FRAME ``params`` bytes."""
    try:
        p = ModelParams.parse(data)
    except ConstructError:
        raise BitstreamError(f"{name}: malformed frame parameters") from None
    coeffs = np.array([c.coeffs if c.changed else [0] * COEFFS_PER_GROUP for c in p.contours], dtype=np.int64)
    return bool(p.intra), np.array(p.pose, dtype=np.int64), coeffs


def se_bits(k: int) -> int:
    """Length in bits of the se(v) code of ``k``."""
    return int(se_lengths(np.asarray(k)))


def se_lengths(k: np.ndarray) -> np.ndarray:
    """Lengths in bits of the se(v) codes of an integer array (elementwise :func:`se_bits`)."""
    k = np.asarray(k, dtype=np.int64)
    code_num = np.where(k > 0, 2 * k - 1, -2 * k)
    return 2 * np.frexp(code_num + 1.0)[1] - 1  # frexp's exponent is the bit length


def params_bits(data: bytes, name: str) -> dict[str, int]:
    """Bits of FRAME ``params`` spent on the pose (with the intra flag), the contours, and padding."""
    _, pose, coef = parse_params(data, name)
    pose_bits = 1 + sum(se_bits(int(v)) for v in pose)
    contour_bits = sum(1 + (sum(se_bits(int(v)) for v in c) if np.any(c) else 0) for c in coef)
    return {"pose": pose_bits, "contours": contour_bits, "padding": 8 * len(data) - pose_bits - contour_bits}


def hold_levels(values: np.ndarray, steps, previous: np.ndarray, hysteresis: float) -> np.ndarray:
    """Nearest levels, except that a level stays at ``previous`` while the value lies within
    ``0.5 + hysteresis`` steps of it: tracker jitter of under a step then costs no bits."""
    scaled = np.asarray(values, dtype=np.float64) / steps
    nearest = np.rint(scaled).astype(np.int64)
    return np.where(np.abs(scaled - previous) <= 0.5 + hysteresis, previous, nearest)


class ParamEncoder:
    """Quantises and codes each frame's parameters, intra every ``intra_period`` frames.

    ``hysteresis`` (in steps, encoder-side only) keeps a level unchanged while the measured
    value stays within 0.5 + hysteresis steps of it, so the reconstruction error is at most
    0.5 + hysteresis steps.
    """

    def __init__(self, quantiser: Quantiser, intra_period: int, hysteresis: float = 0.0):
        if intra_period < 1:
            raise ValueError("intra_period must be at least 1")
        if not 0 <= hysteresis < 10:
            raise ValueError("hysteresis must be in [0, 10) steps")
        self.quantiser = quantiser
        self.intra_period = intra_period
        self.hysteresis = hysteresis
        self._since_intra: int | None = None
        self._prev = (np.zeros(POSE_PARAMS, np.int64), np.zeros((CONTOUR_GROUPS, COEFFS_PER_GROUP), np.int64))

    def force_intra(self) -> None:
        """Make the next packet intra (after a new keyframe)."""
        self._since_intra = None

    @property
    def previous_levels(self) -> tuple[np.ndarray, np.ndarray]:
        """The levels of the last coded frame (zero at the start): the inter prediction."""
        return self._prev

    def pose_levels(self, pose) -> np.ndarray:
        """Quantised levels of a pose, with the encoder's hysteresis."""
        return hold_levels(pose, self.quantiser.pose_steps, self._prev[0], self.hysteresis)

    def coeff_levels(self, coeffs) -> np.ndarray:
        """Quantised levels of the contour coefficients, with the encoder's hysteresis."""
        shaped = np.reshape(coeffs, self._prev[1].shape)
        return hold_levels(shaped, self.quantiser.contour_step, self._prev[1], self.hysteresis)

    def encode(self, pose, coeffs) -> tuple[bytes, np.ndarray, np.ndarray]:
        """Coded params and the reconstructed (dequantised) pose and coefficients."""
        return self.encode_levels(self.pose_levels(pose), self.coeff_levels(coeffs))

    def encode_levels(self, q_pose: np.ndarray, q_coef: np.ndarray) -> tuple[bytes, np.ndarray, np.ndarray]:
        """Code chosen levels; returns the params and the dequantised pose and coefficients."""
        intra = self._since_intra is None or self._since_intra + 1 >= self.intra_period
        if intra:
            data = build_params(True, q_pose, q_coef)
            self._since_intra = 0
        else:
            data = build_params(False, q_pose - self._prev[0], q_coef - self._prev[1])
            self._since_intra += 1
        self._prev = (q_pose, q_coef)
        return (data, *self.quantiser.dequantise(q_pose, q_coef))


class ParamDecoder:
    """Decodes each frame's parameters, predicting inter packets from the previous frame."""

    def __init__(self, quantiser: Quantiser):
        self.quantiser = quantiser
        self._prev = (np.zeros(POSE_PARAMS, np.int64), np.zeros((CONTOUR_GROUPS, COEFFS_PER_GROUP), np.int64))

    def reset(self) -> None:
        """Forget the prediction state (at a new keyframe)."""
        self._prev = (np.zeros(POSE_PARAMS, np.int64), np.zeros((CONTOUR_GROUPS, COEFFS_PER_GROUP), np.int64))

    def decode(self, data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Pose (5,) and contour coefficients (G, 4) of one FRAME packet's params."""
        intra, pose, coef = parse_params(data, name)
        if not intra:
            pose, coef = pose + self._prev[0], coef + self._prev[1]
        self._prev = (pose, coef)
        return self.quantiser.dequantise(pose, coef)

    def current(self) -> tuple[np.ndarray, np.ndarray]:
        """The last decoded values: what a concealed frame repeats."""
        return self.quantiser.dequantise(*self._prev)


def _clamped(value: float, step: float, lo: int, hi: int, what: str) -> int:
    q = int(np.rint(value / step))
    if not lo <= q <= hi:
        raise BitstreamError(f"keyframe fit: {what} {value:.4g} is outside the codable range")
    return q


def encode_fit(fit: KeyframeFit) -> bytes:
    """KEYFRAME ``fit`` bytes of a keyframe fit (quantised with the fixed FIT_* steps)."""
    levels = np.rint(fit.offsets / FIT_OFFSET_STEP).astype(np.int64)
    return FitPayload.build(
        {
            "scale_q": _clamped(fit.scale, FIT_SCALE_STEP, 1, 65535, "scale"),
            "roll_q": _clamped(fit.roll, FIT_ROLL_STEP, -32768, 32767, "roll"),
            "origin_x_q": _clamped(fit.origin[0], FIT_ORIGIN_STEP, -32768, 32767, "origin x"),
            "origin_y_q": _clamped(fit.origin[1], FIT_ORIGIN_STEP, -32768, 32767, "origin y"),
            "vertex_count": len(levels),
            "offsets": [
                {"moved": bool(np.any(d)), "d": [int(v) for v in d] if np.any(d) else None} for d in levels
            ],
        }
    )


def decode_fit(data: bytes, name: str) -> KeyframeFit:
    """The keyframe fit of KEYFRAME ``fit`` bytes."""
    try:
        p = FitPayload.parse(data)
    except ConstructError:
        raise BitstreamError(f"{name}: malformed keyframe fit") from None
    if p.scale_q == 0:
        raise BitstreamError(f"{name}: keyframe fit has a zero scale")
    offsets = np.array([o.d if o.moved else [0, 0] for o in p.offsets], dtype=np.float64).reshape(-1, 2)
    return KeyframeFit(
        p.scale_q * FIT_SCALE_STEP,
        p.roll_q * FIT_ROLL_STEP,
        np.array([p.origin_x_q, p.origin_y_q]) * FIT_ORIGIN_STEP,
        offsets * FIT_OFFSET_STEP,
    )


def quantised_fit(fit: KeyframeFit) -> KeyframeFit:
    """The fit as a decoder will see it (what the encoder must work from)."""
    return decode_fit(encode_fit(fit), "fit")
