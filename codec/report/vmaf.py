"""VMAF (Netflix's Video Multi-Method Assessment Fusion, model vmaf_v0.6.1) of a decoded clip,
computed frame by frame with ``vmaf-torch`` (BSD-3; it embeds the model, no download).

Debian 12's ffmpeg is built without libvmaf; PyAV's bundled FFmpeg has it, and
``tests/test_perceptual_metrics.py`` checks this module against it on the same pair of clips
(within 0.05: vmaf-torch's own agreement with libvmaf on Netflix's public clips is 0.027).

The features of each frame are ADM2 and the four VIF scales of the (reference, decoded) pair,
and motion2 of the reference: min(SAD(i, i-1), SAD(i, i+1)) of the blurred luma, 0 for the first
frame, SAD(i, i-1) for the last (libvmaf's integer_motion2). The frames are taken in chunks, so
memory stays bounded whatever the clip's length; the score is the mean over frames of the
model's prediction clipped to [0, 100], as libvmaf pools it by default.
"""

from __future__ import annotations

import numpy as np

__all__ = ["VmafAccumulator"]

#: Frames per feature batch: large enough for torch to work in bulk, small enough to hold
#: 2 x 64 CIF planes as float32 (26 MB).
CHUNK = 64


class VmafAccumulator:
    """Feed (reference, decoded) luma planes in order with :meth:`add`; :meth:`score` is the VMAF."""

    def __init__(self) -> None:
        import torch
        from vmaf_torch import VMAF

        self._torch = torch
        self._model = VMAF(clip_score=True)
        self._ref: list[np.ndarray] = []
        self._dec: list[np.ndarray] = []
        self._prev = None  # the last reference plane of the previous chunk, for its motion
        self._features: list = []  # per chunk: (adm [k, 1], sad [k, 1], vif [k, 4])

    def add(self, ref_y: np.ndarray, dec_y: np.ndarray) -> None:
        """One frame's luma planes, reference first."""
        self._ref.append(ref_y)
        self._dec.append(dec_y)
        if len(self._ref) == CHUNK:
            self._flush()

    def _flush(self) -> None:
        if not self._ref:
            return
        torch = self._torch
        ref = torch.from_numpy(np.stack(self._ref)[:, None].astype(np.float32))
        dec = torch.from_numpy(np.stack(self._dec)[:, None].astype(np.float32))
        with torch.no_grad():
            adm = self._model.compute_adm_score(ref, dec)
            vif = self._model.compute_vif_features(ref, dec)
            if self._prev is None:
                sad = self._model.motion.motion(ref)  # its first entry is 0: no previous frame
            else:
                sad = self._model.motion.motion(torch.cat([self._prev, ref]))[1:]
        self._features.append((adm, sad, vif))
        self._prev = ref[-1:]
        self._ref, self._dec = [], []

    def score(self) -> float | None:
        """Mean VMAF over the frames added (None without frames)."""
        self._flush()
        if not self._features:
            return None
        torch = self._torch
        adm, sad, vif = (torch.cat(parts) for parts in zip(*self._features))
        motion2 = torch.minimum(sad, torch.roll(sad, -1, 0))
        motion2[0] = 0
        motion2[-1] = sad[-1]
        with torch.no_grad():
            frames = self._model.predict(adm, motion2, vif)
        return float(frames.double().mean())
