"""The results table of README.md and docs/experiments.md: each shared clip coded at
the default settings, in freeze mode,
in model mode without the pose search, in model mode, and in appearance mode (the default, at
its default rate), measured with
``fc-report``'s code against the face box of the clip's reference landmarks.

    .venv/bin/python tools/clip_table.py [--data DIR]

Prints one Markdown row per clip and mode: total kbit/s, keyframe bytes, parameter kbit/s
(pose + contours, and normalised to 30 fps), steady-state kbit/s, PSNR Y, face PSNR Y, SSIM Y.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.bench.face_box import face_box_from_landmarks  # noqa: E402
from codec.encoder import encode  # noqa: E402
from codec.report.report import measure  # noqa: E402

CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")
MODES = (("freeze", {"mode": "freeze"}), ("model `--no-pose-search`", {"mode": "model", "search_rounds": None}),
         ("model", {"mode": "model"}), ("appearance", {}))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data", help="folder of the clips")
    args = parser.parse_args()
    print("| clip | mode | total kbit/s | keyframe B | pose+contours kbit/s (at 30 fps) | steady kbit/s "
          "| PSNR Y dB | face PSNR Y dB | SSIM Y |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for clip in CLIPS:
            ref, marks = args.data / f"{clip}.y4m", args.data / f"{clip}.landmarks.npz"
            with np.load(marks) as data:
                size = int(data["width"]), int(data["height"])
            for mode, options in MODES:
                out = Path(tmp) / f"{clip}.fcb"
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    encode(ref, out, **options)
                    r = measure(ref, out, box=face_box_from_landmarks(marks, *size))
                k = r["kbps"]
                params = k["pose"] + k["contours"]  # base pictures are in the total, not here
                print(f"| {clip} | {mode} | {k['total']:.2f} | {r['bytes']['keyframe']} | {params:.2f} "
                      f"({params * 30 / r['fps']:.2f}) | {k['steady_state']:.2f} | {r['psnr']['y']:.2f} "
                      f"| {r['face_psnr_y']:.2f} | {r['ssim_y']:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
