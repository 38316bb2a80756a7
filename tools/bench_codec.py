"""Encoding and decoding speed of the whole codec on the shared clips (run on demand).

    python tools/bench_codec.py [--json] [--repeat N]

For each clip in ../shared/data: encoding fps (tracking, pose search, coding, one process) in
appearance mode at its default rate and at the top of the rate range (16 kbit/s at QCIF, in
proportion to the pixels: the most base pictures), in model mode, and in model mode without the
pose search (``--no-pose-search``); decoding fps (parsing, AV1, spring mesh, warp, Y4M writing to
memory) of the default appearance stream and of the model stream; best of N runs.  Each is given by wall clock and by
this process's CPU time (``cpu``: frames per CPU-second, which other load on a shared machine
disturbs less; above the wall figure when OpenCV runs threads in parallel).
Targets: encoding >= 60 fps at QCIF and >= 30 fps at CIF in every mode; decoding >= 100 fps at
QCIF and >= 50 fps at CIF.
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
from codec.files.y4m import Y4MReader, Y4MWriter

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")
#: The top of the rate range --rate must reach at QCIF, kbit/s (in proportion at other sizes).
TOP_RATE_KBPS = 16


def timed(run, repeat: int) -> tuple[float, float]:
    """Best wall-clock and best CPU seconds of ``repeat`` calls of ``run``."""
    wall, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return min(wall), min(cpu)


def bench(clip: str, repeat: int) -> dict:
    frames = list(Y4MReader(SHARED / f"{clip}.y4m"))
    info = Y4MReader(SHARED / f"{clip}.y4m").info
    n = len(frames)
    row = {"clip": clip, "size": f"{info.width}x{info.height}", "frames": n}
    with tempfile.TemporaryDirectory() as tmp:
        appearance, model = os.path.join(tmp, "a.fcb"), os.path.join(tmp, "m.fcb")
        top = TOP_RATE_KBPS * info.width * info.height / (176 * 144)

        def decode(stream: str) -> None:
            decoder = Decoder(stream)
            writer = Y4MWriter(io.BytesIO(), decoder.info)
            for frame in decoder:
                writer.write(frame)

        runs = {
            "encode_appearance_top": lambda: encode(frames, appearance, info=info, rate=top),
            "encode_appearance": lambda: encode(frames, appearance, info=info),
            "decode_appearance": lambda: decode(appearance),  # the stream of the default encode just before
            "encode_model_no_search": lambda: encode(frames, model, info=info, mode="model", search_rounds=None),
            "encode_model": lambda: encode(frames, model, info=info, mode="model"),
            "decode_model": lambda: decode(model),
        }
        for name, run in runs.items():
            wall, cpu = timed(run, repeat)
            row[f"{name}_fps"], row[f"{name}_cpu_fps"] = n / wall, n / cpu
    return row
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
        names = [k[: -len("_fps")] for k in rows[0] if k.endswith("_fps") and not k.endswith("_cpu_fps")]
        print(f"fps by wall clock (by CPU time), best of {args.repeat}; load {load:.1f}")
        print("| clip | size | " + " | ".join(n.replace("_", " ") for n in names) + " |")
        print("|---|---|" + "---|" * len(names))
        for r in rows:
            cells = " | ".join(f"{r[n + '_fps']:.1f} ({r[n + '_cpu_fps']:.1f})" for n in names)
            print(f"| {r['clip']} | {r['size']} | {cells} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
