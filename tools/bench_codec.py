"""Does the codec keep up with a call?  fc-encode and fc-decode beside their real peers (run on demand).

    python tools/bench_codec.py [--clips A,B] [--repeat N] [--json] [-- FC-ENCODE OPTIONS]

For each clip of ../shared/data, every command runs as a user runs it (a fresh process, start-up
included, wall clock, best of N), in the same run, so that the ratios hold on any machine of the
kind:

* ``fc-encode CLIP OUT`` at the defaults (appearance mode, pose search on), against x264
  ``-preset veryslow -tune zerolatency`` on one thread (a low-delay call encoder at its best);
* ``fc-decode OUT -o OUT.y4m``, against ffmpeg decoding an AV1 stream of the same clip (SVT-AV1
  preset 8, CRF 50, decoded by libdav1d) to a Y4M file.

The targets (issue "Real time"): encoding within the clip's duration, decoding within half of it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.files.y4m import Y4MReader  # noqa: E402

SHARED = REPO.parent / "shared" / "data"
CLIPS = ("suzie_qcif_150f", "akiyo_cif_300f")
BIN = Path(sys.executable).parent


def best_wall(command: list[str], repeat: int) -> float:
    """Best wall-clock seconds of ``repeat`` runs of ``command`` (which must succeed)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return min(times)


def bench(clip: Path, repeat: int, fc_options: list[str], tmp: Path) -> dict:
    with Y4MReader(clip) as reader:
        frames, fps = reader.estimated_frames(), float(reader.info.fps)
    stream, decoded = tmp / "fc.fcb", tmp / "fc.y4m"
    av1, av1_decoded = tmp / "peer.obu", tmp / "peer.y4m"
    ffmpeg = ["ffmpeg", "-loglevel", "error", "-y"]
    subprocess.run([*ffmpeg, "-i", str(clip), "-c:v", "libsvtav1", "-preset", "8", "-crf", "50", "-f", "obu", str(av1)],
                   check=True)
    row = {
        "clip": clip.stem, "frames": frames, "duration_s": frames / fps,
        "fc_encode_s": best_wall([str(BIN / "fc-encode"), str(clip), str(stream), "-q", *fc_options], repeat),
        "x264_s": best_wall([*ffmpeg, "-i", str(clip), "-c:v", "libx264", "-preset", "veryslow", "-tune",
                             "zerolatency", "-threads", "1", "-f", "h264", str(tmp / "peer.264")], repeat),
        "fc_decode_s": best_wall([str(BIN / "fc-decode"), str(stream), "-o", str(decoded), "-q"], repeat),
        "av1_decode_s": best_wall([*ffmpeg, "-c:v", "libdav1d", "-i", str(av1), "-f", "yuv4mpegpipe",
                                   str(av1_decoded)], repeat),
    }
    row["encode_vs_x264"] = row["fc_encode_s"] / row["x264_s"]
    row["decode_vs_av1"] = row["fc_decode_s"] / row["av1_decode_s"]
    row["encode_real_time"] = row["fc_encode_s"] <= row["duration_s"]
    row["decode_half_time"] = row["fc_decode_s"] <= row["duration_s"] / 2
    return row


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--clips", default=",".join(CLIPS), help="clip names in --data (default %(default)s)")
    p.add_argument("--data", type=Path, default=SHARED)
    p.add_argument("--repeat", type=int, default=3, help="runs of each command; the best counts")
    p.add_argument("--json", action="store_true")
    p.add_argument("fc_options", nargs="*", help="options for fc-encode (after --)")
    args = p.parse_args()
    if shutil.which("ffmpeg") is None:
        print("bench_codec: needs ffmpeg (apt-get install ffmpeg)", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        rows = [bench(args.data / f"{c}.y4m", args.repeat, args.fc_options, Path(tmp)) for c in args.clips.split(",")]
    load = os.getloadavg()[0]
    if args.json:
        print(json.dumps({"rows": rows, "loadavg_1min": load, "fc_options": args.fc_options}))
        return 0
    print(f"wall clock, start-up included, best of {args.repeat}; load {load:.1f}; "
          f"fc-encode {' '.join(args.fc_options)}")
    print("| clip | duration s | fc-encode s | x264 veryslow zerolatency s | ratio | fc-decode s | ffmpeg AV1 decode s "
          "| ratio | encode ≤ duration | decode ≤ duration/2 |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|---|")
    for r in rows:
        print(f"| {r['clip']} | {r['duration_s']:.1f} | {r['fc_encode_s']:.2f} | {r['x264_s']:.2f} | "
              f"{r['encode_vs_x264']:.1f}x | {r['fc_decode_s']:.2f} | {r['av1_decode_s']:.2f} | "
              f"{r['decode_vs_av1']:.1f}x | "
              f"{'yes' if r['encode_real_time'] else 'no'} | {'yes' if r['decode_half_time'] else 'no'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
