"""Seed streams and mutations of .fcb streams for tools/fuzz_decoder.py and tests/test_fuzz.py.

Seeds: small FREEZE streams (16x16, 32x32), a small MODEL stream (a 32x32 synthetic keyframe
with the face model fitted rigidly) and the conformance streams except the 4096x4096 one.
Mutations: random bytes, bit flips, byte overwrites, truncations, inserted or deleted runs, and
packet-level edits with the CRCs recomputed so the damage reaches the parsers (oversized or
overlong length fields, absurd header dimensions and fields, unknown packet types, dropped /
duplicated / swapped / repeated FRAME packets, shuffled frame numbers, huge keyframe frame
numbers and END counts, random parameter bits).  :func:`repeat_frame_packets` sends FRAME
packets again in place, as a retransmitting link does: a change no decoder may see.
"""

from __future__ import annotations

import io
import random
from fractions import Fraction
from pathlib import Path

import numpy as np

from codec.bitstream.container import build_packet, crc_size, packet_crc, read_packets
from codec.bitstream.packets import Keyframe, StreamHeader
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import SIGNATURE, Mode, PacketType
from codec.bitstream.writer import FcbWriter
from codec.encoding.config import quantiser_for_quality
from codec.encoding.model_stream import ModelStreamEncoder
from codec.encoding.pictures import encode_keyframe
from codec.errors import CodecError
from codec.face.fit import KeyframeFit
from codec.face.model import default_model
from codec.frame import Frame, StreamInfo

CONFORMANCE = Path(__file__).resolve().parents[1] / "conformance" / "cases"


# ----------------------------------------------------------------------------- seed streams
def synthetic_frame(w: int, h: int, seed: int = 0) -> Frame:
    """A gradient with a dark ellipse (a 'face') and a little noise: something the keyframe codec must code."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    y = 60 + 120 * (xx + yy) / max(1, w + h - 2)
    y -= 50 * (((xx - w / 2) / (0.3 * w)) ** 2 + ((yy - h / 2) / (0.4 * h)) ** 2 < 1)
    y = np.clip(y + rng.normal(0, 3, y.shape), 0, 255).astype(np.uint8)
    return Frame(y, np.full((h // 2, w // 2), 110, np.uint8), np.full((h // 2, w // 2), 150, np.uint8))


def freeze_stream(w: int = 16, h: int = 16, frames: int = 3, quality: int = 30) -> bytes:
    buf = io.BytesIO()
    writer = FcbWriter(buf)
    writer.header(StreamHeader.for_stream(StreamInfo(w, h, Fraction(25), (1, 1), "420jpeg"), Mode.FREEZE))
    writer.keyframe(Keyframe(0, encode_keyframe(synthetic_frame(w, h), quality)))
    for _ in range(frames):
        writer.frame(writer.frames_written)
    writer.end()
    return buf.getvalue()


def model_stream(w: int = 32, h: int = 32, frames: int = 4, intra_period: int = 2, quality: int = 30,
                 rekey_at: int | None = None) -> bytes:
    """A small MODEL stream: a synthetic keyframe, the face model fitted rigidly (about w/2 wide)."""
    model = default_model()
    extent = float(np.ptp(model.vertices[:, 0]))
    fit = KeyframeFit.rigid(model, 0.5 * w / extent, 0.01, np.array([w / 2, h / 2]))
    buf = io.BytesIO()
    writer = FcbWriter(buf)
    enc = ModelStreamEncoder(writer, StreamInfo(w, h, Fraction(25), (1, 1), "420jpeg"), model,
                             quantiser_for_quality(50), quality, intra_period)
    fit = enc.keyframe(0, synthetic_frame(w, h), fit)
    rng = np.random.default_rng(1)
    for i in range(frames):
        if i == rekey_at:
            enc.keyframe(i, synthetic_frame(w, h, 1), fit)
        pose = np.array([0.05, -0.08, 0.03, 0.8, -0.5]) * np.sin(i / 2) + rng.normal(0, 0.01, 5)
        coeffs = rng.normal(0, 0.3, (4, 4))
        enc.frame(i, pose, coeffs)
    writer.end()
    return buf.getvalue()


def seed_streams(conformance: bool = True) -> dict[str, bytes]:
    """name -> seed stream bytes.  Names starting with ``model`` are MODEL streams."""
    seeds = {
        "freeze16": freeze_stream(16, 16, 3),
        "freeze32": freeze_stream(32, 32, 5),
        "model32": model_stream(32, 32, 4),
        "model32_rekey": model_stream(32, 32, 5, rekey_at=3),
    }
    if conformance and CONFORMANCE.exists():
        for folder in sorted(CONFORMANCE.iterdir()):
            path = folder / "stream.fcb"
            if path.exists() and folder.name != "largest":  # 4096x4096: a legitimately big decode
                data = path.read_bytes()
                mode = "model" if is_model(data) else "freeze"
                seeds[f"{mode}:conf/{folder.name}"] = data
    return seeds


def seed_weights(names: list[str]) -> list[float]:
    """How often each seed is picked: the small built streams most (they are fast), the
    conformance streams (up to 3000 packets, QCIF MODEL renders) 10 % of the cases together."""
    small = [n for n in names if ":" not in n or n.endswith("/smallest")]
    conf = [n for n in names if n not in small]
    freeze = [n for n in small if not n.startswith("model")]
    model = [n for n in small if n.startswith("model")]
    w = {n: 0.55 / len(freeze) for n in freeze}
    w.update({n: 0.35 / len(model) for n in model})
    w.update({n: 0.10 / len(conf) for n in conf})
    return [w[n] for n in names]


def is_model(data: bytes) -> bool:
    """Whether a (good) stream's HEADER says MODEL."""
    with FcbReader(io.BytesIO(data)) as reader:
        return reader.header.mode == Mode.MODEL


# ----------------------------------------------------------------------------- packets
def split_packets(data: bytes) -> list[tuple[int, bytes]]:
    """(type, payload) of each well-framed packet after the signature, as the container reads
    them (whatever head form a packet uses); stops at the first one that does not frame."""
    out = []
    try:
        for packet in read_packets(io.BytesIO(data[len(SIGNATURE):]), "seed"):
            out.append((int(packet.type), packet.payload))
    except CodecError:
        pass
    return out


def join_packets(packets: list[tuple[int, bytes]]) -> bytes:
    return SIGNATURE + b"".join(build_packet(t, p) for t, p in packets)


def raw_packet(ptype: int, length_bytes: bytes, payload: bytes, good_crc: bool = True) -> bytes:
    body = bytes([ptype & 0xFF]) + length_bytes + payload
    crc = packet_crc(ptype, body) if good_crc else 0
    return body + crc.to_bytes(crc_size(ptype), "little")


def leb128(value: int) -> bytes:
    out = bytearray()
    while True:
        b, value = value & 0x7F, value >> 7
        out.append(b | (0x80 if value else 0))
        if not value:
            return bytes(out)


ABSURD_U16 = (0, 1, 2, 3, 4094, 4095, 4096, 4097, 4098, 8192, 32768, 65534, 65535)
INTERESTING_VARINTS = (0, 1, 255, 256, 1 << 21, (1 << 24) - 1, 1 << 24, (1 << 24) + 1, (1 << 28) - 1, 1 << 28,
                       1 << 35, 1 << 63)


# ----------------------------------------------------------------------------- mutations
def _bytes_mutation(rng: random.Random, data: bytes) -> bytes:
    d = bytearray(data)
    kind = rng.randrange(8)
    if kind == 0 and d:  # bit flips
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(d))
            d[i] ^= 1 << rng.randrange(8)
    elif kind == 1 and d:  # byte overwrite
        for _ in range(rng.randint(1, 4)):
            d[rng.randrange(len(d))] = rng.choice((0, 1, 0x7F, 0x80, 0xFF, rng.randrange(256)))
    elif kind == 2:  # truncation
        d = d[: rng.randrange(len(d) + 1)]
    elif kind == 3:  # insert random run
        i = rng.randrange(len(d) + 1)
        d[i:i] = rng.randbytes(rng.randint(1, 16))
    elif kind == 4 and d:  # delete run
        i = rng.randrange(len(d))
        del d[i : i + rng.randint(1, 16)]
    elif kind == 5 and len(d) > 8:  # duplicate a run
        i = rng.randrange(len(d))
        d[i:i] = d[i : i + rng.randint(1, 32)]
    elif kind == 6:  # random tail
        d += rng.randbytes(rng.randint(1, 64))
    else:  # random bytes after the signature
        d = (bytearray(SIGNATURE + rng.randbytes(rng.randint(0, 64))) if rng.random() < 0.5
             else bytearray(rng.randbytes(rng.randint(0, 64))))
    return bytes(d)


def _set(payload: bytes, offset: int, value: bytes) -> bytes:
    if len(payload) < offset + len(value):
        return payload
    return payload[:offset] + value + payload[offset + len(value) :]


def _header_mutation(rng: random.Random, payload: bytes) -> bytes:
    field = rng.randrange(10)
    u16 = lambda v: int(v).to_bytes(2, "little")  # noqa: E731
    if field == 0:
        return _set(payload, 2, u16(rng.choice(ABSURD_U16)))  # width
    if field == 1:
        return _set(payload, 4, u16(rng.choice(ABSURD_U16)))  # height
    if field == 2:
        return _set(payload, 6 + 4 * rng.randrange(2), rng.choice((0, 1, 0xFFFFFFFF)).to_bytes(4, "little"))  # fps
    if field == 3:
        return _set(payload, 18, bytes([rng.choice((0, 3, 4, 255))]))  # chroma siting
    if field == 4:
        return _set(payload, 19, bytes([rng.choice((0, 1, 2, 255))]))  # mode
    if field == 5:
        return _set(payload, 0, bytes([rng.choice((0, 1, 2, 255)), rng.randrange(256)]))  # version
    if field == 6:
        return _set(payload, 20, bytes([rng.choice((0, 1, 200, 255))]))  # model_id length
    if field == 7 and len(payload) >= 6:  # quantiser steps (the last 6 bytes)
        i = len(payload) - 2 * rng.randint(1, 3)
        return _set(payload, i, u16(rng.choice((0, 1, 65535))))
    if field == 8:
        return payload[: rng.randrange(len(payload) + 1)]
    return payload + rng.randbytes(rng.randint(1, 8))  # compatible trailing bytes


def _payload_mutation(rng: random.Random, ptype: int, payload: bytes) -> bytes:
    if ptype == PacketType.HEADER:
        return _header_mutation(rng, payload)
    if ptype == PacketType.END:
        v = rng.choice(INTERESTING_VARINTS)
        return leb128(v) if rng.random() < 0.8 else rng.randbytes(rng.randint(0, 6))
    if ptype == PacketType.KEYFRAME and rng.random() < 0.4:
        kind = rng.randrange(4)
        try:
            kf = Keyframe.from_payload(payload, "seed")
        except CodecError:
            return _bytes_mutation(rng, payload)
        if kind == 0:
            return Keyframe(rng.choice(INTERESTING_VARINTS[:9]), kf.image, kf.fit).to_payload()
        if kind == 1:
            return Keyframe(kf.frame_number, _bytes_mutation(rng, kf.image), kf.fit).to_payload()
        if kind == 2:
            return Keyframe(kf.frame_number, kf.image, _bytes_mutation(rng, kf.fit)).to_payload()
        return leb128(kf.frame_number) + b"\x01" + leb128(rng.choice(INTERESTING_VARINTS)) + kf.image
    if ptype == PacketType.FRAME and payload and rng.random() < 0.5:
        if rng.random() < 0.5:
            return bytes([rng.randrange(256)]) + payload[1:]  # frame_lsb
        return payload[:1] + rng.randbytes(rng.randint(0, 12))  # random parameter bits
    return _bytes_mutation(rng, payload)


def _packet_mutation(rng: random.Random, data: bytes) -> bytes:
    packets = split_packets(data)
    if not packets:
        return _bytes_mutation(rng, data)
    kind = rng.randrange(11)
    frames = [i for i, (t, _) in enumerate(packets) if t == PacketType.FRAME]
    if kind == 0:  # mutate one payload, CRC recomputed
        i = rng.randrange(len(packets))
        t, p = packets[i]
        packets[i] = (t, _payload_mutation(rng, t, p))
    elif kind == 1 and len(packets) > 1:  # drop packets
        for _ in range(rng.randint(1, 3)):
            if packets:
                del packets[rng.randrange(len(packets))]
    elif kind == 2:  # duplicate a packet (repeated frame numbers, repeated HEADER / KEYFRAME)
        i = rng.randrange(len(packets))
        packets.insert(rng.randrange(i, len(packets) + 1), packets[i])
    elif kind == 3 and len(packets) > 1:  # swap two packets
        i, j = rng.randrange(len(packets)), rng.randrange(len(packets))
        packets[i], packets[j] = packets[j], packets[i]
    elif kind == 4:  # unknown packet type
        t = rng.choice((0x00, 0x04, 0x0E, 0x10, 0x7E, 0x80, 0xFF))
        packets.insert(rng.randrange(len(packets) + 1), (t, rng.randbytes(rng.randint(0, 40))))
    elif kind == 5 and frames:  # shuffle frame numbers
        for i in rng.sample(frames, min(len(frames), rng.randint(1, 4))):
            t, p = packets[i]
            packets[i] = (t, bytes([rng.randrange(256)]) + p[1:])
    elif kind == 6:  # change a packet's type
        i = rng.randrange(len(packets))
        packets[i] = (rng.choice((1, 2, 3, 15, rng.randrange(256))), packets[i][1])
    elif kind == 7:  # oversized or overlong length field
        i = rng.randrange(len(packets))
        t, p = packets[i]
        length = rng.choice((leb128(rng.choice(INTERESTING_VARINTS[:10])), b"\x80\x80\x80\x80\x00",
                             b"\xff\xff\xff\xff\x0f", b"\xff\xff\xff\x7f", b"\x80\x80\x80\x88\x00",
                             leb128(len(p) + rng.randint(1, 100))))
        head = join_packets(packets[:i])
        return head + raw_packet(t, length, p, rng.random() < 0.5) + join_packets(packets[i + 1 :])[len(SIGNATURE) :]
    elif kind == 8:  # a damaged CRC
        i = rng.randrange(len(packets))
        t, p = packets[i]
        return (join_packets(packets[:i]) + raw_packet(t, leb128(len(p)), p, False)
                + join_packets(packets[i + 1 :])[len(SIGNATURE) :])
    elif kind == 9:  # cut the stream at a packet boundary
        del packets[rng.randrange(len(packets) + 1) :]
    else:  # move a packet (keyframe after frames, END first, ...)
        p = packets.pop(rng.randrange(len(packets)))
        packets.insert(rng.randrange(len(packets) + 1), p)
    return join_packets(packets)


def mutate(rng: random.Random, data: bytes) -> bytes:
    for _ in range(rng.choice((1, 1, 1, 2, 2, 3, 4))):
        data = _packet_mutation(rng, data) if rng.random() < 0.65 else _bytes_mutation(rng, data)
    return data


def repeat_frame_packets(rng: random.Random, data: bytes) -> bytes | None:
    """``data`` with one to three of its intact FRAME packets each followed by 1-300 copies of
    itself (None without FRAME packets); everything else is rebuilt as :func:`split_packets` reads it."""
    packets = split_packets(data)
    frames = [i for i, (t, _) in enumerate(packets) if t == PacketType.FRAME]
    if not frames:
        return None
    copies = {i: rng.choice((1, 1, 2, 5, 300)) for i in rng.sample(frames, min(len(frames), rng.randint(1, 3)))}
    return join_packets([p for i, p in enumerate(packets) for _ in range(1 + copies.get(i, 0))])
