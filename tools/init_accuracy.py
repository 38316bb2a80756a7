"""Keyframe initialisation accuracy: codec.analysis.face_init on single frames, no tracking.

The five points of :func:`codec.analysis.face_init.initial_points` against the reference
landmarks, as the mean five-point NME (fraction of the reference inter-ocular distance) of each
frame, on the first frame of each shared QCIF clip and of akiyo_cif_60f and on frames 61, 81, 101
and 121 of bowing_cif_300f (its first frames have no face), each as it is and in every variant of
:mod:`codec.bench.variants`: 56 frames.

    .venv/bin/python tools/init_accuracy.py [--data ../shared/data] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.analysis.face_init import initial_points  # noqa: E402
from codec.bench.variants import VARIANTS, load_variant  # noqa: E402
from codec.errors import AnalysisError  # noqa: E402

#: The frames measured, per clip.
FRAMES = {"foreman_qcif_100f": (0,), "suzie_qcif_120f": (0,), "akiyo_cif_60f": (0,),
          "bowing_cif_300f": (61, 81, 101, 121)}


def measure(data: Path) -> dict:
    """Per-frame NME (None where no face is found) and their median, mean and worst."""
    rows = []
    for clip, frames in FRAMES.items():
        for variant in (None, *VARIANTS):
            video, ref5 = load_variant(clip, variant, data, max(frames) + 1)
            for i in frames:
                try:
                    points = initial_points(video[i].y).points5
                except AnalysisError:
                    rows.append({"clip": clip, "variant": variant, "frame": i, "nme": None})
                    continue
                ref = ref5[i]
                nme = float(np.linalg.norm(points - ref, axis=1).mean() / np.linalg.norm(ref[1] - ref[0]))
                rows.append({"clip": clip, "variant": variant, "frame": i, "nme": nme})
    found = np.array([r["nme"] for r in rows if r["nme"] is not None])
    return {"frames": len(rows), "found": len(found), "median": float(np.median(found)),
            "mean": float(found.mean()), "worst": float(found.max()), "per_frame": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data", help="folder of the clips")
    ap.add_argument("--json", action="store_true", help="print every frame's NME as JSON")
    args = ap.parse_args(argv)
    r = measure(args.data)
    if args.json:
        print(json.dumps(r, indent=1))
    else:
        print(f"{r['found']} of {r['frames']} frames with a face found; five-point NME median {r['median']:.3f}, "
              f"mean {r['mean']:.3f}, worst {r['worst']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
