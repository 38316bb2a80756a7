"""Benchmark the decoder's per-frame synthesis: spring-mesh physics + warp of Y, U, V + composite.

A synthetic face stand-in: a 13 x 12 grid (156 vertices, 264 triangles) bulged into a dome in
3-D model space, covering about a third of the frame, with 26 "contour" vertices (two rows,
eyes and lips) driven through the two-layer model.  Each frame: relax the mesh, rotate and
translate it (pose), project orthographically, render.  Prints frames per second per size and
integrator, and the split between physics and rendering, best of ``--repeats`` runs (the
machine is shared, so the best run is the least disturbed one).

Usage: .venv/bin/python tools/bench_synthesis.py [--frames 300] [--repeats 3]
"""

import argparse
import time

import cv2
import numpy as np

from codec.synthesis.springs import SpringParams, TwoLayerMesh, edges_from_triangles
from codec.synthesis.warp import FaceRenderer, chroma_shape

SIZES = {"QCIF": (144, 176), "CIF": (288, 352)}
CONFIGS = (("explicit", 24), ("implicit", 6), ("implicit", 3))


def face_stand_in(h, w, nx=13, ny=12):
    """Vertices (N, 3) in model space (pixels, origin at the face centre), triangles, driven mask."""
    side = np.sqrt(h * w / 3.0)
    half_w, half_h = 0.5 * side * w / np.sqrt(h * w), 0.5 * side * h / np.sqrt(h * w)
    xs, ys = np.meshgrid(np.linspace(-half_w, half_w, nx), np.linspace(-half_h, half_h, ny))
    z = 0.3 * side * (1 - (xs / half_w) ** 2 * 0.5 - (ys / half_h) ** 2 * 0.5)
    vertices = np.stack([xs.ravel(), ys.ravel(), z.ravel()], 1)
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    triangles = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    driven = np.zeros(nx * ny, dtype=bool)
    driven[idx[3]] = driven[idx[8]] = True
    return vertices, triangles, driven


def keyframe(h, w, seed=0):
    rng = np.random.default_rng(seed)
    ch, cw = chroma_shape(h, w)
    planes = [rng.integers(0, 256, s).astype(np.uint8) for s in ((h, w), (ch, cw), (ch, cw))]
    return [cv2.GaussianBlur(p, (0, 0), 1.5) for p in planes]


def rotation(ax, ay, az):
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def contour_targets(vertices, frame):
    """Contour deltas of the benchmark: the driven rows move up and down 3 px, period 25 frames."""
    return vertices + np.array([0.0, 3.0 * np.sin(2 * np.pi * frame / 25.0), 0.0])


def deviation(integrator, steps, frames=50):
    """RMS distance (px) of the skin from an explicit run with 4 x 24 steps, over the frames."""
    vertices, triangles, driven = face_stand_in(*SIZES["QCIF"])
    edges = edges_from_triangles(triangles)
    mesh = TwoLayerMesh(vertices, edges, SpringParams(integrator=integrator, steps_per_frame=steps))
    reference = TwoLayerMesh(vertices, edges, SpringParams(steps_per_frame=96))
    squared = [np.mean((mesh.relax(contour_targets(vertices, f), driven)
                        - reference.relax(contour_targets(vertices, f), driven)) ** 2) for f in range(frames)]
    return float(np.sqrt(np.mean(squared)))


def run(size_name, integrator, steps, frames):
    """Synthesise ``frames`` frames; return (physics, render) seconds."""
    h, w = SIZES[size_name]
    vertices, triangles, driven = face_stand_in(h, w)
    centre = np.array([w / 2.0, h / 2.0])
    mesh = TwoLayerMesh(vertices, edges_from_triangles(triangles),
                        SpringParams(integrator=integrator, steps_per_frame=steps))
    y, u, v = keyframe(h, w)
    renderer = FaceRenderer(y, u, v, vertices[:, :2] + centre, triangles)
    physics = render = 0.0
    for f in range(frames):
        phase = 2 * np.pi * f / 25.0
        t0 = time.perf_counter()
        skin = mesh.relax(contour_targets(vertices, f), driven)
        t1 = time.perf_counter()
        pose = rotation(0.05 * np.sin(phase), 0.1 * np.sin(0.5 * phase), 0.03 * np.cos(phase))
        dst = skin @ pose.T[:, :2] + centre + (2.0 * np.sin(phase), 0.0)  # orthographic projection
        renderer.render(dst)
        t2 = time.perf_counter()
        physics += t1 - t0
        render += t2 - t1
    return physics, render


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    vertices, triangles, _ = face_stand_in(*SIZES["QCIF"])
    print(f"mesh: {len(vertices)} vertices, {len(triangles)} triangles; one thread; best of {args.repeats}")
    for size_name, (h, w) in SIZES.items():
        for integrator, steps in CONFIGS:
            physics, render = min((run(size_name, integrator, steps, args.frames) for _ in range(args.repeats)),
                                  key=sum)
            print(f"{size_name:5s} {w}x{h}  {integrator:8s} steps/frame={steps}  "
                  f"{args.frames / (physics + render):7.1f} fps   physics {1e3 * physics / args.frames:5.2f} ms"
                  f"   warp+composite {1e3 * render / args.frames:5.2f} ms")
    for integrator, steps in CONFIGS:
        print(f"{integrator:8s} steps/frame={steps}: RMS deviation from explicit x4 steps "
              f"{deviation(integrator, steps):.4f} px (contour deltas of 3 px)")


if __name__ == "__main__":
    main()
