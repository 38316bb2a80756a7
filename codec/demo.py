"""Encode, decode and report the bundled sample clip: ``python -m codec.demo [OUTDIR]``.

The sample is the first 50 frames of Foreman (QCIF, 25 fps) that ship with the package; the
stream, its decode and a JSON report land in OUTDIR (default ``fc-demo``).
"""

from __future__ import annotations

import json
import sys
from importlib import resources
from pathlib import Path

from codec.decoder import decode_to_file
from codec.encoder import encode
from codec.report import format_report, measure


def sample_clip() -> Path:
    """Path of the bundled sample clip."""
    return Path(str(resources.files("codec") / "data" / "foreman_qcif_50f.y4m"))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    outdir = Path(argv[0] if argv else "fc-demo")
    outdir.mkdir(parents=True, exist_ok=True)
    clip, stream, decoded = sample_clip(), outdir / "sample.fcb", outdir / "sample.y4m"
    summary = encode(clip, stream, mode="freeze")
    print(f"encoded {clip.name}: {summary.line()}")
    decode_to_file(stream, decoded)
    report = measure(clip, stream, decoded=decoded)
    (outdir / "report.json").write_text(json.dumps(report, indent=1))
    print(format_report(report))
    print(f"stream, decode and report.json are in {outdir}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
