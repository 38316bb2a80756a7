"""Encoder policy for the MODEL parameters: which levels to code and when to code them intra.

The normative part — the quantiser, the FRAME ``params`` syntax and the decoder's prediction —
is :mod:`codec.bitstream.params`.  What lives here is the encoder's choice, which no decoder
depends on:

* *hysteresis*: a level stays where it was while the measured value stays within
  ``0.5 + hysteresis`` steps of it, so tracker jitter of under a step costs no bits;
* the *intra period*: an intra packet at least every ``intra_period`` frames, so a lost packet
  disturbs at most the frames up to the next intra packet and errors never accumulate beyond it.
"""

from __future__ import annotations

import numpy as np

from codec.bitstream.params import Quantiser, frame_fields, zero_levels

__all__ = ["hold_levels", "ParamEncoder"]


def hold_levels(values: np.ndarray, steps, previous: np.ndarray, hysteresis: float) -> np.ndarray:
    """Nearest levels, except that a level stays at ``previous`` while the value lies within
    ``0.5 + hysteresis`` steps of it: tracker jitter of under a step then costs no bits."""
    scaled = np.asarray(values, dtype=np.float64) / steps
    nearest = np.rint(scaled).astype(np.int64)
    return np.where(np.abs(scaled - previous) <= 0.5 + hysteresis, previous, nearest)


class ParamEncoder:
    """Quantises and codes each frame's parameters, intra every ``intra_period`` frames.

    ``hysteresis`` (in steps) keeps a level unchanged while the measured value stays within
    0.5 + hysteresis steps of it, so the reconstruction error is at most 0.5 + hysteresis steps.
    Arguments out of range raise ValueError.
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
        self._prev = zero_levels()

    def force_intra(self) -> None:
        """Make the next packet intra and the prediction zero levels, as a decoder's after a
        new keyframe (spec §5.1)."""
        self._since_intra = None
        self._prev = zero_levels()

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

    def encode(self, pose, coeffs) -> tuple[dict, np.ndarray, np.ndarray]:
        """The frame's coded fields (:func:`codec.bitstream.params.frame_fields`) and the
        reconstructed (dequantised) pose and coefficients."""
        return self.encode_levels(self.pose_levels(pose), self.coeff_levels(coeffs))

    def encode_levels(self, q_pose: np.ndarray, q_coef: np.ndarray) -> tuple[dict, np.ndarray, np.ndarray]:
        """Code chosen levels; returns the frame's fields and the dequantised pose and coefficients."""
        intra = self._since_intra is None or self._since_intra + 1 >= self.intra_period
        if intra:
            data = frame_fields(True, q_pose, q_coef)
            self._since_intra = 0
        else:
            data = frame_fields(False, q_pose - self._prev[0], q_coef - self._prev[1])
            self._since_intra += 1
        self._prev = (q_pose, q_coef)
        return (data, *self.quantiser.dequantise(q_pose, q_coef))
