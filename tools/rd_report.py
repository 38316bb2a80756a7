"""Regenerate results/report.md: fc against x264, x265 and AV1 on the shared clips.

    .venv/bin/python tools/rd_report.py [--data ../shared/data] [--out results] [--frames N]

For each clip in the data folder (foreman, suzie, akiyo) it runs :func:`codec.eval.compare.compare`
(fc's quality sweep and each peer's CRF sweep, see codec/eval/fc_sweep.py and peers.py), draws
``rd_<clip>.png`` beside the report, and writes ``report.md`` (Markdown tables, relative links
to the PNGs) and ``report.json`` (every point). Progress goes to stderr. It takes a few minutes.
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

from codec.cli import peer_names  # noqa: E402
from codec.eval.compare import compare  # noqa: E402
from codec.eval.peers import PEERS  # noqa: E402
from codec.eval.rd_markdown import format_markdown  # noqa: E402
from codec.eval.rd_plot import plot_rd  # noqa: E402

CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")
COMMAND = ".venv/bin/python tools/rd_report.py"


def git_revision() -> str:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=REPO, capture_output=True,
                              text=True).stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def ffmpeg_version() -> str:
    try:
        out = subprocess.run(["ffmpeg", "-version"], capture_output=True, text=True).stdout
        return out.splitlines()[0].split(" Copyright")[0]
    except (OSError, IndexError):
        return "ffmpeg not found"


def summary_table(results: list[dict]) -> list[str]:
    """Each curve's lowest-rate point per clip, as Markdown rows."""
    lines = [
        "| clip | codec | lowest kbit/s | steady kbit/s | first frame B | face PSNR | PSNR Y | SSIM Y |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        for name, pts in r["curves"].items():
            p = min(pts, key=lambda p: p["kbps_total"])
            lines.append(
                f"| {r['clip']} | {name} {p['setting']} | {p['kbps_total']:.2f} | {p['kbps_steady_state']:.2f} | "
                f"{p['bytes_first_frame']} | {p['face_psnr_y']:.2f} | {p['psnr_y']:.2f} | {p['ssim_y']:.4f} |"
            )
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "data"), help="folder of the clips")
    ap.add_argument("--out", default=str(REPO / "results"), help="folder for report.md and the PNGs")
    ap.add_argument("--peers", type=peer_names, default=list(PEERS), help="peers (default: all)")
    ap.add_argument("--frames", type=int, help="first N frames of each clip only (a quick look)")
    ap.add_argument("--from-json", metavar="FILE", help="redraw report.md and the PNGs from a saved report.json, "
                    "encoding nothing")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    start = time.perf_counter()
    if args.from_json:
        results = json.loads(Path(args.from_json).read_text())
        for result in results:
            plot_rd(result, out / f"rd_{result['clip']}.png")
    for clip in CLIPS if not args.from_json else ():
        ref = Path(args.data) / f"{clip}.y4m"
        if not ref.exists():
            print(f"rd_report: {ref} not found, skipped", file=sys.stderr)
            continue
        t0 = time.perf_counter()
        result = compare(
            ref,
            args.peers,
            frames=args.frames,
            progress=lambda msg: print(f"rd_report: {msg}  ({time.perf_counter() - start:.0f} s)", file=sys.stderr,
                                       flush=True),
        )
        result["reference"] = os.path.relpath(ref, REPO)
        result["seconds"] = round(time.perf_counter() - t0, 1)
        result["revision"] = git_revision()
        plot_rd(result, out / f"rd_{clip}.png")
        results.append(result)
    elapsed = time.perf_counter() - start if not args.from_json else sum(r.get("seconds", 0) for r in results)
    revs = [r.get("revision", "unknown") for r in results] or [git_revision()]
    if len(set(revs)) == 1:
        revision = f"revision {revs[0]}"
    else:  # others committed while it ran: say which code measured which clip
        revision = "revisions " + ", ".join(f"{r['clip']} {r.get('revision', 'unknown')}" for r in results) + (
            " (revision at the end of each clip; the tree changed during the run)")
    defaults = results[0].get("fc_defaults", {}) if results else {}
    peers_used = {p: PEERS[p] for p in args.peers}
    md = [
        "# fc against waveform codecs: rate-distortion report",
        "",
        f"Regenerate with `{COMMAND}` from the repository root"
        f"{' (this run: --frames ' + str(args.frames) + ')' if args.frames else ''}; "
        "it reads the clips in `../shared/data` and takes a few minutes. Generated "
        f"{datetime.date.today().isoformat()} in {elapsed:.0f} s from {revision} with {ffmpeg_version()}, "
        f"Python {platform.python_version()}.",
        "",
        "How it is measured (codec/eval/compare.py): fc is swept over `codec.eval.fc_sweep.FC_SWEEP`: one curve per mode "
        "(fc-freeze: keyframe only, over keyframe WebP quality Q; fc-model: the model-based mode, over Q at the "
        "default parameter quality q), plus each mode's point at `codec.encode`'s defaults "
        f"({', '.join(f'{k}={v}' for k, v in defaults.items())}), marked (default) and ★. Each peer encodes the clip with one "
        "keyframe (GOP longer than the clip, no scene-cut keyframes) over a CRF sweep up to its maximum. "
        "Rates are raw elementary streams, no container (`-f h264`, `-f hevc`, `-f obu`), over frames / fps. "
        "x264's and x265's informational SEI (encoder version and options, which no decoder needs) is removed "
        "with `filter_units` and its size shown apart (\"info SEI B\"); AV1 keeps its 2-byte temporal delimiters. "
        "Steady state = total minus the first access unit (parsed from the stream; it includes the parameter "
        "sets), over the duration; for fc, everything after the keyframe packet. Quality: mean per-frame PSNR of "
        "Y over the frame and inside the face box (bounding box of all 468 mesh points of `CLIP.landmarks.npz` "
        "over all frames), mean SSIM of Y; peers decoded with ffmpeg, everything measured with codec.eval.metrics.",
        "",
        "Peer commands (CRF swept over the listed values):",
        "",
    ]
    for name, peer in peers_used.items():
        d = results[0]["peers"][name] if results else {}
        md.append(f"- **{peer.label}**, CRF {', '.join(map(str, peer.crfs))}: `{d.get('encode', '')}`")
        if d.get("strip_info_sei"):
            md.append(f"  then `{d['strip_info_sei']}`")
    if results:
        md.append(f"- decode: `{results[0]['peers'][next(iter(peers_used))]['decode']}` (format per codec)")
    md += [
        "",
        "## The lowest rate of each curve",
        "",
        *summary_table(results),
        "",
    ]
    for r in results:
        md.append(format_markdown(r, plot=f"rd_{r['clip']}.png", heading="##"))
    (out / "report.md").write_text("\n".join(md))
    (out / "report.json").write_text(json.dumps(results, indent=1) + "\n")
    print(f"rd_report: wrote {out / 'report.md'} in {elapsed:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
