"""The measurement behind appearance mode's rate plan: target rate x base interval x picture size.

    .venv/bin/python tools/appearance_grid.py [--clips suzie_qcif_120f,foreman_qcif_100f]
        [--rates 3,4,6,8,12,16] [--intervals 2,3,4,6] [--data ../shared/data]

For each clip, target rate (kbit/s) and base-picture interval (frames), at full and at half size,
encodes in appearance mode with that interval forced (the rest as ``fc-encode --rate`` plans it:
the parameters' share, the base layer's rate, the budget line) and prints one Markdown row: the
rate reached, the bits each base picture got on average, and face PSNR Y (face box = bounding box
of the clip's reference landmarks). ``codec.encoding.appearance``'s MIN_PICTURE_BITS and
HALF_SIZE_BELOW_BITS_PER_PIXEL come from this table (docs/appearance.md).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.bench.face_box import clip_with_face_box  # noqa: E402
from codec.encoder import encode  # noqa: E402
from codec.encoding import appearance  # noqa: E402
from codec.report.report import measure  # noqa: E402


def forced_plan(interval: int, half: bool):
    """A stand-in for :func:`appearance.plan_rate` that keeps its split of the rate but fixes the
    interval and the size."""
    def plan(target: float, width: int, height: int, fps: float) -> appearance.RatePlan:
        base = max(appearance.MIN_BASE_RATE, target - appearance.PARAM_BITS_PER_FRAME * fps)
        pictures = base - appearance.BASE_FRAMING_BITS * fps / interval
        rate = int(max(appearance.MIN_BASE_RATE, pictures))
        return appearance.RatePlan(interval, rate, half and appearance.half_size(width, height) is not None)
    return plan

def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    p.add_argument("--clips", default="suzie_qcif_120f,foreman_qcif_100f")
    p.add_argument("--rates", default="3,4,6,8,12,16")
    p.add_argument("--intervals", default="2,3,4,6")
    args = p.parse_args()
    print("| clip | size | target kbit/s | interval | kbit/s | bits a picture | face PSNR Y dB |")
    print("|---|---|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for clip in args.clips.split(","):
            ref, box = clip_with_face_box(args.data, clip)
            for half in (True, False):
                for rate in (float(r) for r in args.rates.split(",")):
                    for interval in (int(n) for n in args.intervals.split(",")):
                        appearance.plan_rate = forced_plan(interval, half)  # AppearanceLayer plans with it
                        out = Path(tmp) / "s.fcb"
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            summary = encode(ref, out, rate=rate)
                            report = measure(ref, out, box=box)
                        bits = 8 * summary.bytes_by_component.get("base", 0) / max(1, summary.base_pictures)
                        print(f"| {clip} | {'half' if half else 'full'} | {rate:g} | {interval} | "
                              f"{report['kbps']['total']:.2f} | {bits:.0f} | {report['face_psnr_y']:.2f} |", flush=True)
    return 0

if __name__ == "__main__":
    sys.exit(main())
