"""Bit-level syntax elements for construct: Exp-Golomb codes, as H.264's ue(v) and se(v).

These are used inside ``construct.Bitwise`` (or ``BitStruct``), where every bit is one byte of
value 0 or 1, most significant bit first.  ``ue`` codes an unsigned n as ``z`` zero bits, a one
bit, then the ``z`` low bits of n + 1 (z = floor(log2(n + 1))).  ``se`` maps a signed k to
2k - 1 for k > 0 and -2k otherwise, then codes that with ``ue``.
"""

from __future__ import annotations

from construct import Construct, ExplicitError, stream_read, stream_write

#: Longest accepted run of leading zeros (values below 2^24): bounds the work on damaged data.
MAX_LEADING_ZEROS = 24


class UnsignedExpGolomb(Construct):
    """ue(v): unsigned Exp-Golomb code."""

    def _parse(self, stream, context, path):
        zeros = 0
        while stream_read(stream, 1, path) == b"\x00":
            zeros += 1
            if zeros > MAX_LEADING_ZEROS:
                raise ExplicitError(f"Exp-Golomb code with more than {MAX_LEADING_ZEROS} leading zeros", path=path)
        value = 1
        for bit in stream_read(stream, zeros, path):
            value = (value << 1) | bit
        return value - 1

    def _build(self, obj, stream, context, path):
        n = int(obj)
        if n < 0 or n + 1 >= 1 << (MAX_LEADING_ZEROS + 1):
            raise ExplicitError(f"ue(v) value {n} out of range", path=path)
        code = n + 1
        z = code.bit_length() - 1
        stream_write(stream, bytes(z) + bytes((code >> i) & 1 for i in range(z, -1, -1)), 2 * z + 1, path)
        return obj


class SignedExpGolomb(Construct):
    """se(v): signed Exp-Golomb code (1, -1, 2, -2, ... map to 1, 2, 3, 4, ...)."""

    def _parse(self, stream, context, path):
        n = UeBits._parse(stream, context, path)
        return (n + 1) // 2 if n % 2 else -(n // 2)

    def _build(self, obj, stream, context, path):
        k = int(obj)
        UeBits._build(2 * k - 1 if k > 0 else -2 * k, stream, context, path)
        return obj


UeBits = UnsignedExpGolomb()
SeBits = SignedExpGolomb()
