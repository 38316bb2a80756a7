"""Encoding and decoding speed of the whole codec on the shared clips (run on demand).

    python tools/bench_codec.py [--json] [--repeat N]

For each clip in ../shared/data: model-mode encoding fps (tracking, pose search, coding, one
process), the same without the pose search (``--no-pose-search``), and decoding fps (parsing,
spring mesh, warp, Y4M writing to memory), best of N runs.  Each is given by wall clock and by
this process's CPU time (``cpu``: frames per CPU-second, which other load on a shared machine
disturbs less; above the wall figure when OpenCV runs threads in parallel).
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
from codec.files.y4m import Y4MReader, Y4MWriter

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")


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
        stream = os.path.join(tmp, "s.fcb")

        def decode() -> None:
            decoder = Decoder(stream)
            writer = Y4MWriter(io.BytesIO(), decoder.info)
            for frame in decoder:
                writer.write(frame)

        runs = {
            "encode_no_search": lambda: encode(frames, stream, info=info, mode="model", search_rounds=None),
            "encode": lambda: encode(frames, stream, info=info, mode="model"),
            "decode": decode,  # the stream of the default encode just before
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
        names = ("encode", "encode_no_search", "decode")
        print(f"{'clip':<20}{'size':>9}{'frames':>8}" + "".join(f"{n + ' fps (cpu)':>26}" for n in names)
              + f"   (load {load:.1f})")
        for r in rows:
            cells = "".join(f"{r[n + '_fps']:>18.1f} ({r[n + '_cpu_fps']:5.1f})" for n in names)
            print(f"{r['clip']:<20}{r['size']:>9}{r['frames']:>8}{cells}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
