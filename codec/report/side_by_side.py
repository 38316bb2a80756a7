"""The reference and a decode of it side by side in one Y4M video: reference on the left."""

from __future__ import annotations

import os
import warnings
from dataclasses import replace

import numpy as np

from codec.errors import CodecError, CodecWarning
from codec.files.atomic import atomic_output
from codec.files.y4m import Y4MReader, Y4MWriter
from codec.frame import Frame

__all__ = ["side_by_side"]


def side_by_side(reference: str | os.PathLike, stream: str | os.PathLike, out: str | os.PathLike,
                 decoded: str | os.PathLike | None = None) -> int:
    """Write reference | decode of ``stream`` (or the Y4M ``decoded``) to ``out``; returns the
    number of frames written (the shorter clip's, with a warning when they differ)."""
    from codec.decoder import Decoder

    with Y4MReader(reference) as ref:
        dec = Y4MReader(decoded) if decoded is not None else Decoder(stream)
        try:
            if (dec.info.width, dec.info.height) != (ref.info.width, ref.info.height):
                raise CodecError(f"{stream}: decoded size {dec.info.width}x{dec.info.height} differs from the "
                                 f"reference's {ref.info.width}x{ref.info.height}")
            info = replace(ref.info, width=2 * ref.info.width)
            n = 0
            ref_frames, dec_frames = iter(ref), iter(dec)
            with atomic_output(out) as sink:
                writer = Y4MWriter(sink, info)
                while True:
                    a, b = next(ref_frames, None), next(dec_frames, None)
                    if a is None or b is None:
                        left = a is not None or b is not None
                        break
                    writer.write(Frame(*(np.hstack([p, q]) for p, q in zip(a.planes, b.planes))))
                    n += 1
        finally:
            if isinstance(dec, Y4MReader):
                dec.close()
    if left:
        warnings.warn(f"{reference} and the decode differ in length; wrote the first {n} frames", CodecWarning)
    return n
