"""What the base layer's low delay costs: SVT-AV1 on a clip's frames at a reduced frame rate,
low-delay against random-access prediction, constant bit rate against constant quality.

    .venv/bin/python tools/base_layer_structures.py [--clip suzie_qcif_120f] [--step 2] [--half]

Codes every ``step``-th frame (at ``--half``, downsampled by 2 and upsampled back with the
decoder's filter, spec §4.1.1) with each structure, decodes with dav1d, holds each picture for
``step`` frames and prints kbit/s and face PSNR Y (face box = bounding box of the reference
landmarks): the base layer of appearance mode alone, without the face model between pictures.
"""

from __future__ import annotations

import argparse
import os
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("SVT_LOG", "1")

import av  # noqa: E402

from codec.bench.face_box import face_box_from_landmarks  # noqa: E402
from codec.bitstream.picture import frame_of, upsample2  # noqa: E402
from codec.encoding.pictures import downsample2, video_frame  # noqa: E402
from codec.files.y4m import Y4MReader  # noqa: E402

#: name -> (svtav1-params, CRF or None for constant bit rate at --kbps)
STRUCTURES = {
    "low delay, CBR (appearance mode before its CRF)": ("tune=1:lp=1:pred-struct=1:rc=2", None),
    "low delay, CRF": ("tune=1:lp=1:pred-struct=1", True),
    "random access, CRF (the peers')": ("tune=1:lp=1", True),
}


def run(frames, step: int, half: bool, fps: Fraction, params: str, crf: int | None, kbps: float):
    pictures = [downsample2(f) if half else f for f in frames[::step]]
    h, w = pictures[0].y.shape
    ctx = av.CodecContext.create("libsvtav1", "w")
    ctx.width, ctx.height, ctx.pix_fmt = w, h, "yuv420p"
    ctx.framerate, ctx.time_base, ctx.gop_size = fps / step, step / fps, 1 << 30
    options = {"preset": "4", "svtav1-params": params}
    if crf is None:
        ctx.bit_rate = int(kbps * 1000)
    else:
        options["crf"] = str(crf)
    ctx.options = options
    packets = []
    for i, f in enumerate(pictures):
        p = video_frame(f)
        p.pts = i
        packets += ctx.encode(p)
    packets += ctx.encode(None)
    dec = av.CodecContext.create("libdav1d", "r")
    out = [o for p in packets for o in dec.decode(p)] + list(dec.decode(None))
    decoded = [frame_of(o, w, h, "base", "picture") for o in out]
    decoded = [upsample2(f) for f in decoded] if half else decoded
    return sum(p.size for p in packets) * 8 / (len(frames) / float(fps)) / 1000, decoded


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    p.add_argument("--clip", default="suzie_qcif_120f")
    p.add_argument("--step", type=int, default=2)
    p.add_argument("--half", action="store_true")
    p.add_argument("--crf", type=int, default=57)
    p.add_argument("--kbps", type=float, default=6.0, help="the CBR structure's rate")
    args = p.parse_args()
    reader = Y4MReader(args.data / f"{args.clip}.y4m")
    fps, frames = reader.info.fps, list(reader)
    h, w = frames[0].y.shape
    x0, y0, x1, y1 = face_box_from_landmarks(args.data / f"{args.clip}.landmarks.npz", w, h)
    print(f"{args.clip}, every {args.step} frames, {'half' if args.half else 'full'} size, preset 4")
    print("| structure | kbit/s | face PSNR Y dB |\n|---|---:|---:|")
    for name, (params, crf) in STRUCTURES.items():
        kbps, decoded = run(frames, args.step, args.half, fps, params, args.crf if crf else None, args.kbps)
        psnr = [10 * np.log10(255 ** 2 / max(1e-9, np.mean(
                    (f.y[y0:y1, x0:x1].astype(float)
                     - decoded[min(i // args.step, len(decoded) - 1)].y[y0:y1, x0:x1]) ** 2)))
                for i, f in enumerate(frames)]
        print(f"| {name} | {kbps:.2f} | {np.mean(psnr):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
