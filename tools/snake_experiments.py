"""Reproduce the snake experiments of thesis §2.5-2.6 (Figs 2.10-2.17) and two more.

(a) an artificial object, noise-free, 30 points, α = β = 0.02, started well away from it
    (Figs 2.10-2.13: trajectory, total / internal / external energy per iteration);
(b) the same with additive Gaussian noise of variance 10, α = 0.07, β = 0.08 (Figs 2.14-2.17);
(c) the balloon (eq. 2.20): a snake started inside the object inflates to its boundary;
(d) the shrinking bias of §2.6: the same start without a balloon shrinks on itself, and a snake
    started outside a disk settles inside its boundary by an amount that grows with α until, when
    tension beats the strongest image force, it collapses to a point;
(e) the sequence experiment of §2.7: an eye-sized ellipse under a brow moves a few pixels per
    frame; a snake started from its last result (no prediction) against
    :class:`codec.snakes.tracking.SnakeTracker`, which starts it from the centre-of-gravity
    prediction of eq. 2.23-2.24.  §2.7 found that without it a snake loses an eye moving more
    than 6-7 px a frame.  Measured (``e_prediction`` in summary.json; lost: part of the eye's
    boundary more than 2 px from the contour): at 6 px a frame the predicted snake keeps the eye
    and the other loses it in frame 2; at 9 px and more both lose it in frame 1, the jump the
    prediction cannot foresee (it needs two centres).

(c), (d) and (e) use a short-range potential (σ = 1 in eq. 2.14, k = 1) so that, as in §2.5.2, a
snake far from an edge feels no pull from it.

The dynamics are the thesis's: τ = γ = 1, no force smoothing, no upsampling, and an image force
"smaller than a pixel" (k = 4 with I_max = 1, σ = 8: at most 0.25 px per step), so the snake needs
hundreds of steps like the thesis's ~600.  The thesis does not give k or I_max; with k = 1 the
noisy case's α = 0.07 beats the image force and the snake collapses onto one lobe.
The thesis does not give its object's shape; we use r(θ) = 20 (1 + 0.25 cos 3θ), non-convex.

Usage::

    python tools/snake_experiments.py [--out out/snake_experiments]

Writes fig_a_trajectory.png, fig_a_energy.png, ... and summary.json into the folder.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from codec.snakes.potential import potential_field  # noqa: E402
from codec.snakes.shapes import Shape, circle, ellipse_points  # noqa: E402
from codec.snakes.snake import Snake, SnakeParams  # noqa: E402
from codec.snakes.tracking import SnakeTracker  # noqa: E402

SIZE = 100
OBJECT = Shape.blob(50.0, 50.0, 20.0)
FIELD = dict(edge="sobel", q_sigma=8.0, i_max=1.0)
SHORT_RANGE = dict(FIELD, q_sigma=1.0)
THESIS = dict(k_ext=4.0, tau=1.0, gamma=1.0, tol=0.005, check_every=10, max_iter=4000)
SHORT_THESIS = dict(THESIS, k_ext=1.0, tol=0.02)


def coverage(points: np.ndarray, shape: Shape) -> float:
    """Largest distance (px) from the true boundary to the closed contour: exposes a snake that
    collapsed onto part of the boundary, which the contour's own distance to it does not."""
    t = np.arange(8)[:, None, None] / 8.0
    dense = (points[None] * (1 - t) + np.roll(points, -1, axis=0)[None] * t).reshape(-1, 2)
    ref = shape.boundary(1000)
    return float(np.sqrt(((ref[:, None, :] - dense[None]) ** 2).sum(axis=2).min(axis=1)).max())


def summary_of(result, shape: Shape) -> dict:
    """Fit summary; ``coverage_px`` (true boundary to contour) exposes a collapsed snake."""
    d = shape.distance(result.points)
    return {"iterations": result.iterations, "converged": result.converged,
            "mean_px": float(d.mean()), "max_px": float(d.max()), "coverage_px": coverage(result.points, shape),
            "energy_total": [float(result.energy_total[0]), float(result.energy_total[-1])],
            "energy_internal": [float(result.energy_internal[0]), float(result.energy_internal[-1])],
            "energy_external": [float(result.energy_external[0]), float(result.energy_external[-1])]}


def plot_trajectory(path: Path, image: np.ndarray, result, title: str) -> None:
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.imshow(image, cmap="gray", vmin=0, vmax=255)
    for i, h in enumerate(result.history):
        closed = np.vstack([h, h[:1]])
        last = i == len(result.history) - 1
        ax.plot(closed[:, 0], closed[:, 1], "-" if last else ":", color="red" if last else "yellow",
                lw=1.5 if last else 0.8)
    ax.plot(*result.history[-1].T, "r.", ms=4)
    ax.set_title(title, fontsize=9)
    ax.set_axis_off()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def plot_energy(path: Path, result, title: str) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(11, 3))
    for ax, (name, e) in zip(axes, (("total", result.energy_total), ("internal (eq. 2.22)", result.energy_internal),
                                    ("external (eq. 2.21)", result.energy_external))):
        ax.plot(e)
        ax.set_xlabel("iteration")
        ax.set_title(f"{name} energy", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fit(image, params: SnakeParams, start, smooth_sigma=1.0, history_every=25, field=FIELD):
    field = potential_field(image, smooth_sigma=smooth_sigma, **field)
    return Snake(params).fit(field, start, history_every=history_every)


def experiment_a_b(out: Path) -> dict:
    start = circle(OBJECT.cx, OBJECT.cy, 40.0, 30)                    # 15+ px outside everywhere
    res = {}
    for key, noise, (alpha, beta), smooth_sigma, figs in (
            ("a_clean", 0.0, (0.02, 0.02), 1.0, "2.10-2.13"),
            ("b_noisy", 10.0, (0.07, 0.08), 1.5, "2.14-2.17")):
        image = OBJECT.render(SIZE, SIZE, noise_var=noise, seed=5)
        r = fit(image, SnakeParams(alpha=alpha, beta=beta, **THESIS), start, smooth_sigma)
        tag = key[0]
        plot_trajectory(out / f"fig_{tag}_trajectory.png", image, r,
                        f"({tag}) noise var {noise:g}, α={alpha}, β={beta}, 30 points: {r.iterations} steps "
                        f"(cf. Fig {figs})")
        plot_energy(out / f"fig_{tag}_energy.png", r, f"({tag}) energies per iteration (cf. Figs {figs})")
        res[key] = dict(summary_of(r, OBJECT), alpha=alpha, beta=beta, noise_var=noise,
                        start_min_distance_px=float(OBJECT.distance(start).min()))
    return res


def experiment_c_d(out: Path) -> dict:
    image = OBJECT.render(SIZE, SIZE)
    start = circle(OBJECT.cx, OBJECT.cy, 5.0, 30)
    params = dict(alpha=0.02, beta=0.02, **SHORT_THESIS)
    k1 = 0.1                                                            # < strongest edge force 0.5
    balloon = fit(image, SnakeParams(balloon=k1, **params), start, field=SHORT_RANGE)
    plain = fit(image, SnakeParams(**params), start, field=SHORT_RANGE)
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.5))
    for ax, r, title in ((axes[0], balloon, f"(c) balloon k1 = {k1}"), (axes[1], plain, "(d) no balloon")):
        ax.imshow(image, cmap="gray", vmin=0, vmax=255)
        for h in r.history[:-1]:
            ax.plot(*np.vstack([h, h[:1]]).T, ":", color="yellow", lw=0.7)
        ax.plot(*np.vstack([r.points, r.points[:1]]).T, "r-", lw=1.5)
        ax.set_title(f"{title}: {r.iterations} steps", fontsize=9)
        ax.set_axis_off()
    fig.savefig(out / "fig_cd_balloon.png", dpi=110, bbox_inches="tight")
    plt.close(fig)

    def mean_radius(p):
        return float(np.hypot(*(p - (OBJECT.cx, OBJECT.cy)).T).mean())

    # Shrinking bias: snakes started outside a disk; signed radial offset (negative = inside) and
    # length relative to the true perimeter, against α.
    disk = Shape.disk(50.3, 49.6, 25.0)
    disk_img = disk.render(SIZE, SIZE)
    bias = []
    for alpha in (0.005, 0.02, 0.05, 0.1, 0.2, 0.5):
        r = fit(disk_img, SnakeParams(alpha=alpha, beta=0.02, **SHORT_THESIS), circle(disk.cx, disk.cy, 30.0, 30),
                history_every=0, field=SHORT_RANGE)
        centroid = r.points.mean(axis=0)
        length = float(np.hypot(*np.diff(np.vstack([r.points, r.points[:1]]), axis=0).T).sum())
        bias.append({"alpha": alpha, "iterations": r.iterations,
                     "mean_radius_offset_px": float(np.hypot(*(r.points - centroid).T).mean() - disk.a),
                     "length_ratio": length / (2 * np.pi * disk.a)})
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.semilogx([b["alpha"] for b in bias], [b["mean_radius_offset_px"] for b in bias], "o-")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("α")
    ax.set_ylabel("mean radius - true radius (px)")
    ax.set_title("(d) shrinking bias, disk r = 25, 30 points", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "fig_d_shrinking_bias.png", dpi=110)
    plt.close(fig)
    return {"c_balloon": dict(summary_of(balloon, OBJECT), balloon=k1, start_radius=5.0,
                              final_mean_radius=mean_radius(balloon.points)),
            "d_no_balloon": dict(summary_of(plain, OBJECT), start_radius=5.0,
                                 final_mean_radius=mean_radius(plain.points)),
            "d_shrinking_bias": bias}


#: (e): pixels per frame the eye moves, frames, and the coverage (px) beyond which it is lost.
SPEEDS = (3.0, 6.0, 9.0, 12.0)
FRAMES = 10
LOST_PX = 2.0


def eye_scene(t: int, speed: float) -> tuple[Shape, np.ndarray]:
    """(e): the eye (a 20 x 10 px ellipse) and the frame t, with a brow 14 px above it."""
    eye = Shape.ellipse(20.0 + speed * t, 50.0, 10.0, 5.0)
    brow = Shape.ellipse(20.0 + speed * t, 36.0, 13.0, 2.5)
    return eye, np.maximum(eye.render(160, 80), brow.render(160, 80))


def experiment_e(out: Path) -> dict:
    params = SnakeParams(alpha=0.02, beta=0.02, record_energy=False, **SHORT_THESIS)
    res, curves = {}, {}
    for speed in SPEEDS:
        eye, image = eye_scene(0, speed)
        start = ellipse_points(eye.cx, eye.cy, 12.0, 7.0, 32)
        tracker = SnakeTracker(Snake(params), start)
        plain, snake = start, Snake(params)
        errors = []
        for t in range(FRAMES):
            eye, image = eye_scene(t, speed)
            field = potential_field(image, **SHORT_RANGE)
            predicted = tracker.update(field).points
            plain = snake.fit(field, np.clip(plain, field.bounds[:2], field.bounds[2:])).points
            errors.append((coverage(predicted, eye), coverage(plain, eye)))
        err = np.array(errors)
        curves[speed] = err
        res[f"{speed:g}_px_per_frame"] = {
            "predicted_coverage_px": err[:, 0].round(3).tolist(), "predicted_lost": bool(err[:, 0].max() > LOST_PX),
            "unpredicted_coverage_px": err[:, 1].round(3).tolist(), "unpredicted_lost": bool(err[:, 1].max() > LOST_PX)}
    fig, ax = plt.subplots(figsize=(5, 3.2))
    for speed, err in curves.items():
        line, = ax.semilogy(err[:, 0], "-", label=f"{speed:g} px/frame, eq. 2.24")
        ax.semilogy(err[:, 1], ":", color=line.get_color(), label=f"{speed:g} px/frame, none")
    ax.set_xlabel("frame")
    ax.set_ylabel("eye boundary to contour, max (px)")
    ax.set_title("(e) tracking a moving eye, with and without the prediction", fontsize=9)
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "fig_e_prediction.png", dpi=110)
    plt.close(fig)
    return {"e_prediction": res}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out/snake_experiments"), help="output folder")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {"object": "blob r(θ) = 20 (1 + 0.25 cos 3θ), 100x100, intensity 60/180",
               "dynamics_ab": {**THESIS, **FIELD}, "dynamics_cd": {**SHORT_THESIS, **SHORT_RANGE}}
    summary.update(experiment_a_b(args.out))
    summary.update(experiment_c_d(args.out))
    summary.update(experiment_e(args.out))
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
