"""Running the comparison's encodes on a process pool: fc's sweep, each peer configuration's
CRF chain, and the pass that adds the perceptual measures to the points shown.

A configuration's chain starts at the peer's maximum CRF (its lowest rate) and steps down; it
stops after the first point above ``rate_cap`` (:func:`rate_cap`: beyond it a point can only
extend an envelope where fc's curves have no point that matters), once a step gains less than
:data:`SATURATION_DB` of face PSNR (the size or frame rate caps the quality: the dearer point is
dominated by the one before it), or at the peer's lowest CRF. A chain given explicit CRFs runs
them all.
"""

from __future__ import annotations

import concurrent.futures
import math
from pathlib import Path
from typing import Callable, Sequence

from codec.bench.envelope import ENVELOPE_KEY
from codec.bench.peer_configs import Config
from codec.bench.peers import Peer
from codec.bench.rd_points import PERCEPTUAL_KEYS, measure_decode, peer_point
from codec.report.frame_quality import Box

__all__ = ["RATE_CAP_FACTOR", "SATURATION_DB", "Pool", "peer_chain", "perceptual_of_point", "rate_cap"]

#: Face-PSNR gain below which a further CRF step is not taken, in dB: a CRF step of 6 about
#: doubles the rate and buys 1.5-3 dB where the picture is not the limit (av1 on suzie: 2-3 dB
#: a step at full size), so 0.4 dB for twice the rate is far below every envelope's slope.
SATURATION_DB = 0.4
#: How far above fc's default rate the peers' curves reach: 4 times it, a factor of 2 on either
#: side of the rates where fc's curves and the peers' compete.
RATE_CAP_FACTOR = 4.0


def rate_cap(fc_points: Sequence[dict], default_kbps: float | None) -> float:
    """The rate above which a configuration's chain stops: :data:`RATE_CAP_FACTOR` x fc's default
    rate, and not above fc's highest (infinite without fc points)."""
    highest = max((p["kbps_total"] for p in fc_points), default=math.inf)
    return highest if default_kbps is None else min(highest, RATE_CAP_FACTOR * default_kbps)


def peer_chain(peer: Peer, reference: Path, config: Config, workdir: Path, frames: int, box: Box | None,
               rate_cap: float, perceptual: bool, crfs: Sequence[int] | None = None) -> list[dict]:
    """The points of one configuration, from its lowest rate up (see the module's rule)."""
    if crfs is not None:
        return [peer_point(peer, reference, crf, config, workdir, frames, box, perceptual) for crf in crfs]
    points: list[dict] = []
    key = ENVELOPE_KEY if box is not None else "psnr_y"
    for crf in range(peer.max_crf, peer.min_crf - 1, -peer.crf_step):
        point = peer_point(peer, reference, crf, config, workdir, frames, box, perceptual)
        saturated = bool(points) and point[key] - points[-1][key] < SATURATION_DB
        points.append(point)
        if point["kbps_total"] > rate_cap or saturated:
            break
    return points


def perceptual_of_point(peer: Peer, stream: Path, config: Config, reference: Path, frames: int,
                        box: Box | None) -> dict:
    """The perceptual measures, chroma in the box and VMAF of an encoded point (the pass that
    measures only the points shown)."""
    q = measure_decode(peer, stream, config, reference, frames, box, True, f"{peer.name} {config.label()}")
    return {k: q[k] for k in PERCEPTUAL_KEYS}


def _one_thread() -> None:
    import torch

    torch.set_num_threads(1)


class Pool:
    """Runs calls on ``jobs`` worker processes (in this process for one job), results in
    submission order; ``say`` is told of each finished call."""

    def __init__(self, jobs: int, say: Callable[[str], None]):
        self.jobs, self.say = jobs, say

    def map(self, calls: list[tuple[str, Callable, tuple]]) -> list:
        """Run ``(label, function, args)`` calls; their results, in order."""
        if self.jobs <= 1 or len(calls) <= 1:
            out = []
            for i, (label, fn, args) in enumerate(calls, 1):
                self.say(f"[{i}/{len(calls)}] {label}")
                out.append(fn(*args))
            return out
        with concurrent.futures.ProcessPoolExecutor(self.jobs, initializer=_one_thread) as ex:
            futures = {ex.submit(fn, *args): i for i, (_, fn, args) in enumerate(calls)}
            done = 0
            for fut in concurrent.futures.as_completed(futures):
                done += 1
                self.say(f"[{done}/{len(calls)}] {calls[futures[fut]][0]}")
            return [fut.result() for fut in sorted(futures, key=futures.get)]

