"""Fuzz the .fcb parser and decoder: every input must end in a CodecError or a decode (with
DecodeWarning concealment where damaged) — never another exception, a hang, or a memory blow-up.

    python tools/fuzz_decoder.py --cases 100000 --seed 1            # mixed run, prints rates
    python tools/fuzz_decoder.py --seconds 600 --model-share 0.05   # by time
    python tools/fuzz_decoder.py --json                             # summary as JSON

A seeded mutation loop (atheris is not used: it does not build for this Python here).  Each case
takes a seed stream — small FREEZE streams (16x16, 32x32), a small MODEL stream (a 32x32
synthetic keyframe with the face model fitted rigidly) and the conformance streams except the
4096x4096 one — and applies one to four mutations: random bytes, bit flips, byte overwrites,
truncations, inserted or deleted runs, and packet-level edits with the CRCs recomputed so the
damage reaches the parsers (oversized or overlong length fields, absurd header dimensions and
fields, unknown packet types, dropped / duplicated / swapped / repeated FRAME packets, shuffled
frame numbers, huge keyframe frame numbers and END counts, random parameter bits).

Two layers are fuzzed:

* ``trace``: the parameter layer (:func:`codec.bitstream.param_trace.stream_trace`: framing, header, keyframe
  fit, Exp-Golomb parameters and prediction) — fast, every case;
* ``decode``: the full :class:`codec.Decoder` (WebP keyframe, face animation, concealment),
  consuming at most ``--max-frames`` frames of a stream (a stream may legitimately claim up to
  2^28 - 1 frames; the cap is counted as ``capped``).  MODEL decodes render pictures and are
  slow, so only ``--model-share`` of the cases that pick a MODEL seed are fully decoded; the
  rest go through the trace layer only.  Both counts are printed.

A *crash* is any exception other than a :class:`codec.errors.CodecError`; a *hang* is a case
over ``--case-timeout`` seconds (SIGALRM).  ``--max-memory-mb`` sets RLIMIT_AS so a blow-up
fails as a MemoryError (a crash) instead of taking the machine; the peak RSS is reported.
Crashing inputs are written to ``--crash-dir``.
"""

from __future__ import annotations

import argparse
import io
import json
import random
import resource
import signal
import sys
import time
import traceback
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from codec.bitstream.container import build_packet, crc_size, packet_crc, read_packets  # noqa: E402
from codec.bitstream.packets import Keyframe, StreamHeader  # noqa: E402
from codec.bitstream.param_trace import stream_trace  # noqa: E402
from codec.bitstream.picture import encode_keyframe  # noqa: E402
from codec.bitstream.syntax import SIGNATURE, Mode, PacketType  # noqa: E402
from codec.bitstream.writer import FcbWriter  # noqa: E402
from codec.decoder import Decoder  # noqa: E402
from codec.encoder import ModelStreamEncoder, quantiser_for_quality  # noqa: E402
from codec.errors import CodecError  # noqa: E402
from codec.face.fit import KeyframeFit  # noqa: E402
from codec.face.model import default_model  # noqa: E402
from codec.frame import Frame, StreamInfo  # noqa: E402

CONFORMANCE = REPO / "conformance" / "cases"


# ----------------------------------------------------------------------------- seed streams
def synthetic_frame(w: int, h: int, seed: int = 0) -> Frame:
    """A gradient with a dark ellipse (a 'face') and a little noise: something WebP must code."""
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
    """Whether a (good) stream's HEADER says MODEL (payload byte 19)."""
    return len(data) > 25 and data[4] == PacketType.HEADER and data[6 + 19] == Mode.MODEL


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
INTERESTING_VARINTS = (0, 1, 255, 256, 1 << 21, (1 << 24) - 1, 1 << 24, (1 << 24) + 1, (1 << 28) - 1, 1 << 28, 1 << 35, 1 << 63)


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
        d = bytearray(SIGNATURE + rng.randbytes(rng.randint(0, 64))) if rng.random() < 0.5 else bytearray(rng.randbytes(rng.randint(0, 64)))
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
            from codec.bitstream.packets import Keyframe as K

            kf = K.from_payload(payload, "seed")
        except CodecError:
            return _bytes_mutation(rng, payload)
        if kind == 0:
            return K(rng.choice(INTERESTING_VARINTS[:9]), kf.image, kf.fit).to_payload()
        if kind == 1:
            return K(kf.frame_number, _bytes_mutation(rng, kf.image), kf.fit).to_payload()
        if kind == 2:
            return K(kf.frame_number, kf.image, _bytes_mutation(rng, kf.fit)).to_payload()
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
        length = rng.choice((leb128(rng.choice(INTERESTING_VARINTS[:10])), b"\x80\x80\x80\x80\x00", b"\xff\xff\xff\xff\x0f",
                             b"\xff\xff\xff\x7f", b"\x80\x80\x80\x88\x00", leb128(len(p) + rng.randint(1, 100))))
        head = join_packets(packets[:i])
        return head + raw_packet(t, length, p, rng.random() < 0.5) + join_packets(packets[i + 1 :])[len(SIGNATURE) :]
    elif kind == 8:  # a damaged CRC
        i = rng.randrange(len(packets))
        t, p = packets[i]
        return join_packets(packets[:i]) + raw_packet(t, leb128(len(p)), p, False) + join_packets(packets[i + 1 :])[len(SIGNATURE) :]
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


# ----------------------------------------------------------------------------- harness
def decode_case(data: bytes, max_frames: int = 64) -> tuple[str, int]:
    """Fully decode ``data``; returns (outcome, frames): outcome 'ok', 'capped' or 'error'.

    Raises whatever the decoder raises other than a CodecError (a crash)."""
    n = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # DecodeWarning concealment is an allowed outcome
        try:
            decoder = Decoder(io.BytesIO(data))
            for frame in decoder:
                assert frame.y.shape == (decoder.header.height, decoder.header.width), "frame of the wrong size"
                assert frame.u.shape == (decoder.header.height // 2, decoder.header.width // 2), "chroma of the wrong size"
                n += 1
                if n >= max_frames:
                    return "capped", n
        except CodecError:
            return "error", n
    return "ok", n


def trace_case(data: bytes) -> str:
    """The parameter layer: 'ok' or 'error'; raises anything else."""
    try:
        stream_trace(io.BytesIO(data))
    except CodecError:
        return "error"
    return "ok"


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang()


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=100_000, help="stop after this many cases (default %(default)s)")
    ap.add_argument("--seconds", type=float, default=None, help="stop after this many seconds")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--model-share", type=float, default=0.1,
                    help="share of MODEL-seed cases that are fully decoded (the rest: trace only); default %(default)s")
    ap.add_argument("--max-frames", type=int, default=64, help="frames consumed per decode (default %(default)s)")
    ap.add_argument("--case-timeout", type=int, default=20, help="seconds before a case counts as a hang")
    ap.add_argument("--max-memory-mb", type=int, default=3072, help="RLIMIT_AS for the run (0: none)")
    ap.add_argument("--crash-dir", default="/tmp/fcb_fuzz_crashes")
    ap.add_argument("--report-every", type=float, default=30.0, help="seconds between progress lines")
    ap.add_argument("--json", action="store_true", help="print the summary as JSON")
    args = ap.parse_args(argv)

    if args.max_memory_mb:
        limit = args.max_memory_mb << 20
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    signal.signal(signal.SIGALRM, _alarm)
    rng = random.Random(args.seed)
    seeds = seed_streams()
    names = sorted(seeds)
    weights = seed_weights(names)
    crash_dir = Path(args.crash_dir)
    stats = {"cases": 0, "trace_cases": 0, "decode_cases": 0, "freeze_decodes": 0, "model_decodes": 0,
             "decode_ok": 0, "decode_capped": 0, "decode_error": 0, "trace_ok": 0, "trace_error": 0,
             "frames": 0, "crashes": 0, "hangs": 0}
    crash_kinds: dict[str, int] = {}
    start = last_report = time.perf_counter()
    while stats["cases"] < args.cases and (args.seconds is None or time.perf_counter() - start < args.seconds):
        name = rng.choices(names, weights)[0]
        data = mutate(rng, seeds[name])
        model = name.startswith("model")
        full = (not model) or rng.random() < args.model_share
        signal.alarm(args.case_timeout)
        try:
            stats["trace_" + trace_case(data)] += 1
            stats["trace_cases"] += 1
            if full:
                outcome, n = decode_case(data, args.max_frames)
                stats["decode_" + outcome] += 1
                stats["decode_cases"] += 1
                stats["model_decodes" if model else "freeze_decodes"] += 1
                stats["frames"] += n
        except Hang:
            stats["hangs"] += 1
            crash_dir.mkdir(parents=True, exist_ok=True)
            (crash_dir / f"hang-{stats['cases']}.fcb").write_bytes(data)
        except Exception as exc:  # noqa: BLE001 - the point of the exercise
            stats["crashes"] += 1
            key = f"{type(exc).__name__}: {str(exc)[:80]}"
            crash_kinds[key] = crash_kinds.get(key, 0) + 1
            crash_dir.mkdir(parents=True, exist_ok=True)
            path = crash_dir / f"crash-{stats['cases']}.fcb"
            path.write_bytes(data)
            if crash_kinds[key] == 1:
                print(f"CRASH {key} ({path}, seed {name})", file=sys.stderr)
                traceback.print_exc(limit=4, file=sys.stderr)
        finally:
            signal.alarm(0)
        stats["cases"] += 1
        now = time.perf_counter()
        if now - last_report > args.report_every:
            last_report = now
            el = now - start
            print(f"{stats['cases']} cases in {el:.0f} s ({stats['cases'] / el:.0f}/s), {stats['decode_cases']} full decodes "
                  f"({stats['model_decodes']} MODEL), {stats['crashes']} crashes, {stats['hangs']} hangs, "
                  f"peak RSS {peak_rss_mb():.0f} MB", file=sys.stderr, flush=True)
    elapsed = time.perf_counter() - start
    summary = dict(stats, seconds=round(elapsed, 1), cases_per_s=round(stats["cases"] / elapsed, 1),
                   decodes_per_s=round(stats["decode_cases"] / elapsed, 1), peak_rss_mb=round(peak_rss_mb(), 1),
                   rlimit_as_mb=args.max_memory_mb, seeds=names, crash_kinds=crash_kinds,
                   command="python tools/fuzz_decoder.py " + " ".join(sys.argv[1:] if argv is None else argv))
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(f"{summary['cases']} cases in {summary['seconds']} s ({summary['cases_per_s']}/s): "
              f"{summary['trace_cases']} parameter-layer traces ({stats['trace_error']} CodecError), "
              f"{summary['decode_cases']} full decodes ({stats['freeze_decodes']} FREEZE, {stats['model_decodes']} MODEL; "
              f"{stats['decode_ok']} ok, {stats['decode_capped']} capped at {args.max_frames} frames, {stats['decode_error']} CodecError), "
              f"{stats['frames']} frames; crashes {stats['crashes']}, hangs {stats['hangs']}; "
              f"peak RSS {summary['peak_rss_mb']} MB (RLIMIT_AS {args.max_memory_mb} MB)")
        for k, v in crash_kinds.items():
            print(f"  {v} x {k}")
    return 1 if stats["crashes"] or stats["hangs"] else 0


if __name__ == "__main__":
    sys.exit(main())
