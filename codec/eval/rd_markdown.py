"""The comparison as Markdown: the points, the BD deltas and a link to the plot."""

from __future__ import annotations

__all__ = ["format_markdown"]


def _fmt(v, spec=".2f"):
    return "–" if v is None else format(v, spec)


def _points_table(result: dict) -> list[str]:
    lines = [
        "| codec | setting | total kbit/s | steady kbit/s | first frame B | info SEI B | PSNR Y | face PSNR Y | SSIM Y | frames |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, pts in result["curves"].items():
        for p in sorted(pts, key=lambda p: p["kbps_total"]):
            star = " (default)" if p.get("default") else ""
            lines.append(
                f"| {name} | {p['setting']}{star} | {p['kbps_total']:.2f} | {p['kbps_steady_state']:.2f} | "
                f"{p['bytes_first_frame']} | {p['bytes_info_sei'] or '–'} | {p['psnr_y']:.2f} | "
                f"{_fmt(p['face_psnr_y'])} | {p['ssim_y']:.4f} | {p['frames_decoded']} |"
            )
    return lines


def _bd_table(result: dict) -> list[str]:
    lines = [
        f"Bjøntegaard deltas against {result['anchor']} (total kbit/s; BD-rate: rate change at equal PSNR, "
        "negative is better; BD-PSNR: PSNR gain at equal rate). cubic = VCEG-M33 fit, pchip = VCEG-AL22 "
        "piecewise cubic.",
        "",
        "| codec | PSNR | BD-rate cubic | BD-rate pchip | BD-PSNR cubic | BD-PSNR pchip | shared PSNR dB | shared kbit/s |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, entry in result["bd_vs_anchor"].items():
        for key, what in (("face_psnr_y", "face"), ("psnr_y", "full frame")):
            if key not in entry:
                continue
            e = entry[key]
            cells = []
            for k in ("bd_rate_cubic", "bd_rate_pchip", "bd_psnr_cubic", "bd_psnr_pchip"):
                v = e[k]
                unit = " %" if k.startswith("bd_rate") else " dB"
                cells.append(f"{v['value']:+.1f}{unit}" if v["overlap"] else "no overlap")
            ip, ir = e["bd_rate_cubic"]["interval"], e["bd_psnr_cubic"]["interval"]
            cells.append(f"{ip[0]:.2f}..{ip[1]:.2f}" if ip else "none")
            cells.append(f"{10 ** ir[0]:.2f}..{10 ** ir[1]:.2f}" if ir else "none")
            lines.append(f"| {name} | {what} | " + " | ".join(cells) + " |")
    notes = sorted({f"{name}, {'face' if key == 'face_psnr_y' else 'full-frame'} PSNR: {e[k]['note']}"
                    for name, entry in result["bd_vs_anchor"].items() for key, e in entry.items()
                    for k in e if not e[k]["overlap"] and k.endswith("cubic")})
    if notes:
        lines += ["", "Not overlapping, so no number (it would be an extrapolation); a narrow shared interval "
                  "makes a number that says little:"]
        lines += [f"- {n}" for n in notes]
    return lines


def format_markdown(result: dict, plot: str | None = None, heading: str = "##") -> str:
    """The comparison as Markdown under ``heading``: the points, the BD deltas, the plot link."""
    r = result
    lines = [
        f"{heading} {r['clip']}",
        "",
        f"{r['width']}x{r['height']}, {r['frames']} frames at {r['fps']:.3f} fps ({r['duration_s']:.2f} s); "
        f"face box {r['face_box']} (x0, y0, x1, y1, end-exclusive).",
        "",
    ]
    if plot:
        lines += [f"![RD curves of {r['clip']}]({plot})", ""]
    lines += _points_table(r)
    if r["bd_vs_anchor"]:
        lines += ["", *_bd_table(r)]
    return "\n".join(lines) + "\n"
