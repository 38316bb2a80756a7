"""Arithmetic-coded syntax elements for construct (spec §1): ``af(c)`` flags and ``as(c)``
signed values, read from and written to one arithmetic code (:mod:`codec.bitstream.arith`).

:class:`ArithCoded` wraps a structure whose elements are :class:`AeFlag` and :class:`AeSigned`:
it takes the rest of the payload as one code and hands its subconstruct the coder in place of
the byte stream, so construct's Struct, Array and If work over decisions as they work over
bytes.  Each element names its probability context with ``select(this, history)``: ``this`` is
construct's context (the fields parsed so far), ``history`` what earlier elements left with
``remember``.
"""

from __future__ import annotations

from typing import Callable

from construct import Construct, ExplicitError, Subconstruct, stream_read_entire, stream_write

from codec.bitstream.arith import ArithmeticDecoder, ArithmeticEncoder, MalformedCode

Select = Callable[[object, dict], str]


class ArithCoded(Subconstruct):
    """The rest of the payload as one arithmetic code of the subconstruct's elements."""

    def _parse(self, stream, context, path):
        decoder = ArithmeticDecoder(stream_read_entire(stream, path))
        try:
            return self.subcon._parsereport(decoder, context, path)
        except MalformedCode as exc:
            raise ExplicitError(str(exc), path=path) from None

    def _build(self, obj, stream, context, path):
        # A caller may count the bins instead (``build(..., arith_encoder=Tally)``: tools/param_contexts.py).
        encoder = context._params.get("arith_encoder", ArithmeticEncoder)()
        built = self.subcon._build(obj, encoder, context, path)
        data = encoder.finish()
        stream_write(stream, data, len(data), path)
        return built


class AeFlag(Construct):
    """``af(kind)``: one bin, with the probability of the context ``select`` names; with
    ``remember``, the flag is left in the coder's history under that name."""

    def __init__(self, kind: str, select: Select, remember: str | None = None):
        super().__init__()
        self.kind, self.select, self.remember = kind, select, remember

    def _context(self, coder, context) -> int:
        return coder.probabilities(self.select(context, coder.history))[0]

    def _parse(self, stream, context, path):
        flag = bool(stream.decode(self._context(stream, context)))
        if self.remember:
            stream.history[self.remember] = flag
        return flag

    def _build(self, obj, stream, context, path):
        flag = bool(obj)
        stream.encode(flag, self._context(stream, context))
        if self.remember:
            stream.history[self.remember] = flag
        return flag


class AeSigned(Construct):
    """``as(kind)``: a signed value (spec §1), with the probabilities of the context ``select``
    names."""

    def __init__(self, kind: str, select: Select):
        super().__init__()
        self.kind, self.select = kind, select

    def _parse(self, stream, context, path):
        return stream.decode_signed(stream.probabilities(self.select(context, stream.history)))

    def _build(self, obj, stream, context, path):
        try:
            stream.encode_signed(int(obj), stream.probabilities(self.select(context, stream.history)))
        except ValueError as exc:
            raise ExplicitError(str(exc), path=path) from None
        return int(obj)


def fixed(context: str) -> Select:
    """A ``select`` that always names ``context``."""
    return lambda this, history: context
