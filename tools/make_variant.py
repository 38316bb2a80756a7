"""Write a variant of a shared clip as a clip of its own, with its reference landmarks beside it.

The variants of :mod:`codec.bench.variants` (half size, mirrored, darker, a painted smile, ...)
exist in memory for the tracking benchmarks; written out, every tool that takes a clip and its
``CLIP.landmarks.npz`` runs on them unchanged: ``fc-report --compare`` (the peer comparison and
its BD-rates), ``tools/loss_sim.py --stream``, ``fc-encode``.

    python tools/make_variant.py suzie_qcif_120f half --out /tmp/variants
    fc-report /tmp/variants/suzie_qcif_120f-half.y4m --compare x264ld,av1ld,svtav1ld

The landmarks file holds what the shared ones do (``landmarks``, ``keypoints5``, ``width``,
``height``, ``fps``), each point moved where the variant moves it.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from codec.bench.variants import load_variant, variant_names, variant_points  # noqa: E402
from codec.files.y4m import Y4MReader, Y4MWriter  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def make_variant(clip: str, variant: str, data: Path, out: Path) -> Path:
    """Write ``out/CLIP-VARIANT.y4m`` and its ``.landmarks.npz``; returns the clip's path."""
    frames, keypoints5 = load_variant(clip, variant, data)
    with np.load(data / f"{clip}.landmarks.npz") as ref:
        width, height, fps = int(ref["width"]), int(ref["height"]), float(ref["fps"])
        landmarks = variant_points(variant, ref["landmarks"].astype(np.float64)[: len(frames)], width, height)
    with Y4MReader(data / f"{clip}.y4m") as reader:
        info = reader.info
    h, w = frames[0].y.shape
    name = f"{clip}-{variant.replace('+', '_')}"
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.y4m"
    with open(path, "wb") as stream:
        writer = Y4MWriter(stream, replace(info, width=w, height=h))
        for frame in frames:
            writer.write(frame)
    np.savez_compressed(out / f"{name}.landmarks.npz", landmarks=landmarks.astype(np.float32),
                        keypoints5=keypoints5.astype(np.float32), width=np.int64(w), height=np.int64(h),
                        fps=np.float64(fps))
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("clip", help="a shared clip's name, e.g. suzie_qcif_120f")
    p.add_argument("variant", help=f"one of {', '.join(variant_names())}, or several joined by +")
    p.add_argument("--data", type=Path, default=DATA, help="the shared clips' folder (default: ../shared/data)")
    p.add_argument("--out", type=Path, required=True, help="folder to write the clip and its landmarks to")
    args = p.parse_args(argv)
    if not (args.data / f"{args.clip}.y4m").is_file():
        p.error(f"{args.data / args.clip}.y4m not found (--data names the folder of the shared clips)")
    try:
        path = make_variant(args.clip, args.variant, args.data, args.out)
    except ValueError as exc:
        p.error(str(exc))
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
