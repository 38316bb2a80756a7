"""The codes of the clean-room parser (tools/cleanroom_parse.py) of the .fcb bitstream: the
varint, CRC-8 and arithmetic code of spec/bitstream.md §1 and §2.1, with the context
probabilities read from the table of §5.1 itself, and a byte reader over one payload.

Written from spec/bitstream.md alone, as the parser is; no code of the ``codec`` package.
"""

import re
from pathlib import Path

SPEC = Path(__file__).resolve().parents[1] / "spec" / "bitstream.md"


def context_table(text):
    """§5.1 "Context probabilities": context name -> probabilities of a 0 bin."""
    rows = re.findall(r"^\| `([\w.]+)` \| ([\d, ]+) \|$", text[text.index("**Context probabilities.**"):], re.M)
    return {name: [int(v) for v in probs.split(",")] for name, probs in rows}


CONTEXTS = context_table(SPEC.read_text(encoding="utf-8"))


class Reject(Exception):
    """The input is not a decodable .fcb stream (exit status 2)."""


class Truncated(Exception):
    """The stream ends inside a packet (§6 step 2)."""


class BadSyntax(Exception):
    """A payload that cannot be parsed by its syntax table."""


# ----------------------------------------------------------------- §1, §2.1
def read_varint(buf, pos):
    """Unsigned LEB128 at buf[pos]; at most 4 bytes (§1).

    Returns (value, new_pos).  Raises Truncated when buf ends inside the
    varint and BadSyntax when a 4th byte still has its continuation bit."""
    value = 0
    for i in range(4):
        if pos >= len(buf):
            raise Truncated
        b = buf[pos]
        pos += 1
        value |= (b & 0x7F) << (7 * i)
        if not b & 0x80:
            return value, pos
    raise BadSyntax("varint longer than 4 bytes")


def crc8(data):
    """CRC-8/SMBUS (§2.1): poly 0x07, init 0x00, MSB first, no final XOR."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


class ArithReader:
    """The arithmetic decoder of §1: bits MSB first, zeros past the end."""

    def __init__(self, data):
        self.data, self.pos = data, 0     # pos in bits
        self.R, self.V = 65536, 0
        for _ in range(16):
            self.V = 2 * self.V + self.bit()
        self.previous_moved = 0           # §4.2: the context of a moved flag

    def bit(self):
        b = (self.data[self.pos >> 3] >> (7 - (self.pos & 7))) & 1 if self.pos < 8 * len(self.data) else 0
        self.pos += 1
        return b

    def bin(self, p):
        s = (self.R * p) >> 8
        if self.V < s:
            b, self.R = 0, s
        else:
            b, self.V, self.R = 1, self.V - s, self.R - s
        while self.R < 32768:
            self.R, self.V = 2 * self.R, 2 * self.V + self.bit()
        return b

    def af(self, context):                # §1: a flag
        return self.bin(CONTEXTS[context][0])

    def as_(self, context):
        c = CONTEXTS[context]
        if not self.bin(c[0]):
            return 0
        negative = self.bin(128)
        z = 0
        while self.bin(c[1 + min(z, 3)]):
            z += 1
            if z > 24:
                raise BadSyntax("magnitude prefix of more than 24 one bins")
        m = 1
        for _ in range(z):
            m = 2 * m + self.bin(128)
        return -m if negative else m


class Bytes:
    """Byte reader over one payload; running off its end is BadSyntax."""

    def __init__(self, data):
        self.data, self.pos = data, 0

    def take(self, n):
        if self.pos + n > len(self.data):
            raise BadSyntax("payload too short")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def uint(self, n):
        return int.from_bytes(self.take(n), "little")

    def int16(self):
        return int.from_bytes(self.take(2), "little", signed=True)

    def varint(self):
        try:
            value, self.pos = read_varint(self.data, self.pos)
        except Truncated:
            raise BadSyntax("payload too short") from None
        return value

    def varbytes(self):
        return self.take(self.varint())

    def rest(self):
        out, self.pos = self.data[self.pos:], len(self.data)
        return out
