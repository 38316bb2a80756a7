"""The best a user could pick: the upper envelope of a codec's points over all its configurations.

A point is on the envelope when no other point has a rate at most its rate and a quality at
least its quality, one of the two strictly better (it is not dominated): the envelope is the
staircase of rate against quality that a user with a rate budget would choose from.
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

__all__ = ["ENVELOPE_KEY", "best_within", "envelope", "nearest_rate", "spread"]

#: The quality the envelopes are drawn on: face-region PSNR of Y.
ENVELOPE_KEY = "face_psnr_y"


def envelope(points: Iterable[dict], key: str = ENVELOPE_KEY, rate: str = "kbps_total") -> list[dict]:
    """The points not dominated in (``rate``, ``key``), by rising rate; points without a value
    for ``key`` are left out."""
    pts = sorted((p for p in points if p.get(key) is not None), key=lambda p: (p[rate], -p[key]))
    out: list[dict] = []
    for p in pts:  # at equal rates the better comes first, so the others fail the test
        if not out or p[key] > out[-1][key]:
            out.append(p)
    return out


def best_within(points: Sequence[dict], budget: float, key: str = ENVELOPE_KEY,
                rate: str = "kbps_total") -> dict | None:
    """The point of highest ``key`` among those whose rate is at most ``budget`` (None if none)."""
    within = [p for p in points if p[rate] <= budget and p.get(key) is not None]
    return max(within, key=lambda p: p[key]) if within else None


def nearest_rate(points: Sequence[dict], target: float, rate: str = "kbps_total") -> dict | None:
    """The point whose rate is nearest ``target`` on a log scale (None if none)."""
    cands = [p for p in points if p[rate] > 0]
    return min(cands, key=lambda p: abs(math.log(p[rate] / target))) if cands else None


def spread(points: Sequence[dict], count: int, keep: Sequence[dict] = (), rate: str = "kbps_total") -> list[dict]:
    """``count`` of ``points`` (sorted by rate) evenly spaced in their order, and those in ``keep``."""
    pts = sorted(points, key=lambda p: p[rate])
    if len(pts) <= count:
        return pts
    chosen = {round(i * (len(pts) - 1) / (count - 1)) for i in range(count)}
    return [p for i, p in enumerate(pts) if i in chosen or any(p is k for k in keep)]
