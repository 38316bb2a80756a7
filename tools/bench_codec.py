"""Encoding and decoding speed of the whole codec on the shared clips (run on demand).

    python tools/bench_codec.py [--json] [--repeat N]

For each clip in ../shared/data: model-mode encoding fps (tracking, pose, coding, one process)
and decoding fps (parsing, spring mesh, warp, Y4M writing to memory), best of N runs.
Targets (issues 5 and 6): encoding >= 60 fps at QCIF and >= 25 fps at CIF; decoding >= 100 fps
at QCIF and >= 50 fps at CIF.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import tempfile
import time
import warnings
from pathlib import Path

from codec.decoder import Decoder
from codec.encoder import encode
from codec.y4m import Y4MReader, Y4MWriter

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")


def bench(clip: str, repeat: int) -> dict:
    frames = list(Y4MReader(SHARED / f"{clip}.y4m"))
    info = Y4MReader(SHARED / f"{clip}.y4m").info
    with tempfile.TemporaryDirectory() as tmp:
        stream = os.path.join(tmp, "s.fcb")
        enc = []
        for _ in range(repeat):
            t = time.perf_counter()
            encode(frames, stream, info=info, mode="model")
            enc.append(time.perf_counter() - t)
        dec = []
        for _ in range(repeat):
            t = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                decoder = Decoder(stream)
                writer = Y4MWriter(io.BytesIO(), decoder.info)
                for frame in decoder:
                    writer.write(frame)
            dec.append(time.perf_counter() - t)
    n = len(frames)
    return {"clip": clip, "size": f"{info.width}x{info.height}", "frames": n,
            "encode_fps": n / min(enc), "decode_fps": n / min(dec)}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--json", action="store_true")
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    rows = [bench(c, args.repeat) for c in CLIPS]
    load = os.getloadavg()[0]
    if args.json:
        print(json.dumps({"rows": rows, "loadavg_1min": load}))
    else:
        print(f"{'clip':<20}{'size':>9}{'frames':>8}{'encode fps':>12}{'decode fps':>12}   (load {load:.1f})")
        for r in rows:
            print(f"{r['clip']:<20}{r['size']:>9}{r['frames']:>8}{r['encode_fps']:>12.1f}{r['decode_fps']:>12.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
