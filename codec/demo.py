"""Encode, decode and report the bundled sample clip: ``python -m codec.demo [OUTDIR]``.

The sample is the first 50 frames of Foreman (QCIF, 25 fps) that ship with the package.  It is
encoded in appearance mode at its default rate and at 8 kbit/s (``--rate 8``), in the thesis's pure
model mode and as the freeze baseline; the streams, their decodes and a JSON report land in
OUTDIR (default ``fc-demo``).
"""

from __future__ import annotations

import json
import sys
from importlib import resources
from pathlib import Path

from codec.decoder import decode_to_file
from codec.encoder import encode
from codec.report.report import format_report, measure

#: Face region of the sample clip: the bounding box of the reference face landmarks over its
#: 50 frames (../shared/data/foreman_qcif_100f.landmarks.npz), end-exclusive.
SAMPLE_FACE_BOX = (48, 27, 127, 130)


#: The demo's encodes: name, encode() keywords, the fc-encode flags that give the same.
RUNS = (
    ("appearance", {}, "(defaults: appearance mode)"),
    ("appearance8", {"rate": 8}, "--rate 8"),
    ("model", {"mode": "model"}, "--mode model"),
    ("freeze", {"mode": "freeze"}, "--mode freeze"),
)


def sample_clip() -> Path:
    """Path of the bundled sample clip."""
    return Path(str(resources.files("codec") / "data" / "foreman_qcif_50f.y4m"))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    outdir = Path(argv[0] if argv else "fc-demo")
    outdir.mkdir(parents=True, exist_ok=True)
    clip = sample_clip()
    reports = {}
    for name, options, flags in RUNS:
        stream, decoded = outdir / f"sample.{name}.fcb", outdir / f"sample.{name}.y4m"
        summary = encode(clip, stream, **options)
        print(f"fc-encode {flags} {clip.name}: {summary.line()}")
        decode_to_file(stream, decoded)
        reports[name] = measure(clip, stream, decoded=decoded, box=SAMPLE_FACE_BOX)
    (outdir / "report.json").write_text(json.dumps(reports, indent=1))
    print(format_report(reports["appearance"]))
    for name, _, flags in RUNS[1:]:
        r = reports[name]
        print(f"  {flags}: {r['kbps']['total']:.3f} kbit/s, face-region PSNR Y {r['face_psnr_y']:.2f} dB")
    print(f"streams, decodes and report.json are in {outdir}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
