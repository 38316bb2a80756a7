"""The comparison's rate-distortion curves as a PNG."""

from __future__ import annotations

import os

__all__ = ["COLORS", "plot_rd"]

#: One colour per curve, matplotlib's tab10 names.
COLORS = {"fc-freeze": "tab:red", "fc-model": "tab:orange", "x264": "tab:blue", "x265": "tab:green",
          "av1": "tab:purple"}


def plot_rd(result: dict, path: str | os.PathLike) -> None:
    """Two panels: kbit/s (log axis) against face-region PSNR and against full-frame PSNR."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    keys = [("face_psnr_y", "face-region PSNR Y (dB)"), ("psnr_y", "full-frame PSNR Y (dB)")]
    if result["face_box"] is None:
        keys = keys[1:]
    fig, axes = plt.subplots(1, len(keys), figsize=(5.2 * len(keys), 4), squeeze=False)
    for ax, (key, label) in zip(axes[0], keys):
        for name, pts in result["curves"].items():
            pts = sorted(pts, key=lambda p: p["kbps_total"])
            lab = result["peers"].get(name, {}).get("label", name)
            ax.plot([p["kbps_total"] for p in pts], [p[key] for p in pts], "o-", ms=3.5,
                    color=COLORS.get(name), label=lab)
            for p in pts:
                if p.get("default"):
                    ax.plot(p["kbps_total"], p[key], "*", ms=12, color=COLORS.get(name), label=f"{name} default")
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(ticker.FormatStrFormatter("%g"))
        ax.xaxis.set_minor_formatter(ticker.NullFormatter())
        ax.set_xlabel("total kbit/s (keyframe included)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{result['clip']}: {result['width']}x{result['height']}, {result['frames']} frames", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
