"""The comparison as Markdown: what a user could get at fc's rate, the BD deltas, the curves and
their configurations, and links to the pictures."""

from __future__ import annotations

from codec.bench.compare import CURVE_KINDS, default_point
from codec.bench.envelope import best_within

__all__ = ["at_fc_rate", "format_markdown", "summary_header", "summary_rows"]

#: The point columns of the tables: header, key, format (MS-SSIM with 4 decimals).
COLUMNS = (("total kbit/s", "kbps_total", ".2f"), ("steady kbit/s", "kbps_steady_state", ".2f"),
           ("face PSNR Y", "face_psnr_y", ".2f"), ("PSNR Y", "psnr_y", ".2f"), ("face PSNR U", "face_psnr_u", ".2f"),
           ("face PSNR V", "face_psnr_v", ".2f"), ("face MS-SSIM", "face_msssim_y", ".4f"),
           ("MS-SSIM", "msssim_y", ".4f"), ("face VMAF", "face_vmaf", ".1f"), ("VMAF", "vmaf", ".1f"))
#: Columns of the summary: header, key, format.
SUMMARY = (("face PSNR Y", "face_psnr_y", ".2f"), ("face MS-SSIM", "face_msssim_y", ".4f"),
           ("face VMAF", "face_vmaf", ".1f"), ("VMAF", "vmaf", ".1f"))


def _fmt(v, spec=".2f"):
    return "–" if v is None else format(v, spec)


def _row(first: list[str], p: dict, columns=COLUMNS) -> str:
    return "| " + " | ".join(first + [_fmt(p.get(k), f) for _, k, f in columns]) + " |"


def at_fc_rate(result: dict) -> list[tuple[str, dict | None, str]]:
    """fc's default point, each fc curve's default, and each peer curve's best point within fc's
    default rate, as (curve, point, note)."""
    fc_default = default_point(result["fc"])
    rows = [(f"{name} (default)" if p is fc_default else name, p, "")
            for name, pts in result["fc"].items() for p in pts if p.get("default")]
    if fc_default is None:
        return rows
    for name, kinds in result["curves"].items():
        for kind in CURVE_KINDS:
            pts = kinds[kind]
            best = best_within(pts, fc_default["kbps_total"], result["envelope_key"])
            note = "" if best or not pts else f"none at or below; lowest {min(p['kbps_total'] for p in pts):.2f} kbit/s"
            rows.append((f"{name} {kind.replace('_', ' ')}", best, note or ("no points" if not pts else "")))
    return rows


def summary_header() -> list[str]:
    cells = ["clip", "curve", "point", "kbit/s", *[h for h, _, _ in SUMMARY]]
    return ["| " + " | ".join(cells) + " |", "|" + "---|" * 3 + "---:|" * (1 + len(SUMMARY))]


def summary_rows(result: dict) -> list[str]:
    """One summary row per curve of :func:`at_fc_rate`."""
    out = []
    for curve, p, note in at_fc_rate(result):
        if p is None:
            out.append(f"| {result['clip']} | {curve} | {note} |" + " – |" * (1 + len(SUMMARY)))
        else:
            out.append(_row([result["clip"], curve, p["setting"], _fmt(p["kbps_total"])], p, SUMMARY))
    return out


def _bd_cell(entry: dict | None) -> str:
    v = entry["bd_rate_pchip"] if entry else None
    return "–" if v is None else (f"{v['value']:+.1f} %" if v["overlap"] else "no overlap")


def _bd_table(result: dict) -> list[str]:
    fc_default = default_point(result["fc"])
    if fc_default is None or not result["bd"]:
        return []
    curve = fc_default["codec"]
    keys = (("face_psnr_y", "face PSNR"), ("face_msssim_db", "face MS-SSIM"), ("face_vmaf", "face VMAF"),
            ("vmaf", "VMAF"))
    lines = [
        f"Bjøntegaard deltas of {curve} against each peer curve (total kbit/s; pchip, VCEG-AL22; JSON also has "
        "the VCEG-M33 cubic fit): BD-rate is fc's rate change at equal quality (negative: fc needs fewer bits), "
        "BD-Q its quality gain at equal rate (dB; VMAF points). MS-SSIM is taken in dB, -10 log10(1 - MS-SSIM).",
        "",
        "| peer curve | " + " | ".join(f"BD-rate {w} | BD-Q {w}" for _, w in keys) + " |",
        "|---|" + "---:|" * (2 * len(keys)),
    ]
    for name, kinds in result["bd"][curve].items():
        for kind, entry in kinds.items():
            cells = []
            for key, _ in keys:
                e = entry.get(key)
                for metric, unit in (("bd_rate_pchip", " %"), ("bd_psnr_pchip", "")):
                    v = e[metric] if e else None
                    cells.append("–" if v is None else (f"{v['value']:+.1f}{unit}" if v["overlap"] else "no overlap"))
            lines.append(f"| {name} {kind.replace('_', ' ')} | " + " | ".join(cells) + " |")
    return lines


def _curve_table(result: dict) -> list[str]:
    head = ["codec", "curve", "setting", "frames coded"]
    lines = ["| " + " | ".join(head + [h for h, _, _ in COLUMNS]) + " |",
             "|---|---|---|---:|" + "---:|" * len(COLUMNS)]
    for name, pts in result["fc"].items():
        for p in sorted(pts, key=lambda p: p["kbps_total"]):
            star = " (default)" if p.get("default") else ""
            lines.append(_row([name, "sweep", p["setting"] + star, str(p["access_units"])], p))
    for name, kinds in result["curves"].items():
        for kind, pts in kinds.items():
            for p in pts:
                lines.append(_row([name, kind.replace("_", " "), p["setting"], str(p["access_units"])], p))
    return lines


def format_markdown(result: dict, plot: str | None = None, heading: str = "##", strip: str | None = None,
                    rate_plot: str | None = None) -> str:
    """The comparison as Markdown under ``heading``, with links to the pictures given."""
    r, g = result, result["grid"]
    counts = ", ".join(f"{name} {len(pts)}" for name, pts in r["points"].items())
    lines = [
        f"{heading} {r['clip']}",
        "",
        f"{r['width']}x{r['height']}, {r['frames']} frames at {r['fps']:.3f} fps ({r['duration_s']:.2f} s); "
        f"face box {r['face_box']} (x0, y0, x1, y1, end-exclusive). Peer grid: frame-rate divisors "
        f"{g['fps_divisors']} x size divisors {g['scale_divisors']} x CRF; conversational = {g['conversational']}. "
        f"Points measured: {counts or 'none'} (CRF chains stop above {g['rate_cap_kbps']:.2f} kbit/s, "
        f"4x fc's default rate at most, or when a step gains < {g['saturation_db']} dB). MS-SSIM, VMAF and "
        f"chroma in the box on {g['perceptual_measured']}.",
    ]
    if g["skipped"]:
        lines += ["", "Configurations not run: " + "; ".join(g["skipped"]) + "."]
    for label, link in (("picture strip", strip), ("RD curves", plot), ("rate over time", rate_plot)):
        if link:
            lines += ["", f"![{label} of {r['clip']}]({link})"]
    calls = r.get("low_delay")
    if calls:
        lines += ["", f"**Against the low-delay conversational envelope** ({', '.join(calls['peers'])}: no "
                  "reordering, no lookahead; the best of them at every rate, >= 10 fps and >= half size), BD-rate "
                  "(pchip) of fc's curves:", ""]
        for curve, bd in calls["bd"].items():
            cells = [f"{metric} {_bd_cell(bd.get(metric))}" for metric in ("face_psnr_y", "psnr_y", "face_vmaf")]
            lines.append(f"* {curve}: " + ", ".join(cells))
    rows = at_fc_rate(r)
    if rows:
        lines += ["", "What each curve gives at fc's default rate (peers: the best point at or below it):", "",
                  *summary_header(), *summary_rows(r)]
    bd = _bd_table(r)
    if bd:
        lines += ["", *bd]
    lines += ["", "The curves and the configuration behind each point (all points, with their streams' "
              "sizes, are in the JSON):", "", *_curve_table(r)]
    return "\n".join(lines) + "\n"
