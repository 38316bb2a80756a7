"""Regenerate results/report.md: fc against x264, x265, libaom-AV1 and SVT-AV1 on the shared clips.

    .venv/bin/python tools/rd_report.py [--data ../shared/data] [--out results] [--jobs 2] [--from-json FILE]

Each short clip (foreman, suzie, akiyo) runs :func:`codec.bench.compare.compare` over the whole
peer grid (CRF x frame-rate divisor x size divisor, see codec/bench/peer_configs.py); each long
clip (suzie 150 frames, akiyo and bowing 300) runs fc at its defaults against x264 and libaom-AV1
(:data:`LONG_PEERS`) at the source's rate and at the conversational configurations
(:data:`LONG_GRID`), for their total and steady-state rates and the rate over time.
It writes ``report.md`` (a summary first, then each
clip with its picture strip, RD curves and rate over time), ``report.json`` (every point) and the
PNGs, and prints progress to stderr. VMAF is measured on fc's points and the points of the peers'
curves (``perceptual="curves"``).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from codec.bench.compare import (  # noqa: E402
    compare,
    default_point,
)
from codec.bench.peer_configs import CALL_MIN_FPS  # noqa: E402
from codec.bench.peers import PEERS  # noqa: E402
from codec.bench.rd_markdown import format_markdown, summary_header, summary_rows  # noqa: E402
from codec.bench.rd_plot import plot_rate_over_time, plot_rd  # noqa: E402
from codec.cli import peer_names  # noqa: E402
from codec.errors import CodecError  # noqa: E402

CLIPS = ("suzie_qcif_120f", "foreman_qcif_100f", "akiyo_cif_60f")
LONG_CLIPS = ("suzie_qcif_150f", "akiyo_cif_300f", "bowing_cif_300f")
#: The long clips' grid: the source's rate and size, and half and a third of the rate at full
#: and half size (at 25-30 fps all of them conversational, >= 10 fps and >= half size).
LONG_GRID = {"fps_divisors": (1, 2, 3), "scale_divisors": (1, 2)}
#: fc on the long clips: each mode at encode()'s defaults.
LONG_FC = [{"mode": "appearance"}, {"mode": "model"}, {"mode": "freeze"}]
#: The long clips' peers: the two fastest of the four, one per generation. CPU seconds to encode
#: akiyo_cif_60f at full rate (x264 and x265 CRF 45, AV1 CRF 57, `/usr/bin/time ffmpeg ...` with
#: the catalogue's options): x264 0.4, libaom 1.6, x265 2.8, SVT-AV1 2.9.
LONG_PEERS = ("x264", "av1")
COMMAND = ".venv/bin/python tools/rd_report.py"


def git_revision() -> str:
    """The commit measured, ``-dirty`` when files outside results/ (which this run rewrites) differ."""
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True,
                             text=True).stdout.strip() or "unknown"
        changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!results"],
                                 cwd=REPO, capture_output=True, text=True).stdout.strip()
    except OSError:
        return "unknown"
    return rev + ("-dirty" if changed else "")


def ffmpeg_version() -> str:
    try:
        out = subprocess.run(["ffmpeg", "-version"], capture_output=True, text=True).stdout
        return out.splitlines()[0].split(" Copyright")[0]
    except (OSError, IndexError):
        return "ffmpeg not found"


def long_clip_rows(results: list[dict]) -> list[str]:
    """Total and steady-state kbit/s of fc's defaults and of each peer curve's point nearest fc's rate."""
    lines = ["| clip | curve | point | total kbit/s | steady kbit/s | face PSNR Y |", "|---|---|---|---:|---:|---:|"]
    for r in results:
        fc_default = default_point(r["fc"])
        picks = [(name, p) for name, pts in r["fc"].items() for p in pts if p.get("default")]
        by_setting = {p["setting"]: (name, p) for name, pts in r["points"].items() for p in pts}
        picks += [(k, by_setting[s][1]) for k, s in r.get("nearest_fc_rate", {}).items() if s in by_setting]
        for curve, p in picks:
            star = " (default)" if p is fc_default else ""
            lines.append(f"| {r['clip']} | {curve}{star} | {p['setting']} | {p['kbps_total']:.2f} | "
                         f"{p['kbps_steady_state']:.2f} | {p['face_psnr_y']:.2f} |")
    return lines


def run_clip(ref: Path, out: Path, peers: list[str], jobs: int, long: bool, start: float) -> dict:
    """The comparison of one clip; a clip the codec cannot encode gives ``{"clip", "error"}``."""
    clip = ref.stem

    def progress(msg: str) -> None:
        print(f"rd_report: {msg}  ({time.perf_counter() - start:.0f} s)", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    options = {"fc_sweep": LONG_FC, "perceptual": "fc", **LONG_GRID} if long else {"perceptual": "curves"}
    if long:
        peers = [p for p in peers if p in LONG_PEERS]
    try:
        result = compare(ref, peers, jobs=jobs, strip=out / f"strip_{clip}.png", progress=progress, **options)
    except CodecError as exc:
        progress(f"{clip}: not compared: {exc}")
        return {"clip": clip, "error": str(exc), "long": long}
    result["reference"] = os.path.relpath(ref, REPO)
    result["seconds"] = round(time.perf_counter() - t0, 1)
    result["revision"] = git_revision()
    result["long"] = long
    result["jobs"] = jobs
    return result


def draw(result: dict, out: Path) -> None:
    plot_rd(result, out / f"rd_{result['clip']}.png")
    plot_rate_over_time(result, out / f"rate_{result['clip']}.png")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "data"), help="folder of the clips")
    ap.add_argument("--out", default=str(REPO / "results"), help="folder for report.md and the PNGs")
    ap.add_argument("--peers", type=peer_names, default=list(PEERS), help="peers (default: all)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: one per core)")
    ap.add_argument("--clips", type=lambda s: [c for c in s.split(",") if c], metavar="NAME,...",
                    help=f"only these clips (default: {', '.join(CLIPS + LONG_CLIPS)})")
    ap.add_argument("--from-json", metavar="FILE", help="redraw report.md and the PNGs from a saved report.json, "
                    "encoding nothing (the strips stay as they are)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.from_json:
        write_report(json.loads(Path(args.from_json).read_text()), out)
        return 0
    results = []
    for clip, long in [(c, False) for c in CLIPS] + [(c, True) for c in LONG_CLIPS]:
        if args.clips and clip not in args.clips:
            continue
        ref = Path(args.data) / f"{clip}.y4m"
        if not ref.exists():
            print(f"rd_report: {ref} not found, skipped", file=sys.stderr)
            continue
        results.append(run_clip(ref, out, args.peers, args.jobs, long, time.perf_counter()))
        results[-1]["command"] = COMMAND + (f" --clips {','.join(args.clips)}" if args.clips else "")
        write_report(results, out)  # after every clip: a stopped run leaves what it measured
    print(f"rd_report: wrote {out / 'report.md'}", file=sys.stderr)
    return 0


def write_report(results: list[dict], out: Path) -> None:
    """report.md, report.json and the plots of ``results``."""
    (out / "report.json").write_text(json.dumps(results, indent=1) + "\n")
    failed = [r for r in results if "error" in r]
    results = [r for r in results if "error" not in r]
    for result in results:
        draw(result, out)
    elapsed = sum(r.get("seconds", 0) for r in results)
    jobs = ", ".join(sorted({str(r.get("jobs", "?")) for r in results}))
    revs = sorted({r.get("revision", "unknown") for r in results}) or [git_revision()]
    peers_used = [p for p in PEERS if any(p in r["peers"] for r in results)]
    commands = list(dict.fromkeys(r.get("command", COMMAND) for r in results)) or [COMMAND]
    md = [
        "# fc against waveform codecs at every frame rate and size: rate-distortion report",
        "",
        f"Regenerate with {' and '.join(f'`{c}`' for c in commands)} from the repository root "
        "(it reads the clips in `../shared/data`); every number below comes from "
        f"{'that run' if len(commands) == 1 else 'those runs, one per clip group'}. "
        f"Generated {datetime.date.today().isoformat()} in {elapsed:.0f} s "
        f"({jobs} worker processes on a {os.cpu_count()}-core machine shared with other work) from revision "
        f"{', '.join(revs)} with "
        f"{ffmpeg_version()}, Python {platform.python_version()}.",
    ]
    md += [f"\n**{r['clip']} is not compared**: fc cannot encode it ({r['error']})." for r in failed]
    md += [
        "",
        "## Summary: what each curve gives at fc's default rate",
        "",
        "fc at its defaults in each mode (appearance, the default; model, the thesis's pure mode; freeze), then for "
        "each peer the best point at or below "
        "fc's default rate on three curves: **all** = the upper envelope over every configuration (CRF x frame "
        "rate x size), **conversational** = the envelope over configurations a video call would accept (>= "
        f"{CALL_MIN_FPS:g} fps and at least half the width and height), **full rate** = the source's rate and "
        "size (the classic curve). Face = the bounding box of the clip's reference landmarks. The long clips "
        "(below the short ones) ran on a smaller grid: see their section.",
        "",
        *summary_header(),
        *[row for r in results for row in summary_rows(r)],
        "",
        "## How it is measured",
        "",
        "codec/bench/compare.py and the modules it names. fc: `codec.bench.fc_sweep.FC_SWEEP` (keyframe "
        "quality Q in model and freeze mode, `--rate` in appearance mode, scaled to the clip's pixels per second "
        "from QCIF at 30 fps) plus each mode's point at `codec.encode`'s defaults, marked (default). Peers: "
        "one keyframe (GOP longer than the clip, no scene-cut keyframes), raw elementary streams without a "
        "container (`-f h264`, `-f hevc`, `-f obu`), x264's and x265's informational SEI removed; frames dropped "
        "with ffmpeg's `framestep` (frames 0, d, 2d, ...; the encoder is told the divided frame rate) and scaled "
        "with bicubic `scale`; decoded with ffmpeg, scaled back to the source's size (bicubic) and each decoded "
        "frame repeated d times; rate = bytes over the source's duration (frames / fps). A configuration's CRF "
        "chain starts at the encoder's maximum and steps down by 6 until it passes 4x fc's default rate or a "
        "step gains < 0.4 dB of face PSNR (codec/bench/sweep.py). Quality: mean per-frame PSNR (Y, and U and V in "
        "the face box), SSIM, MS-SSIM (Wang, Simoncelli & Bovik 2003; fewer scales on planes under 176 px) on the "
        "frame and in the face box, VMAF (vmaf_v0.6.1 through vmaf-torch, checked against libvmaf) on the frame "
        "and in the box. BD deltas: codec/bench/bdrate.py, along each peer curve's points.",
        "",
        "Peer commands (ENCODE_FILTER: `framestep=d,scale=W:H:flags=bicubic`; DECODE_FILTER: the scale back):",
        "",
    ]
    for name in peers_used:
        d = next(r["peers"][name] for r in results if name in r["peers"])
        md.append(f"- **{PEERS[name].label}**, CRF {d['max_crf']} down by {d['crf_step']}: `{d['encode']}`")
        if d.get("strip_info_sei"):
            md.append(f"  then `{d['strip_info_sei']}`")
        md.append(f"  decode: `{d['decode']}`")
    longs = [r for r in results if r.get("long")]
    if longs:
        md += [
            "",
            "## Long clips: total and steady-state rates",
            "",
            f"fc at its defaults against each peer curve's point nearest fc's rate; peers {', '.join(LONG_PEERS)} "
            f"on the grid {LONG_GRID} "
            "(steady state = everything after the first access unit / keyframe packet, over the duration). The "
            "rate over time is in each clip's section.",
            "",
            *long_clip_rows(longs),
        ]
    for r in results:
        c = r["clip"]
        md += ["", format_markdown(r, plot=f"rd_{c}.png", strip=f"strip_{c}.png" if r.get("strip") else None,
                                   rate_plot=f"rate_{c}.png", heading="##")]
    (out / "report.md").write_text("\n".join(md))


if __name__ == "__main__":
    sys.exit(main())
