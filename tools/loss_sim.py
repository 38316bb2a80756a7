"""Packet loss and damage: drop or corrupt N % of a MODEL stream's packets, decode, and measure
face-region Y PSNR against the original clip.

    python tools/loss_sim.py                                   # the shared clips, real encodes
    python tools/loss_sim.py --clips suzie_qcif_120f --rates 0 10 --seeds 8 --json
    python tools/loss_sim.py --intra-periods 10 20 --damage corrupt

Streams: ``codec.encode(clip, mode=MODE, intra_period=P)`` of each shared clip (the tracker's
real encode; ``--mode``, default appearance, at its default rate: a lost BASE packet breaks
the base layer until the next keyframe or recovery point, spec §4.4; ``--recovery-periods``),
or with ``--stream FILE.fcb --reference CLIP.y4m`` a given stream.

Damage (seeded, per packet, independently with probability N %): ``drop`` removes the packet;
``duplicate`` sends it twice in a row; ``late`` sends it again LATE_BY packets after itself (a
retransmission after a round trip); ``resent`` drops it and sends it LATE_BY packets later (the
lost packet's retransmission, too late for its frames); ``corrupt`` flips one random bit
anywhere in the packet's bytes (type, length, payload or CRC) —
usually a CRC mismatch, sometimes a broken length field that ends decoding there (the rest of the
stream is then concealed as a truncation).  The HEADER and the first KEYFRAME are never touched
(without them nothing decodes: spec §6 steps 3-4, a BitstreamError).  Later keyframes (re-keys)
and the END packet may be hit; a decode that comes out short (END lost after a truncation) is
padded with its last picture, as a player would hold it.

Face region: the bounding box (end-exclusive) of all 468 reference mesh landmarks over all frames
of ``../shared/data/CLIP.landmarks.npz``.  The figure is the mean over frames of the per-frame Y
PSNR in that box (as fc-report's ``face_psnr_y``), against the original clip; ``delta`` is against
the loss-free decode of the same stream.
"""

from __future__ import annotations

import argparse
import io
import json
import random
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from codec.bitstream.container import read_packets, read_signature  # noqa: E402
from codec.bitstream.syntax import SIGNATURE, PacketType  # noqa: E402
from codec.decoder import Decoder  # noqa: E402
from codec.encoding.config import DEFAULT_INTRA_PERIOD, RECOVERY_PERIOD_S  # noqa: E402
from codec.errors import CodecError, DecodeWarning  # noqa: E402
from codec.files.y4m import Y4MReader  # noqa: E402
from codec.metrics import psnr  # noqa: E402

SHARED = REPO.parent / "shared" / "data"
CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")


def face_box(landmarks_npz: Path, width: int, height: int) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1), end-exclusive: the box of the 468 mesh landmarks over all frames."""
    pts = np.load(landmarks_npz)["landmarks"][:, :468].reshape(-1, 2)
    x0, y0 = np.floor(pts.min(0)).astype(int)
    x1, y1 = np.ceil(pts.max(0)).astype(int) + 1
    return int(max(0, x0)), int(max(0, y0)), int(min(width, x1)), int(min(height, y1))


def packet_spans(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, size, type) of each packet."""
    stream = io.BytesIO(data)
    read_signature(stream, "stream")
    return [(p.offset, p.size, p.type) for p in read_packets(stream, "stream")]


#: Mean length of a loss burst in packets, for the bursty channel (a Gilbert-Elliott channel
#: whose bad state loses every packet: it leaves the bad state with probability 1/BURST).
MEAN_BURST = 3


def hits(n: int, rate: float, rng: random.Random, channel: str) -> list[bool]:
    """Which of ``n`` packets the channel hits, at a mean ``rate``: ``random`` independently,
    ``burst`` in bursts of MEAN_BURST packets on average (the same mean rate)."""
    if channel == "random":
        return [rng.random() < rate for _ in range(n)]
    leave = 1 / MEAN_BURST
    enter = rate * leave / (1 - rate) if rate < 1 else 1.0
    bad, out = rng.random() < rate, []
    for _ in range(n):
        out.append(bad)
        bad = rng.random() >= leave if bad else rng.random() < enter
    return out


#: Packets a retransmission comes after the original (``late`` and ``resent``): a round trip of
#: about 200 ms, three packets of a default QCIF stream.
LATE_BY = 3


def damage(data: bytes, rate: float, seed: int, mode: str, channel: str = "random") -> tuple[bytes, int]:
    """The stream with packets after the HEADER and first KEYFRAME hit with probability ``rate``
    (:func:`hits`): ``drop`` removes a hit packet, ``corrupt`` flips one bit of it, ``duplicate``
    sends it twice (a retransmission), ``late`` sends it again LATE_BY packets later, ``resent``
    drops it and sends it LATE_BY packets later; returns (bytes, packets hit)."""
    rng = random.Random(seed)
    spans = packet_spans(data)
    first_key = next(i for i, (_, _, t) in enumerate(spans) if t == PacketType.KEYFRAME)
    hit_by = hits(len(spans), rate, rng, channel)
    out, hit, due = bytearray(SIGNATURE), 0, {}
    for i, (off, size, ptype) in enumerate(spans):
        packet = bytearray(data[off : off + size])
        if i > first_key and hit_by[i]:
            hit += 1
            if mode in ("late", "resent"):
                due.setdefault(i + LATE_BY, []).append(bytes(packet))
            if mode in ("drop", "resent"):
                packet = bytearray()
            elif mode == "duplicate":
                out += packet
            elif mode == "corrupt":
                bit = rng.randrange(8 * size)
                packet[bit // 8] ^= 1 << (bit % 8)
        out += packet + b"".join(due.pop(i, []))
    return bytes(out) + b"".join(p for copies in due.values() for p in copies), hit


def decode_all(data: bytes) -> tuple[list, list[int], int]:
    """(frames, concealed frame numbers, DecodeWarnings) of a stream."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DecodeWarning)
        decoder = Decoder(io.BytesIO(data))
        frames = list(decoder)
    return frames, list(decoder.concealed), sum(issubclass(w.category, DecodeWarning) for w in caught)


#: A damaged frame counts as worse than holding when its face PSNR is this far below the last
#: good frame's, held (spec §6: concealment should never show worse than a freeze).
WORSE_THAN_HELD_DB = 1.0


def padded(frames: list, count: int) -> list:
    """The first ``count`` frames of a decode, one that came out short padded with its last
    picture, as a player would hold it."""
    return frames[:count] + [frames[-1]] * (count - len(frames)) if frames else []


def worse_than_held(reference: list[np.ndarray], frames: list, per: list[float], clean: list, box) -> int:
    """How many frames of a damaged decode (``per``: their face PSNR, :func:`face_psnr`), where it
    differs from the ``clean`` decode, are more than WORSE_THAN_HELD_DB below the last frame it
    decoded as the clean one did."""
    x0, y0, x1, y1 = box
    count, good = 0, None
    for ref, shown, right, value in zip(reference, padded(frames, len(reference)), clean, per):
        if np.array_equal(shown.y, right.y):
            good = shown
        elif good is not None:
            count += int(value < psnr(ref[y0:y1, x0:x1], good.y[y0:y1, x0:x1]) - WORSE_THAN_HELD_DB)
    return count


def face_psnr(reference: list[np.ndarray], frames: list, box) -> tuple[float, list[float]]:
    x0, y0, x1, y1 = box
    if not frames:
        return float("nan"), []
    per = [psnr(ref[y0:y1, x0:x1], f.y[y0:y1, x0:x1]) for ref, f in zip(reference, padded(frames, len(reference)))]
    return float(np.mean(per)), per


def _recovery(text: str) -> float | str:
    return text if text == "default" else float(text)


def encode_stream(clip: Path, mode: str, intra_period: int, recovery: float | str, out: Path) -> dict:
    import codec

    # "default": the encoder's own choice (codec.encoding.config.RECOVERY_PERIOD_S); 0: none
    options = {"recovery_period": None if recovery == "default" else recovery} if mode == "appearance" else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = codec.encode(clip, out, mode=mode, intra_period=intra_period, **options)
    return {"frames": summary.frames, "bytes": summary.total_bytes, "keyframes": summary.keyframes}


def run(args) -> dict:
    results = []
    tmp = Path(tempfile.mkdtemp(prefix="loss_sim_"))
    jobs = []
    if args.stream:
        jobs.append((Path(args.reference).stem, Path(args.reference), Path(args.stream), (None, None)))
    else:
        for name in args.clips:
            clip = SHARED / f"{name}.y4m"
            for period in args.intra_periods:
                for recovery in args.recovery_periods if args.mode == "appearance" else [0]:
                    out = tmp / f"{name}_p{period}_r{recovery}.fcb"
                    t = time.perf_counter()
                    info = encode_stream(clip, args.mode, period, recovery, out)
                    print(f"encoded {name} intra period {period} recovery {recovery} s: {info} in "
                          f"{time.perf_counter() - t:.1f} s", file=sys.stderr)
                    jobs.append((name, clip, out, (period, recovery)))
    for name, clip, stream, (period, recovery) in jobs:
        with Y4MReader(clip) as reader:
            reference = [f.y.copy() for f in reader]
            width, height = reader.info.width, reader.info.height
        lm = SHARED / f"{name}.landmarks.npz"
        box = face_box(lm, width, height) if lm.exists() else (0, 0, width, height)
        data = stream.read_bytes()
        n_packets = len(packet_spans(data))
        clean, _, _ = decode_all(data)
        base, _ = face_psnr(reference, clean, box)
        for rate in args.rates:
            for s in range(args.seeds if rate > 0 else 1):
                damaged, hit = damage(data, rate / 100, 1000 * s + int(rate * 10), args.damage, args.channel)
                try:
                    frames, concealed, warned = decode_all(damaged)
                    value, per = face_psnr(reference, frames, box)
                    worse, error = worse_than_held(reference, frames, per, clean, box), None
                except CodecError as exc:
                    frames, concealed, warned, value, worse, error = [], [], 0, float("nan"), 0, str(exc)
                results.append({
                    "clip": name, "intra_period": period, "recovery_s": recovery, "damage": args.damage,
                    "channel": args.channel, "rate_pct": rate, "seed": s,
                    "packets": n_packets, "packets_hit": hit, "frames_decoded": len(frames),
                    "frames_concealed": len(concealed), "worse_than_held": worse,
                    "warnings": warned, "face_psnr_y": round(value, 3), "loss_free_face_psnr_y": round(base, 3),
                    "delta_db": round(value - base, 3), "error": error,
                })
        print(f"{name} intra period {period} recovery {recovery}: loss-free face PSNR {base:.2f} dB, box {box}",
              file=sys.stderr)
    return {"face_boxes": "bounding box of the 468 reference landmarks over all frames", "results": results,
            "summary": summarise(results)}


def summarise(results: list[dict]) -> list[dict]:
    rows = {}
    for r in results:
        rows.setdefault((r["clip"], r["intra_period"], r["recovery_s"], r["rate_pct"]), []).append(r)
    out = []
    for (clip, period, recovery, rate), rs in rows.items():
        d = np.array([r["delta_db"] for r in rs], float)
        out.append({"clip": clip, "intra_period": period, "recovery_s": recovery, "rate_pct": rate, "runs": len(rs),
                    "loss_free_face_psnr_y": rs[0]["loss_free_face_psnr_y"],
                    "face_psnr_y_mean": round(float(np.nanmean([r["face_psnr_y"] for r in rs])), 3),
                    "delta_db_mean": round(float(np.nanmean(d)), 3), "delta_db_worst": round(float(np.nanmin(d)), 3),
                    "concealed_mean": round(float(np.mean([r["frames_concealed"] for r in rs])), 1),
                    "worse_than_held": int(sum(r["worse_than_held"] for r in rs)),
                    "errors": sum(r["error"] is not None for r in rs)})
    return out


def table(summary: list[dict], damage_mode: str) -> str:
    lines = [f"damage: {damage_mode}",
             "| clip | intra period | recovery s | loss % | runs | face PSNR Y dB (mean) | Δ vs loss-free dB (mean) | "
             "Δ worst | concealed frames (mean) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in summary:
        lines.append(f"| {r['clip']} | {r['intra_period']} | {r['recovery_s']} | {r['rate_pct']:g} | {r['runs']} | "
                     f"{r['face_psnr_y_mean']:.2f} | "
                     f"{r['delta_db_mean']:+.2f} | {r['delta_db_worst']:+.2f} | {r['concealed_mean']:.1f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--clips", nargs="+", default=list(CLIPS))
    ap.add_argument("--stream", help="a given .fcb instead of encoding (needs --reference)")
    ap.add_argument("--reference", help="the original .y4m of --stream")
    ap.add_argument("--rates", nargs="+", type=float, default=[0, 1, 5, 10, 20], help="loss rates in %%")
    ap.add_argument("--seeds", type=int, default=5, help="seeds per non-zero rate (default %(default)s)")
    ap.add_argument("--intra-periods", nargs="+", type=int, default=[DEFAULT_INTRA_PERIOD],
                    help="encoder --intra-period values (default: the encoder's %(default)s)")
    ap.add_argument("--damage", choices=("drop", "corrupt", "duplicate", "late", "resent"), default="drop")
    ap.add_argument("--channel", choices=("random", "burst"), default="random",
                    help=f"random: packets hit independently; burst: a Gilbert-Elliott channel, "
                         f"mean burst {MEAN_BURST}")
    ap.add_argument("--mode", choices=("model", "appearance"), default="appearance",
                    help="the encodes' mode (default %(default)s)")
    ap.add_argument("--recovery-periods", nargs="+", type=_recovery, default=[0, "default"],
                    help="appearance mode: seconds between recovery points, 0 for none, 'default' for the "
                         f"encoder's choice ({RECOVERY_PERIOD_S:g} s at half size, none at full size; default "
                         "%(default)s)")
    ap.add_argument("--json", action="store_true", help="print the results (every run and the summary) as JSON")
    args = ap.parse_args(argv)
    if args.stream and not args.reference:
        ap.error("--stream needs --reference")
    t = time.perf_counter()
    report = run(args)
    report["seconds"] = round(time.perf_counter() - t, 1)
    report["command"] = "python tools/loss_sim.py " + " ".join(sys.argv[1:] if argv is None else argv)
    print(json.dumps(report, indent=1) if args.json
          else table(report["summary"], f"{args.damage}, {args.channel} channel"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
