"""Appearance-mode points at given rates: what ``fc-encode CLIP --rate R`` spends and the face
PSNR it gives, in the face box of the clip's reference landmarks (as ``fc-report --compare``
measures fc's curve), for comparing two versions of the encoder point by point.

    .venv/bin/python tools/rate_points.py CLIP.y4m:RATE [CLIP.y4m:RATE ...] [--jobs 2]

RATE is kbit/s, or ``default`` for the clip's default rate. ``CLIP.landmarks.npz`` must lie
beside each clip (``tools/make_variant.py`` writes one beside a variant). Prints one JSON line
per point, in the order they finish: clip, rate, kbit/s, face PSNR Y, PSNR Y, keyframes, base
pictures.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.bench.face_box import clip_with_face_box, landmarks_beside  # noqa: E402
from codec.encoder import encode  # noqa: E402
from codec.report.report import measure  # noqa: E402


def point(clip: str, rate: str) -> dict:
    """One encode of ``clip`` at ``rate`` and its measures."""
    box = clip_with_face_box(Path(clip).parent, Path(clip).stem)[1]
    options = {} if rate == "default" else {"rate": float(rate)}
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = Path(tmp) / "out.fcb"
        summary = encode(clip, out, **options)
        report = measure(clip, out, box=box)
    return {"clip": Path(clip).stem, "rate": rate, "kbps": round(report["kbps"]["total"], 3),
            "face_psnr_y": round(report["face_psnr_y"], 3), "psnr_y": round(report["psnr"]["y"], 3),
            "keyframes": summary.keyframes, "base_pictures": summary.base_pictures}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("points", nargs="+", metavar="CLIP.y4m:RATE", help="a clip and a rate in kbit/s, or default")
    parser.add_argument("--jobs", type=int, default=2, help="encodes at once (default 2)")
    args = parser.parse_args()
    points = [p.rsplit(":", 1) for p in args.points]
    if any(len(p) != 2 for p in points):
        parser.error("each point is CLIP.y4m:RATE")
    missing = sorted({clip for clip, _ in points if landmarks_beside(clip) is None})
    if missing:
        parser.error(f"no CLIP.landmarks.npz beside {', '.join(missing)}")
    with ProcessPoolExecutor(args.jobs) as pool:
        for done in as_completed([pool.submit(point, clip, rate) for clip, rate in points]):
            print(json.dumps(done.result()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
