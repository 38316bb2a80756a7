"""Binary arithmetic coding of the MODEL parameters (spec §1, "Arithmetic-coded syntax").

A FRAME packet's ``params`` and the offsets of a keyframe ``fit`` are each one arithmetic code:
a sequence of binary decisions ("bins"), each coded with a fixed probability from
:mod:`codec.bitstream.contexts`, so a decision that is almost always 0 (a contour that did not
move, a pose level that stayed) costs a small fraction of a bit instead of the whole bit of an
Exp-Golomb code.  The probabilities do not adapt: every packet decodes on its own, so a lost
packet costs nothing in the packets after it (the prediction of the levels, spec §5.1, is what
an intra frame refreshes).

The coder is an integer range coder with renormalisation by single bits (as the arithmetic
coders of Witten, Neal and Cleary, CACM 30(6), 1987, and of H.264's CABAC): a 16-bit range,
probabilities of a 0 bin in 1/256, the 0 bin in the lower part of the range.  Reading past the
end of the code gives zero bits, so the encoder ends the code with the fewest bits that name a
point of the final interval and drops trailing zero bytes: a group whose every bin is the more
probable 0 costs no byte at all.

A signed value ``as(c)`` is binarised as: a bin "not zero"; for a non-zero value, a sign bin
(1: negative, probability 1/2) and the magnitude |v| >= 1 as an Elias-gamma code — a prefix of
z one bins and a zero bin (z = floor(log2 |v|), at most :data:`MAX_PREFIX`), the prefix bin j
coded with the context's probability ``min(j, 3) + 1``, then the z low bits of |v| at
probability 1/2, most significant first.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from codec.bitstream.contexts import PROBABILITIES

#: Bits of the coder's range: it starts at 2^16 and is renormalised whenever it falls under 2^15.
RANGE_BITS = 16
FULL_RANGE = 1 << RANGE_BITS
HALF_RANGE = 1 << (RANGE_BITS - 1)
#: Probabilities are of a 0 bin, in 1/2^PROB_BITS (1 to 255): with a range of at least 2^15 both
#: parts of a split are then at least 128.
PROB_BITS = 8
#: Probability of the sign and suffix bins: one half.
EVEN = 1 << (PROB_BITS - 1)
#: Longest magnitude prefix a decoder accepts (|v| below 2^25): bounds the work on damaged data,
#: as the 24 leading zeros of an Exp-Golomb code did.
MAX_PREFIX = 24
#: Probabilities of a signed value's context: "not zero", then prefix bins 0, 1, 2 and 3 or later.
SIGNED_PROBABILITIES = 5


class MalformedCode(ValueError):
    """A code that no conforming writer produces (a magnitude prefix over MAX_PREFIX)."""


class ArithmeticDecoder:
    """Decodes bins from an arithmetic code; bits past the end of ``data`` read as zeros."""

    def __init__(self, data: bytes):
        self._data, self._bit = data, 0
        self.range = FULL_RANGE
        self.value = 0
        for _ in range(RANGE_BITS):
            self.value = (self.value << 1) | self._next_bit()
        #: What earlier elements left for the contexts of later ones (the previous vertex's
        #: ``moved`` flag, spec §4.2).
        self.history: dict[str, int] = {}

    def probabilities(self, context: str):
        """The probabilities of a context (:data:`codec.bitstream.contexts.PROBABILITIES`)."""
        return PROBABILITIES[context]

    def _next_bit(self) -> int:
        byte, shift = divmod(self._bit, 8)
        self._bit += 1
        return (self._data[byte] >> (7 - shift)) & 1 if byte < len(self._data) else 0

    def decode(self, p0: int) -> int:
        """One bin coded with probability ``p0``/256 of a 0."""
        split = (self.range * p0) >> PROB_BITS
        if self.value < split:
            bin_, self.range = 0, split
        else:
            bin_, self.value, self.range = 1, self.value - split, self.range - split
        while self.range < HALF_RANGE:
            self.range <<= 1
            self.value = (self.value << 1) | self._next_bit()
        return bin_

    def decode_signed(self, probabilities) -> int:
        """A signed value ``as(c)`` with the context's :data:`SIGNED_PROBABILITIES` probabilities."""
        if not self.decode(probabilities[0]):
            return 0
        negative = self.decode(EVEN)
        z = 0
        while self.decode(probabilities[1 + min(z, 3)]):
            z += 1
            if z > MAX_PREFIX:
                raise MalformedCode(f"magnitude prefix longer than {MAX_PREFIX}")
        magnitude = 1
        for _ in range(z):
            magnitude = (magnitude << 1) | self.decode(EVEN)
        return -magnitude if negative else magnitude


class ArithmeticEncoder:
    """Codes bins into the shortest code the :class:`ArithmeticDecoder` reads back.

    The interval's low end is an exact integer (Python's), so no carry needs propagating.
    """

    def __init__(self):
        self.low, self.range, self._shifts = 0, FULL_RANGE, 0
        self.history: dict[str, int] = {}

    def probabilities(self, context: str):
        """The probabilities of a context (:data:`codec.bitstream.contexts.PROBABILITIES`)."""
        return PROBABILITIES[context]

    def encode(self, bin_: int, p0: int) -> None:
        """Code one bin with probability ``p0``/256 of a 0."""
        split = (self.range * p0) >> PROB_BITS
        if bin_:
            self.low, self.range = self.low + split, self.range - split
        else:
            self.range = split
        while self.range < HALF_RANGE:
            self.low, self.range, self._shifts = self.low << 1, self.range << 1, self._shifts + 1

    def encode_signed(self, value: int, probabilities) -> None:
        """Code a signed value ``as(c)``; |value| must be below 2^(MAX_PREFIX + 1)."""
        value = int(value)
        magnitude = abs(value)
        if magnitude >> (MAX_PREFIX + 1):
            raise ValueError(f"value {value} is outside the codable range")
        self.encode(value != 0, probabilities[0])
        if not value:
            return
        self.encode(value < 0, EVEN)
        z = magnitude.bit_length() - 1
        for j in range(z):
            self.encode(1, probabilities[1 + min(j, 3)])
        self.encode(0, probabilities[1 + min(z, 3)])
        for i in range(z - 1, -1, -1):
            self.encode((magnitude >> i) & 1, EVEN)

    def finish(self) -> bytes:
        """The code: the fewest bits n for which some m / 2^n lies in the final interval, padded
        with zero bits to a byte, without trailing zero bytes (a decoder reads zeros there)."""
        total = RANGE_BITS + self._shifts  # the interval is [low, low + range) / 2^total
        for n in range(total + 1):
            unit = 1 << (total - n)
            m = -(-self.low // unit)
            if m * unit < self.low + self.range:
                break
        size = (n + 7) // 8
        return (m << (8 * size - n)).to_bytes(size, "big").rstrip(b"\0")


def bin_cost(p0: np.ndarray | int, bin_: np.ndarray | int) -> np.ndarray:
    """Information content in bits of bins coded with probability ``p0``/256 of a 0."""
    p = np.where(np.asarray(bin_) != 0, (1 << PROB_BITS) - np.asarray(p0), np.asarray(p0))
    return PROB_BITS - np.log2(p)


@cache
def _signed_bin_costs(probabilities: tuple[int, ...]) -> tuple[float, float, np.ndarray, np.ndarray]:
    """A signed context's bin costs, once per context (the pose search asks for them every
    frame): a zero; a non-zero's flag and sign; j one bins of the prefix; the prefix's final zero
    bin after j ones."""
    prefix = np.array([probabilities[1 + min(j, 3)] for j in range(MAX_PREFIX + 1)])
    ones = np.concatenate([[0.0], np.cumsum(bin_cost(prefix, 1))])  # j one bins: ones[j]
    return float(bin_cost(probabilities[0], 0)), float(bin_cost(probabilities[0], 1) + 1.0), ones, bin_cost(prefix, 0)


def signed_cost(values: np.ndarray, probabilities: tuple[int, ...]) -> np.ndarray:
    """Bits (the information content of its bins) of each signed value ``as(c)`` of ``values``:
    the flag, the sign, the prefix's z ones and its zero, and z suffix bits."""
    values = np.abs(np.asarray(values, dtype=np.int64))
    z = np.frexp(np.maximum(values, 1).astype(np.float64))[1] - 1  # floor(log2 |v|)
    zero, flag_and_sign, ones, last = _signed_bin_costs(tuple(probabilities))
    return np.where(values == 0, zero, flag_and_sign + ones[z] + last[z] + z)


class BinTally(ArithmeticEncoder):
    """An encoder that writes nothing and counts instead: the bins of each context (``counts``)
    and their information content in bits under :data:`PROBABILITIES` (``bits``), by context
    name, a value's sign and suffix bits with its context.  Build with
    ``build(..., arith_encoder=lambda: tally)``."""

    def __init__(self):
        super().__init__()
        self.counts: dict[tuple[str, int], list[int]] = {}
        self.bits: dict[str, float] = {}
        self.signed: set[str] = set()  #: the contexts of signed values (the rest code flags)
        self._value_context = ""

    def probabilities(self, context: str):
        known = PROBABILITIES.get(context)
        size = len(known) if known is not None else SIGNED_PROBABILITIES
        return [(context, k) for k in range(size)]

    def encode(self, bin_: int, p0) -> None:
        if not isinstance(p0, tuple):  # a sign or suffix bin: one bit
            self.bits[self._value_context] = self.bits.get(self._value_context, 0.0) + 1.0
            return
        self.counts.setdefault(p0, [0, 0])[int(bool(bin_))] += 1
        context, k = p0
        if context in PROBABILITIES:
            self.bits[context] = self.bits.get(context, 0.0) + float(bin_cost(PROBABILITIES[context][k], bin_))

    def encode_signed(self, value: int, probabilities) -> None:
        self._value_context = probabilities[0][0]
        self.signed.add(self._value_context)
        super().encode_signed(value, probabilities)

    def finish(self) -> bytes:
        return b""
