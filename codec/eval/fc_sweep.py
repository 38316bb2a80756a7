"""fc's side of the comparison: the sweep of :func:`codec.encode` settings, one RD point each.

A setting is a keyword dict for :func:`codec.encode`; keywords left out take encode()'s
defaults, read from its signature. The points form one curve per mode (``fc-<mode>``), and
each mode's point at the defaults (``"default": true``) is added when the sweep lacks it.
"""

from __future__ import annotations

import inspect
from typing import Sequence

__all__ = ["FC_SWEEP", "encode_defaults", "fc_curve", "fc_label", "is_default", "resolve", "with_defaults"]

#: The fc sweep: keyword dicts for :func:`codec.encode` (one RD point each). Both modes are swept
#: over the keyframe's quality (the keyframe is most of their rate), model mode at the
#: default --quality; four points a curve, enough for a cubic BD fit (each point costs an encode,
#: a decode and VMAF: about 8 s on a QCIF clip of 4 s); add ``{"mode": "model", "quality": q}``
#: entries for a parameter-quality sweep.
FC_SWEEP: list[dict] = [{"mode": mode, "keyframe_quality": q} for mode in ("freeze", "model") for q in (5, 20, 45, 90)]
#: The encode() keywords a sweep varies; the others keep their defaults.
SWEPT = ("mode", "keyframe_quality", "quality")
#: Keywords that do not apply to a mode (left out of its labels and of its default check).
UNUSED = {"freeze": ("quality",)}


def encode_defaults() -> dict:
    """:func:`codec.encode`'s defaults of the swept keywords, read from its signature."""
    from codec.encoder import encode

    params = inspect.signature(encode).parameters
    return {k: params[k].default for k in SWEPT if k in params and params[k].default is not inspect.Parameter.empty}


def resolve(kwargs: dict) -> dict:
    """``kwargs`` with encode()'s defaults filled in for the swept keywords the mode uses."""
    out = {**encode_defaults(), **kwargs}
    for k in UNUSED.get(out.get("mode"), ()):
        out.pop(k, None)
    return out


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
    """``model Q=20 q=50``: mode, keyframe quality (Q) and parameter quality (q), then the rest."""
    short = {"keyframe_quality": "Q", "quality": "q"}
    r = resolve(kwargs)
    return " ".join(str(v) if k == "mode" else f"{short.get(k, k)}={v}" for k, v in r.items())


def fc_curve(kwargs: dict) -> str:
    """The name of the curve a setting belongs to: ``fc-<mode>``."""
    return f"fc-{resolve(kwargs).get('mode', 'default')}"
