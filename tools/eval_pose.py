"""Reproduce the thesis's pose experiments (Figs 3.8-3.10, Table 3.1) and stress the estimators.

Usage::

    python tools/eval_pose.py [out/]

Writes to the output folder:

* ``pose_sinusoids.png`` (a): sinusoidal rotation about x, y and z in turn, ground truth and the
  network's estimate, noise-free and at 1 px landmark noise (Figs 3.8-3.10).
* ``pose_table31.png`` (b): a combined trajectory through the thesis's Table 3.1 ground truth,
  printed beside the thesis's own network output.
* ``pose_noise.png`` (c): rotation MAE against landmark noise (0, 0.5, 1, 2 px at an
  inter-ocular distance of 27 px) for the network and both baselines.
* ``pose_range.png`` (d): error against pose magnitude out to +-0.5 rad, past the training range.
* ``pose_real.png`` (e): the network and the least-squares baseline on the reference
  keypoints5 of the real clips in ../shared/data (no ground truth: their agreement, and how far
  real heads turn).
* ``pose_eval.json``: every number behind the figures.

Synthetic points come from the shipped face model as in tools/bench_pose.py (noise on the tracked
frame, exact keyframe).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from bench_pose import estimators, random_poses, run  # noqa: E402
from train_pose import keyframe_view, synthetic_points  # noqa: E402

from codec.analysis.pose import PoseEstimator, pose_lsq  # noqa: E402
from codec.face.model import default_model  # noqa: E402

# Table 3.1 of the thesis: frame, ground truth (theta_x, theta_y, theta_z), network output.
TABLE31 = [
    (1, (-0.032, -0.013, -0.037), (-0.046, -0.018, -0.045)),
    (10, (-0.228, -0.147, -0.126), (-0.257, -0.143, -0.128)),
    (20, (-0.248, -0.219, -0.017), (-0.257, -0.207, -0.024)),
    (30, (-0.167, -0.225, 0.053), (-0.180, -0.216, 0.039)),
    (40, (-0.057, -0.188, 0.023), (-0.050, -0.190, 0.011)),
    (50, (0.043, -0.131, -0.065), (0.026, -0.146, -0.069)),
    (60, (0.120, 0.074, -0.141), (0.065, -0.103, -0.143)),
    (70, (0.177, -0.031, -0.152), (0.117, -0.071, 0.153)),
    (80, (0.207, -0.009, -0.084), (0.185, -0.055, -0.084)),
    (90, (0.229, -0.004, 0.031), (0.295, -0.011, 0.020)),
    (100, (0.240, -0.007, 0.141), (0.324, 0.009, 0.130)),
]
AXES = "xyz"
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CLIPS = ("foreman_qcif_100f", "suzie_qcif_120f", "akiyo_cif_60f")


def estimate(poses: np.ndarray, noise_px: float, seed: int, impl: str = "net") -> np.ndarray:
    """Estimated poses (B, 5) for true poses (B, 5) with landmark noise on the tracked frame."""
    features3d = default_model().feature_points()
    rng = np.random.default_rng(seed)
    points0, points = synthetic_points(features3d, poses, keyframe_view(features3d), noise_px, rng)
    fn = estimators(noise_px)[impl]
    return np.array([fn(points0[0], p) for p in points])


def sinusoids(out: Path) -> dict:
    """(a) One axis at a time: theta = 0.3 sin(2 pi k / 100), 100 frames (Figs 3.8-3.10)."""
    k = np.arange(100)
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    result = {}
    for a, ax in enumerate(axes):
        poses = np.zeros((len(k), 5))
        poses[:, a] = 0.3 * np.sin(2 * np.pi * k / len(k))
        ax.plot(k, poses[:, a], "k-", label="synthetic motion")
        for noise, style in ((0.0, "b--"), (1.0, "r:")):
            est = estimate(poses, noise, seed=a)
            ax.plot(k, est[:, a], style, label=f"network, {noise:g} px noise")
            result[f"theta_{AXES[a]}_noise{noise:g}_mae"] = float(np.mean(np.abs(est[:, :3] - poses[:, :3])))
        ax.set_ylabel(f"theta_{AXES[a]} (rad)")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("frame")
    fig.suptitle("Synthetic rotation and network tracking (cf. thesis Figs 3.8-3.10)")
    fig.savefig(out / "pose_sinusoids.png", dpi=100)
    plt.close(fig)
    return result


def table31(out: Path) -> dict:
    """(b) Trajectory interpolated through Table 3.1's ground truth, frames 1..100."""
    frames = np.array([r[0] for r in TABLE31])
    truth = np.array([r[1] for r in TABLE31])
    thesis = np.array([r[2] for r in TABLE31])
    k = np.arange(1, 101)
    poses = np.zeros((len(k), 5))
    poses[:, :3] = np.stack([np.interp(k, frames, truth[:, a]) for a in range(3)], axis=1)
    ours = {noise: estimate(poses, noise, seed=31) for noise in (0.0, 1.0)}
    rows = []
    print(f"{'frame':>5} | {'truth x, y, z':^23} | {'thesis net':^23} | {'ours, 0 px':^23} | {'ours, 1 px':^23}")
    for i, f in enumerate(frames):
        o0, o1 = ours[0.0][f - 1, :3], ours[1.0][f - 1, :3]
        fmt = lambda v: " ".join(f"{x:7.3f}" for x in v)  # noqa: E731
        print(f"{f:5d} | {fmt(truth[i])} | {fmt(thesis[i])} | {fmt(o0)} | {fmt(o1)}")
        rows.append({"frame": int(f), "truth": truth[i].tolist(), "thesis": thesis[i].tolist(),
                     "ours_noise0": o0.round(4).tolist(), "ours_noise1px": o1.round(4).tolist()})
    idx = frames - 1
    mae = {"thesis": np.abs(thesis - truth).mean(0).round(4).tolist(),
           "ours_noise0": np.abs(ours[0.0][idx, :3] - truth).mean(0).round(4).tolist(),
           "ours_noise1px": np.abs(ours[1.0][idx, :3] - truth).mean(0).round(4).tolist()}
    print("MAE at the table's frames (x, y, z):", mae)
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for a, ax in enumerate(axes):
        ax.plot(k, poses[:, a], "k-", label="ground truth")
        ax.plot(frames, thesis[:, a], "gs", label="thesis network (Table 3.1)")
        ax.plot(k, ours[0.0][:, a], "b--", label="ours, 0 px")
        ax.plot(k, ours[1.0][:, a], "r:", label="ours, 1 px")
        ax.set_ylabel(f"theta_{AXES[a]} (rad)")
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("frame")
    fig.suptitle("Combined trajectory of Table 3.1")
    fig.savefig(out / "pose_table31.png", dpi=100)
    plt.close(fig)
    return {"rows": rows, "mae": mae}


def noise_sweep(out: Path, count: int) -> list[dict]:
    """(c) The benchmark's table: MAE against landmark noise for every implementation."""
    rows = run(count, seed=1234)
    fig, ax = plt.subplots(figsize=(6, 4))
    for impl, style in (("net", "o-"), ("lsq", "s--"), ("pnp", "^:")):
        sel = [r for r in rows if r["impl"] == impl]
        ax.plot([r["noise_px"] for r in sel], [np.mean(r["mae_rad"]) for r in sel], style, label=impl)
    ax.set_xlabel("landmark noise (px, inter-ocular distance 27 px)")
    ax.set_ylabel("mean rotation MAE (rad)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.savefig(out / "pose_noise.png", dpi=100)
    plt.close(fig)
    return rows


def beyond_range(out: Path, count: int) -> dict:
    """(d) Poses out to +-0.5 rad: error binned by the largest |angle| of each pose."""
    poses = random_poses(count, np.random.default_rng(7), angle_max=0.5)
    peak = np.abs(poses[:, :3]).max(axis=1)
    bins = np.linspace(0.0, 0.5, 11)  # the lowest bin stays empty: max of three |angles|
    which = np.digitize(peak, bins) - 1
    result = {"bins": bins.tolist()}
    fig, ax = plt.subplots(figsize=(6, 4))
    for impl, noise, style in (("net", 0.0, "o-"), ("lsq", 0.0, "s--"), ("net", 1.0, "o:"),
                               ("lsq", 1.0, "s:")):
        err = np.abs(estimate(poses, noise, seed=8, impl=impl)[:, :3] - poses[:, :3]).mean(axis=1)
        curve = [float(err[which == b].mean()) if np.any(which == b) else np.nan
                 for b in range(len(bins) - 1)]
        result[f"{impl}_noise{noise:g}"] = [None if np.isnan(c) else round(c, 4) for c in curve]
        ax.plot(0.5 * (bins[1:] + bins[:-1]), curve, style, label=f"{impl}, {noise:g} px")
    ax.axvline(0.3, color="grey", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("largest |angle| of the pose (rad); training range ends at 0.3-0.33")
    ax.set_ylabel("mean rotation MAE (rad)")
    ax.legend()
    fig.savefig(out / "pose_range.png", dpi=100)
    plt.close(fig)
    return result


def real_clips(out: Path) -> dict:
    """(e) Network (told 1 px noise) and least squares on the clips' reference keypoints5."""
    features3d = default_model().feature_points()
    fig, axes = plt.subplots(len(CLIPS), 1, figsize=(7, 9))
    result = {}
    for clip, ax in zip(CLIPS, axes):
        points = np.load(DATA / f"{clip}.landmarks.npz")["keypoints5"].astype(np.float64)
        est = PoseEstimator(points[0], noise_px=1.0)
        net = np.array([est.estimate(p) for p in points])
        lsq = np.array([pose_lsq(points[0], p, features3d) for p in points])
        result[clip] = {"iod_px": round(est.iod, 2),
                        "net_min": net[:, :3].min(0).round(3).tolist(),
                        "net_max": net[:, :3].max(0).round(3).tolist(),
                        "lsq_min": lsq[:, :3].min(0).round(3).tolist(),
                        "lsq_max": lsq[:, :3].max(0).round(3).tolist(),
                        "net_vs_lsq_mae": np.abs(net - lsq)[:, :3].mean(0).round(4).tolist()}
        for a, color in enumerate("rgb"):
            ax.plot(lsq[:, a], color + "-", lw=0.8, label=f"lsq theta_{AXES[a]}")
            ax.plot(net[:, a], color + "--", label=f"net theta_{AXES[a]}")
        ax.set_title(f"{clip} (inter-ocular {est.iod:.0f} px)", fontsize=9)
        ax.set_ylabel("rad")
        ax.legend(fontsize=6, ncol=3)
    axes[-1].set_xlabel("frame")
    fig.tight_layout()
    fig.savefig(out / "pose_real.png", dpi=100)
    plt.close(fig)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, nargs="?", default=Path("out"))
    parser.add_argument("--count", type=int, default=1000)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    report = {"sinusoids": sinusoids(args.out), "table31": table31(args.out),
              "noise": noise_sweep(args.out, args.count), "beyond_range": beyond_range(args.out, args.count)}
    if DATA.exists():
        report["real_clips"] = real_clips(args.out)
        print("real clips:", json.dumps(report["real_clips"]))
    print("beyond the training range:", json.dumps(report["beyond_range"]))
    (args.out / "pose_eval.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
