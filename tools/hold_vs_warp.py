"""What the face model buys between base pictures: appearance mode decoded as it is, and with each
base picture held until the next instead of animated.

    .venv/bin/python tools/hold_vs_warp.py [--clips suzie_qcif_120f,foreman_qcif_100f] [--rates 3,6,12]

Encodes each clip with ``fc-encode --rate R``, decodes it twice — the decoder as it is, and the
decoder with its face model's draw replaced by the unwarped latest picture (a waveform codec at the
base layer's frame rate, the same bits) — and prints face PSNR Y of both (face box = bounding box
of the reference landmarks).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path
from unittest import mock

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.bench.face_box import clip_with_face_box  # noqa: E402
from codec.encoder import encode  # noqa: E402
from codec.frame import Frame  # noqa: E402
from codec.report.report import measure  # noqa: E402
from codec.synthesis.animator import FaceAnimator  # noqa: E402


def held(animator: FaceAnimator, vertices: np.ndarray) -> Frame:
    """The animator's texture as it is: the latest picture, not warped."""
    r = animator.renderer
    return Frame(r.y.copy(), r.uv[..., 0].copy(), r.uv[..., 1].copy())


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    p.add_argument("--clips", default="suzie_qcif_120f,foreman_qcif_100f")
    p.add_argument("--rates", default="3,6,12")
    args = p.parse_args()
    print("| clip | --rate | kbit/s | face PSNR Y, animated | held | gain dB |\n|---|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for clip in args.clips.split(","):
            ref, box = clip_with_face_box(args.data, clip)
            for rate in (float(r) for r in args.rates.split(",")):
                out = Path(tmp) / "s.fcb"
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    encode(ref, out, rate=rate)
                    animated = measure(ref, out, box=box)
                    with mock.patch.object(FaceAnimator, "draw", held):
                        hold = measure(ref, out, box=box)
                a, h = animated["face_psnr_y"], hold["face_psnr_y"]
                print(f"| {clip} | {rate:g} | {animated['kbps']['total']:.2f} | {a:.2f} | {h:.2f} | {a - h:+.2f} |",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
