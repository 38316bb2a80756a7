"""The comparison's pictures of numbers: rate-distortion curves, and the rate over time."""

from __future__ import annotations

import os

from codec.bench.compare import quality_value

__all__ = ["COLORS", "PANELS", "plot_rate_over_time", "plot_rd"]

#: One colour per codec, matplotlib's tab10 names.
COLORS = {"fc-freeze": "tab:red", "fc-model": "tab:orange", "fc-appearance": "black", "x264": "tab:blue",
          "x265": "tab:green", "av1": "tab:purple", "svtav1": "tab:brown"}
#: Line style of each peer curve.
STYLES = {"all": "-", "conversational": "--", "full_rate": ":"}
#: The panels: point key, axis label, whether to show it in dB (MS-SSIM).
PANELS = (("face_psnr_y", "face PSNR Y (dB)", False), ("psnr_y", "full-frame PSNR Y (dB)", False),
          ("face_msssim_y", "face MS-SSIM Y (dB)", True), ("vmaf", "VMAF, full frame", False))


def _log_rate_axis(ax, label: str) -> None:
    from matplotlib import ticker

    ax.set_xscale("log")
    ax.xaxis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(ticker.FormatStrFormatter("%g"))
    ax.xaxis.set_minor_formatter(ticker.NullFormatter())
    ax.set_xlabel(label)
    ax.grid(True, which="both", alpha=0.3)


def plot_rd(result: dict, path: str | os.PathLike) -> None:
    """kbit/s (log axis) against face PSNR, full-frame PSNR, face MS-SSIM and VMAF: fc's curves
    (a star at the defaults) and each peer's envelopes (solid: every configuration, dashed:
    conversational) and full-rate curve (dotted)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [p for p in PANELS if result["face_box"] is not None or not p[0].startswith("face")]
    cols = 2 if len(panels) > 1 else 1
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.4 * cols, 4.2 * rows), squeeze=False)
    for ax, (key, label, to_db) in zip(axes.ravel(), panels):
        for name, pts in result["fc"].items():
            pts = [p for p in sorted(pts, key=lambda p: p["kbps_total"]) if p.get(key) is not None]
            ax.plot([p["kbps_total"] for p in pts], [quality_value(p, key, to_db) for p in pts], "o-", ms=3.5,
                    color=COLORS.get(name), label=name)
            for p in pts:
                if p.get("default"):
                    ax.plot(p["kbps_total"], quality_value(p, key, to_db), "*", ms=12, color=COLORS.get(name))
        for name, kinds in result["curves"].items():
            for kind, pts in kinds.items():
                pts = [p for p in pts if p.get(key) is not None]
                ax.plot([p["kbps_total"] for p in pts], [quality_value(p, key, to_db) for p in pts], STYLES[kind],
                        marker=".", ms=4, lw=1.2 if kind != "full_rate" else 0.9, color=COLORS.get(name),
                        label=f"{name} {kind.replace('_', ' ')}")
        _log_rate_axis(ax, "total kbit/s (keyframe included)")
        ax.set_ylabel(label)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    axes[0][0].legend(fontsize=6, ncol=2)
    fig.suptitle(f"{result['clip']}: {result['width']}x{result['height']}, {result['frames']} frames; "
                 "peers: envelopes on face PSNR", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_rate_over_time(result: dict, path: str | os.PathLike) -> None:
    """Cumulative kbit/s against time: fc at its defaults and the peers' envelope points nearest its rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2))
    fps = result["fps"]
    for line in result.get("rate_over_time", []):
        t = [(i + 1) / fps for i in range(len(line["kbps"]))]
        name = line["label"].split()[0].rstrip(":")
        ax.plot(t, line["kbps"], "-" if "conversational" not in line["label"] else "--", lw=1.2,
                color=COLORS.get(name, COLORS.get(f"fc-{result['fc_defaults'].get('mode')}")), label=line["label"])
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("kbit/s sent so far (cumulative)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6)
    ax.set_title(f"{result['clip']}: rate over time, {result['duration_s']:.1f} s", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
