"""Train the pose network of thesis §3.5 and write codec/analysis/pose_weights.npz.

Usage::

    python tools/train_pose.py                       # the shipped weights (nose, random, adam)
    python tools/train_pose.py --compare out/        # grid vs random, B5 momentum vs Adam

Training patterns are made by rotating and translating the face model's five feature points and
projecting them orthographically (Fig. 3.7).  Two training sets:

* ``grid``: the thesis's set, 7 values in [-0.3, 0.3] per output, noise-free, canonical shape:
  7^5 patterns for the 10 -> 5 network, 7^3 for the nose-relative 8 -> 3 one (§3.5.1).
* ``random``: uniform random poses, small shape variation between people (per-axis scale and
  per-point offsets of the 3-D feature points) and Gaussian landmark noise on the tracked frame,
  whose level is also given to the network as an extra input.

Optimisers: ``bp`` is back-propagation with momentum, eq. B5 (torch SGD's heavy-ball momentum is
the same recursion), on mini-batches rather than single patterns; ``adam`` is Adam with a cosine
learning-rate decay.  Everything is seeded; training runs on one thread, a fixed number of steps.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch

from codec.analysis.pose import IOD_QCIF, PoseNet, inter_ocular, network_inputs
from codec.face.geometry import View, project
from codec.face.model import default_model

ROOT = Path(__file__).resolve().parents[1]
WEIGHTS = ROOT / "codec" / "analysis" / "pose_weights.npz"
OUT_SCALE = 0.3  # targets (radians, translation / inter-ocular distance) span about +-0.3
NOISE_MAX_PX = 2.5  # training noise levels, pixels at the QCIF inter-ocular distance


def keyframe_view(features3d: np.ndarray) -> View:
    """Frontal view at the QCIF inter-ocular distance, about the model centre."""
    iod = np.linalg.norm(features3d[0, :2] - features3d[1, :2])
    return View(scale=IOD_QCIF / iod, pivot=np.zeros(3), origin=np.array([88.0, 72.0]))


def synthetic_points(features3d, poses, view, noise_px, rng):
    """Keyframe and frame points (B, 5, 2) for poses (B, 5) with Gaussian noise on the frame.

    ``features3d`` is (5, 3) or per-sample (B, 5, 3); ``noise_px`` a scalar or (B,) array.
    """
    poses = np.asarray(poses, dtype=np.float64)
    points0 = project(features3d, np.zeros_like(poses), view)
    points = project(features3d, poses, view)
    noise = np.asarray(noise_px, dtype=np.float64).reshape(-1, 1, 1)
    return points0, points + noise * rng.standard_normal(points.shape)


def targets(poses: np.ndarray, points0: np.ndarray, variant: str) -> np.ndarray:
    """Network outputs for poses: angles, and for "full" translation / inter-ocular distance."""
    if variant == "nose":
        return poses[:, :3]
    return np.concatenate([poses[:, :3], poses[:, 3:] / inter_ocular(points0)[:, None]], axis=1)


def make_grid(variant: str):
    """The thesis's training set: 7 values in [-0.3, 0.3] per output, 7^5 or 7^3 patterns."""
    features3d = default_model().feature_points()
    view = keyframe_view(features3d)
    steps = np.linspace(-0.3, 0.3, 7)
    n_out = 3 if variant == "nose" else 5
    grid = np.array(list(itertools.product(steps, repeat=n_out)))
    poses = np.zeros((len(grid), 5))
    poses[:, :n_out] = grid
    poses[:, 3:] *= IOD_QCIF  # normalised translation -> pixels
    points0, points = synthetic_points(features3d, poses, view, 0.0, np.random.default_rng(0))
    return network_inputs(points0, points, variant), np.zeros(len(poses)), \
        targets(poses, points0, variant)


def make_random(variant: str, n: int, rng: np.random.Generator, angle_max: float = 0.33,
                shape_scale: float = 0.01, shape_jitter: float = 0.005, zero_noise: float = 0.3):
    """The better-sampled set: random poses, shape variation, landmark noise (see module doc)."""
    base = default_model().feature_points()
    view = keyframe_view(base)
    iod = np.linalg.norm(base[0, :2] - base[1, :2])
    centre = base.mean(0)
    scale = 1.0 + shape_scale * rng.standard_normal((n, 1, 3))
    features3d = centre + (base - centre) * scale + shape_jitter * iod * rng.standard_normal((n, 5, 3))
    poses = np.concatenate([rng.uniform(-angle_max, angle_max, (n, 3)),
                            rng.uniform(-0.3, 0.3, (n, 2)) * IOD_QCIF], axis=1)
    noise_px = rng.uniform(0.0, NOISE_MAX_PX, n) * (rng.random(n) >= zero_noise)
    points0, points = synthetic_points(features3d, poses, view, noise_px, rng)
    noise_rel = noise_px / inter_ocular(points0)
    return network_inputs(points0, points, variant), noise_rel, targets(poses, points0, variant)


def train(variant: str, data: str, optim: str, steps: int, hidden: int = 64, seed: int = 0,
          n_random: int = 1 << 18, angle_max: float = 0.33,
          command: str = "") -> tuple[PoseNet, float]:
    """Train one network; returns it (numpy inference form) and the training seconds."""
    torch.manual_seed(seed)
    torch.set_num_threads(1)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    if data == "grid":
        x, noise, y = make_grid(variant)
    else:
        x, noise, y = make_random(variant, n_random, rng, angle_max=angle_max)
    noise_input = data == "random"
    if noise_input:
        x = np.concatenate([x, noise[:, None]], axis=1)
    in_mean, in_std = x.mean(0), x.std(0) + 1e-12
    X = torch.tensor((x - in_mean) / in_std, dtype=torch.float32)
    Y = torch.tensor(y / OUT_SCALE, dtype=torch.float32)
    net = torch.nn.Sequential(torch.nn.Linear(X.shape[1], hidden), torch.nn.Sigmoid(),
                              torch.nn.Linear(hidden, Y.shape[1]))
    if optim == "bp":
        batch = 64
        opt = torch.optim.SGD(net.parameters(), lr=0.1, momentum=0.9)  # eq. B5, alpha = 0.9
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
    else:
        batch = 256
        opt = torch.optim.Adam(net.parameters(), lr=3e-3)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps, eta_min=1e-5)
    gen = torch.Generator().manual_seed(seed)
    order = torch.randperm(len(X), generator=gen)
    pos = 0
    for _ in range(steps):
        if pos + batch > len(X):
            order, pos = torch.randperm(len(X), generator=gen), 0
        idx = order[pos:pos + batch]
        pos += batch
        loss = torch.mean((net(X[idx]) - Y[idx]) ** 2)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    seconds = time.perf_counter() - t0
    lin1, lin2 = net[0], net[2]
    pose_net = PoseNet(
        variant=variant, noise_input=noise_input, command=command,
        w1=lin1.weight.detach().double().numpy().T.copy(), b1=lin1.bias.detach().double().numpy(),
        w2=lin2.weight.detach().double().numpy().T.copy(), b2=lin2.bias.detach().double().numpy(),
        in_mean=in_mean, in_std=in_std, out_scale=np.full(Y.shape[1], OUT_SCALE))
    return pose_net, seconds


def save(net: PoseNet, path: Path) -> str:
    """Write the weights .npz and return its SHA-256."""
    np.savez(path, w1=net.w1, b1=net.b1, w2=net.w2, b2=net.b2, in_mean=net.in_mean,
             in_std=net.in_std, out_scale=net.out_scale, variant=np.str_(net.variant),
             noise_input=np.bool_(net.noise_input), command=np.str_(net.command))
    return hashlib.sha256(path.read_bytes()).hexdigest()


def rotation_mae(net: PoseNet, noise_px: float, n: int = 4000, seed: int = 99) -> list[float]:
    """Rotation MAE per axis on random poses within +-0.3 rad (canonical shape)."""
    rng = np.random.default_rng(seed)
    features3d = default_model().feature_points()
    view = keyframe_view(features3d)
    poses = np.concatenate([rng.uniform(-0.3, 0.3, (n, 3)), rng.uniform(-8, 8, (n, 2))], axis=1)
    points0, points = synthetic_points(features3d, poses, view, noise_px, rng)
    out = net(network_inputs(points0, points, net.variant), noise_px / IOD_QCIF)
    return np.mean(np.abs(out[:, :3] - poses[:, :3]), axis=0).round(5).tolist()


def compare(out: Path, steps: int) -> None:
    """Grid vs random training set, and B5 momentum vs Adam: held-out rotation MAE -> JSON."""
    rows = []
    for variant, data, optim, angle_max in [
            ("full", "grid", "bp", 0.3), ("full", "grid", "adam", 0.3),
            ("full", "random", "adam", 0.33), ("nose", "grid", "bp", 0.3),
            ("nose", "grid", "adam", 0.3), ("nose", "random", "bp", 0.33),
            ("nose", "random", "adam", 0.33), ("nose", "random", "adam", 0.6)]:
        net, seconds = train(variant, data, optim, steps, angle_max=angle_max)
        row = {"variant": variant, "data": data, "optim": optim, "angle_max": angle_max,
               "steps": steps, "train_s": round(seconds, 1),
               "mae_rad_noise0": rotation_mae(net, 0.0), "mae_rad_noise1px": rotation_mae(net, 1.0)}
        print(json.dumps(row), flush=True)
        rows.append(row)
    out.mkdir(parents=True, exist_ok=True)
    (out / "train_compare.json").write_text(json.dumps({"rows": rows}, indent=1) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", choices=["full", "nose"], default="nose")
    parser.add_argument("--data", choices=["grid", "random"], default="random")
    parser.add_argument("--optim", choices=["bp", "adam"], default="adam")
    parser.add_argument("--steps", type=int, default=30000)
    parser.add_argument("--hidden", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--angle-max", type=float, default=0.33,
                        help="random set: largest training angle (rad)")
    parser.add_argument("--out", type=Path, default=WEIGHTS)
    parser.add_argument("--compare", type=Path, metavar="DIR",
                        help="train the grid/random x bp/adam variants and write DIR/train_compare.json")
    args = parser.parse_args()
    if args.compare:
        compare(args.compare, args.steps)
        return
    command = "python tools/train_pose.py " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    net, seconds = train(args.variant, args.data, args.optim, args.steps, args.hidden, args.seed,
                         angle_max=args.angle_max, command=command.strip())
    digest = save(net, args.out)
    print(f"trained in {seconds:.1f} s; {args.out} sha256 {digest}")
    print("rotation MAE (rad) noise 0:", rotation_mae(net, 0.0), " 1 px:", rotation_mae(net, 1.0))


if __name__ == "__main__":
    main()
