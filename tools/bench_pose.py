"""Benchmark the pose estimators on random synthetic poses.

Usage::

    python tools/bench_pose.py [--json] [--count 2000] [--seed 1234]

Poses: angles uniform in [-0.3, 0.3] rad about each axis, translations uniform in +-8 px, the
shipped face model at the QCIF inter-ocular distance (27 px), orthographic projection.  Gaussian
landmark noise of 0, 0.5, 1 and 2 px (per coordinate) is added to the tracked frame's five
points; the keyframe points are exact (the keyframe is fitted once, with the whole mesh).  Every
implementation sees the same points.  The network is told the noise level (``noise_px``).
``us_per_frame`` is the mean wall time of one call on one frame, one thread.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from train_pose import keyframe_view, synthetic_points

from codec.analysis.pose import PoseEstimator, pose_lsq, pose_pnp
from codec.face.model import default_model

NOISE_PX = (0.0, 0.5, 1.0, 2.0)


def random_poses(count: int, rng: np.random.Generator, angle_max: float = 0.3) -> np.ndarray:
    """(count, 5) poses: angles uniform in +-angle_max, translations uniform in +-8 px."""
    return np.concatenate([rng.uniform(-angle_max, angle_max, (count, 3)),
                           rng.uniform(-8.0, 8.0, (count, 2))], axis=1)


def estimators(noise_px: float):
    """name -> function(points0, points) -> pose, for every implementation."""
    features3d = default_model().feature_points()
    cache = {}

    def net(p0, p):
        key = p0.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = PoseEstimator(p0, noise_px=noise_px)
        return cache[key].estimate(p)

    return {"net": net,
            "lsq": lambda p0, p: pose_lsq(p0, p, features3d),
            "pnp": lambda p0, p: pose_pnp(p0, p, features3d)}


def run(count: int, seed: int, angle_max: float = 0.3) -> list[dict]:
    """One row per implementation and noise level."""
    features3d = default_model().feature_points()
    view = keyframe_view(features3d)
    rows = []
    for noise in NOISE_PX:
        rng = np.random.default_rng([seed, int(noise * 10)])
        poses = random_poses(count, rng, angle_max)
        points0, points = synthetic_points(features3d, poses, view, noise, rng)
        for impl, fn in estimators(noise).items():
            fn(points0[0], points[0])  # warm-up (and the network's keyframe set-up)
            t0 = time.perf_counter()
            est = np.array([fn(points0[0], p) for p in points])
            us = (time.perf_counter() - t0) / count * 1e6
            err = np.abs(est - poses).mean(axis=0)
            rows.append({"impl": impl, "noise_px": noise, "mae_rad": err[:3].round(5).tolist(),
                         "mae_t_px": err[3:].round(4).tolist(), "us_per_frame": round(us, 1)})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help='print {"rows": [...]}')
    parser.add_argument("--count", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1234)
    args = parser.parse_args()
    rows = run(args.count, args.seed)
    if args.json:
        print(json.dumps({"count": args.count, "seed": args.seed, "rows": rows}))
        return
    print(f"{args.count} random poses within +-0.3 rad, seed {args.seed}, iod 27 px")
    print(f"{'impl':5} {'noise':>5}  {'mae x':>7} {'mae y':>7} {'mae z':>7}  {'tx px':>6} {'ty px':>6}"
          f"  {'us/frame':>8}")
    for r in rows:
        print(f"{r['impl']:5} {r['noise_px']:5.1f}  " + " ".join(f"{v:7.4f}" for v in r["mae_rad"])
              + "  " + " ".join(f"{v:6.3f}" for v in r["mae_t_px"]) + f"  {r['us_per_frame']:8.1f}")


if __name__ == "__main__":
    main()
