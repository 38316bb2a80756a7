"""Fuzz the .fcb parser and decoder: every input must end in a CodecError or a decode (with
DecodeWarning concealment where damaged) — never another exception, a hang, or a memory blow-up.

    python tools/fuzz_decoder.py --cases 100000 --seed 1            # mixed run, prints rates
    python tools/fuzz_decoder.py --seconds 600 --model-share 0.05   # by time
    python tools/fuzz_decoder.py --json                             # summary as JSON

A seeded mutation loop (atheris is not used: it does not build for this Python here).  Each case
takes a seed stream and applies one to four mutations (both from tools/fuzz_streams.py): small
FREEZE and MODEL streams and the conformance streams; random bytes, bit flips, truncations,
inserted or deleted runs, and packet-level edits with the CRCs recomputed so the damage reaches
the parsers (length fields, header fields, unknown types, dropped, repeated and shuffled FRAME
packets, huge keyframe frame numbers and END counts, random parameter bits).

Two layers are fuzzed:

* ``trace``: the parameter layer (:func:`codec.bitstream.param_trace.stream_trace`: framing, header, keyframe
  fit, arithmetic-coded parameters and prediction) — fast, every case;
* ``decode``: the full :class:`codec.Decoder` (AV1 keyframe, face animation, concealment).
  FREEZE decodes run to the end; MODEL decodes render pictures and are slow, so they consume at
  most ``--max-frames`` frames (counted as ``capped``), and only ``--model-share`` of the cases
  that pick a MODEL seed are fully decoded; the rest go through the trace layer only.  Every
  decode checks that it outputs no more frames than spec §6 step 11 lets a stream of its size
  claim (END counts and keyframe numbers up to 2^28 - 1 included).

A fifth of the cases also run the *duplicate* check: the stream with some FRAME packets sent
again in place (1 to 300 copies, a retransmission) must trace, and for FREEZE decode, exactly
as the stream without them.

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
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
for path in (TOOLS.parent, TOOLS):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from fuzz_streams import join_packets, mutate, repeat_frame_packets, seed_streams, seed_weights, split_packets  # noqa: E402

from codec.bitstream.param_trace import stream_trace  # noqa: E402
from codec.bitstream.walk import conceal_bound  # noqa: E402
from codec.decoder import Decoder  # noqa: E402
from codec.errors import CodecError  # noqa: E402

#: Share of the cases that also run the duplicate check (it costs two more traces, and for
#: FREEZE two more decodes).
DUPLICATE_SHARE = 0.2
#: Fewest bytes a FRAME packet takes (short head, frame_lsb, CRC-8: spec §2.1, §5).
MIN_FRAME_PACKET = 3


# ----------------------------------------------------------------------------- harness
def output_bound(data: bytes) -> int:
    """Most frames a decoder may output for ``data`` (spec §6 step 11): its FRAME packets, at
    most one per MIN_FRAME_PACKET bytes, and the frames it may conceal for them."""
    coded = len(data) // MIN_FRAME_PACKET
    return coded + conceal_bound(coded)


def decode_case(data: bytes, max_frames: int | None = 64) -> tuple[str, int]:
    """Decode ``data``, at most ``max_frames`` frames (None: all); returns (outcome, frames):
    outcome 'ok', 'capped' or 'error'.

    Raises whatever the decoder raises other than a CodecError (a crash), and AssertionError for
    a frame of the wrong size or more frames than :func:`output_bound`."""
    n, bound = 0, output_bound(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # DecodeWarning concealment is an allowed outcome
        try:
            decoder = Decoder(io.BytesIO(data))
            for frame in decoder:
                assert frame.y.shape == (decoder.header.height, decoder.header.width), "frame of the wrong size"
                assert frame.u.shape == (decoder.header.height // 2,
                                         decoder.header.width // 2), "chroma of the wrong size"
                n += 1
                assert n <= bound, f"more than the {bound} frames spec §6 step 11 lets {len(data)} bytes claim"
                if max_frames is not None and n >= max_frames:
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


def _parsed(data: bytes, decode: bool):
    """The trace of ``data`` and, with ``decode``, the frames and concealed frames of its decode;
    'error' where either refuses the stream."""
    try:
        trace = stream_trace(io.BytesIO(data))
        if not decode:
            return trace
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            decoder = Decoder(io.BytesIO(data))
            return trace, sum(1 for _ in decoder), list(decoder.concealed)
    except CodecError:
        return "error"


def duplicate_case(rng: random.Random, data: bytes, decode: bool) -> str:
    """'ok' when ``data`` with FRAME packets sent again in place (:func:`repeat_frame_packets`)
    parses, and with ``decode`` decodes, as without them; 'skipped' without FRAME packets.
    Raises AssertionError where they differ."""
    repeated = repeat_frame_packets(rng, data)
    if repeated is None:
        return "skipped"
    assert (_parsed(join_packets(split_packets(data)), decode)
            == _parsed(repeated, decode)), "a retransmitted packet changed the output"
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
    ap.add_argument("--max-frames", type=int, default=64, help="frames consumed per MODEL decode (default %(default)s)")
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
             "frames": 0, "duplicate_checks": 0, "crashes": 0, "hangs": 0}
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
            if rng.random() < DUPLICATE_SHARE and duplicate_case(rng, data, decode=not model) == "ok":
                stats["duplicate_checks"] += 1
            if full:
                outcome, n = decode_case(data, args.max_frames if model else None)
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
            print(f"{stats['cases']} cases in {el:.0f} s ({stats['cases'] / el:.0f}/s), "
                  f"{stats['decode_cases']} full decodes "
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
              f"{summary['decode_cases']} full decodes ({stats['freeze_decodes']} FREEZE, "
              f"{stats['model_decodes']} MODEL; "
              f"{stats['decode_ok']} ok, {stats['decode_capped']} capped at {args.max_frames} frames, "
              f"{stats['decode_error']} CodecError), "
              f"{stats['frames']} frames, {stats['duplicate_checks']} duplicate checks; "
              f"crashes {stats['crashes']}, hangs {stats['hangs']}; "
              f"peak RSS {summary['peak_rss_mb']} MB (RLIMIT_AS {args.max_memory_mb} MB)")
        for k, v in crash_kinds.items():
            print(f"  {v} x {k}")
    return 1 if stats["crashes"] or stats["hangs"] else 0


if __name__ == "__main__":
    sys.exit(main())
