"""fc's side of the comparison: the sweep of :func:`codec.encode` settings, one RD point each.

A setting is a keyword dict for :func:`codec.encode` (an
:class:`~codec.encoding.config.EncoderConfig`'s fields); keywords left out take its defaults.
The points form one curve per mode (``fc-<mode>``), and
each mode's point at the defaults (``"default": true``) is added when the sweep lacks it.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Sequence

from codec.encoding.config import MODE_OPTIONS, EncoderConfig

__all__ = ["FC_SWEEP", "encode_defaults", "fc_curve", "fc_label", "for_clip", "is_default", "resolve", "with_defaults"]

#: The fc sweep: keyword dicts for :func:`codec.encode` (one RD point each). Both modes are swept
#: over the keyframe's quality (the keyframe is most of their rate), model mode at the
#: default --quality; four points a curve, enough for a cubic BD fit (each point costs an encode,
#: a decode and VMAF: about 8 s on a QCIF clip of 4 s); add ``{"mode": "model", "quality": q}``
#: entries for a parameter-quality sweep.
#: Appearance mode is swept over ``--rate`` from its lowest point to the top of the range it must
#: reach (16 kbit/s): the rates are for QCIF at 30 fps and :func:`for_clip` scales them to a clip's
#: pixels and frame rate, as appearance mode's default rate is scaled.
FC_SWEEP: list[dict] = ([{"mode": mode, "keyframe_quality": q} for mode in ("freeze", "model") for q in (5, 20, 45, 90)]
                        + [{"mode": "appearance", "rate": r} for r in (2, 3, 6, 8, 12, 16)])
#: The encode() keywords a sweep varies; the others keep their defaults.
SWEPT = ("mode", "rate", "keyframe_quality", "quality")
#: The pixels x frames per second the sweep's rates are given for (QCIF at 30 fps).
QCIF_PIXEL_RATE = 176 * 144 * 30


def for_clip(kwargs: dict, width: int, height: int, fps: float) -> dict:
    """``kwargs`` with a swept ``rate`` (kbit/s for QCIF at 30 fps) scaled to the clip's pixels
    per second, to 2 decimals."""
    if kwargs.get("rate") is None:
        return kwargs
    return {**kwargs, "rate": round(kwargs["rate"] * width * height * fps / QCIF_PIXEL_RATE, 2)}


def encode_defaults() -> dict:
    """The encoder configuration's defaults of the swept keywords."""
    defaults = {f.name: f.default for f in fields(EncoderConfig)}
    return {k: defaults[k] for k in SWEPT}


def resolve(kwargs: dict) -> dict:
    """``kwargs`` with the defaults filled in for the swept keywords the mode takes (the others
    are left out of its labels and of its default check)."""
    out = {**encode_defaults(), **kwargs}
    return {k: v for k, v in out.items() if k == "mode" or k not in SWEPT or k in MODE_OPTIONS[out["mode"]]}


def is_default(kwargs: dict) -> bool:
    """Whether ``kwargs`` encodes with encode()'s defaults, apart from the mode."""
    r = resolve(kwargs)
    return r == resolve({"mode": r.get("mode")})


def with_defaults(sweep: Sequence[dict]) -> list[dict]:
    """``sweep`` with each of its modes' point at encode()'s defaults appended where missing."""
    out = list(sweep)
    for mode in dict.fromkeys(resolve(kw).get("mode") for kw in out):
        if not any(is_default(kw) and resolve(kw).get("mode") == mode for kw in out):
            out.append({"mode": mode})
    return out


def fc_label(kwargs: dict) -> str:
    """``model Q=20 q=50``: mode, keyframe quality (Q) and parameter quality (q), then the rest;
    ``appearance 6 kbit/s q=25`` for a target rate (``appearance default rate q=25`` without)."""
    short = {"keyframe_quality": "Q", "quality": "q"}
    r = resolve(kwargs)
    def word(k, v):
        if k == "mode":
            return str(v)
        if k == "rate":
            return "default rate" if v is None else f"{v:g} kbit/s"
        return f"{short.get(k, k)}={v}"
    return " ".join(word(k, v) for k, v in r.items())


def fc_curve(kwargs: dict) -> str:
    """The name of the curve a setting belongs to: ``fc-<mode>``."""
    return f"fc-{resolve(kwargs).get('mode', 'default')}"
