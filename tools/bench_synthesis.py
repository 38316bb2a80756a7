"""Benchmark the decoder's per-frame synthesis: spring-mesh physics + warp of Y, U, V + composite.

Two meshes, both deformed in 3-D model space and scaled to cover about a third of the frame:
"grid", a 13 x 12 grid bulged into a dome (156 vertices, 264 triangles) with two rows driven,
and "face", the shipped wireframe (codec.face.default_model) with its eye and lip contours
driven.  Each frame: move the driven virtual nodes (contour deltas of 3 px, period 25
frames), relax the two-layer mesh, rotate and translate it (pose), project orthographically,
warp and composite Y, U, V.  Prints frames per second per mesh, size and integrator with the
split between physics and rendering, best of ``--repeats`` runs (the machine is shared, so
the best run is the least disturbed one), then each integrator's distance from a fine run.

Usage: .venv/bin/python tools/bench_synthesis.py [--frames 300] [--repeats 3]
"""

import argparse
import time

import cv2
import numpy as np

from codec.face.model import default_model, mesh_edges
from codec.synthesis.spring_params import SpringParams
from codec.synthesis.springs import TwoLayerMesh
from codec.synthesis.warp import FaceRenderer, chroma_shape

SIZES = {"QCIF": (144, 176), "CIF": (288, 352)}
CONFIGS = (("explicit", 24), ("implicit", 6), ("implicit", 3))
CONTOURS = ("right_eye", "left_eye", "outer_lips", "inner_lips")


def grid_mesh(nx=13, ny=12):
    """Vertices (N, 3) of a unit-spaced dome, its triangles and edges, two driven rows."""
    xs, ys = np.meshgrid(np.arange(nx) - (nx - 1) / 2, np.arange(ny) - (ny - 1) / 2)
    z = 0.3 * nx * (1 - 0.5 * (2 * xs / nx) ** 2 - 0.5 * (2 * ys / ny) ** 2)
    vertices = np.stack([xs.ravel(), ys.ravel(), z.ravel()], 1)
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    triangles = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    driven = np.zeros(nx * ny, dtype=bool)
    driven[idx[3]] = driven[idx[8]] = True
    return vertices, triangles, mesh_edges(triangles), driven


def face_mesh():
    """The shipped wireframe: vertices (N, 3) centred, triangles, edges, eye and lip vertices."""
    model = default_model()
    driven = np.zeros(len(model.vertices), dtype=bool)
    for name in CONTOURS:
        driven[model.groups[name]] = True
    return model.vertices - model.vertices.mean(axis=0), model.triangles, model.edges, driven


MESHES = {"grid": grid_mesh, "face": face_mesh}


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


def contour_targets(vertices, frame, amplitude):
    """Virtual-layer targets: the driven nodes move up and down by ``amplitude``, period 25 frames."""
    return vertices + np.array([0.0, amplitude * np.sin(2 * np.pi * frame / 25.0), 0.0])


def deviation(mesh_name, integrator, steps, frames=50):
    """RMS distance of the skin from an explicit run with 96 steps, in units of the delta amplitude."""
    vertices, _, edges, driven = MESHES[mesh_name]()
    mesh = TwoLayerMesh(vertices, edges, SpringParams(integrator=integrator, steps_per_frame=steps))
    reference = TwoLayerMesh(vertices, edges, SpringParams(steps_per_frame=96))
    squared = [np.mean((mesh.relax(contour_targets(vertices, f, 1.0), driven)
                        - reference.relax(contour_targets(vertices, f, 1.0), driven)) ** 2)
               for f in range(frames)]
    return float(np.sqrt(np.mean(squared)))


def run(mesh_name, size_name, integrator, steps, frames):
    """Synthesise ``frames`` frames; return (physics, render) seconds."""
    h, w = SIZES[size_name]
    vertices, triangles, edges, driven = MESHES[mesh_name]()
    extent = np.ptp(vertices[:, :2], axis=0)
    scale = np.sqrt(h * w / 3.0 / np.prod(extent))  # pixels per model unit: a third of the frame
    centre = np.array([w / 2.0, h / 2.0])
    mesh = TwoLayerMesh(vertices, edges, SpringParams(integrator=integrator, steps_per_frame=steps))
    y, u, v = keyframe(h, w)
    renderer = FaceRenderer(y, u, v, scale * vertices[:, :2] + centre, triangles)
    physics = render = 0.0
    for f in range(frames):
        phase = 2 * np.pi * f / 25.0
        t0 = time.perf_counter()
        skin = mesh.relax(contour_targets(vertices, f, 3.0 / scale), driven)
        t1 = time.perf_counter()
        pose = rotation(0.05 * np.sin(phase), 0.1 * np.sin(0.5 * phase), 0.03 * np.cos(phase))
        dst = scale * (skin @ pose.T[:, :2]) + centre + (2.0 * np.sin(phase), 0.0)  # orthographic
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
    print(f"one thread; best of {args.repeats} runs of {args.frames} frames")
    for mesh_name, build in MESHES.items():
        vertices, triangles, edges, driven = build()
        print(f"{mesh_name}: {len(vertices)} vertices, {len(triangles)} triangles, {len(edges)} springs, "
              f"{driven.sum()} driven")
        for size_name, (h, w) in SIZES.items():
            for integrator, steps in CONFIGS:
                times = [run(mesh_name, size_name, integrator, steps, args.frames) for _ in range(args.repeats)]
                physics, render = min(times, key=sum)
                print(f"  {size_name:4s} {w}x{h}  {integrator:8s} steps/frame={steps:2d}  "
                      f"{args.frames / (physics + render):6.1f} fps   physics {1e3 * physics / args.frames:5.2f} ms"
                      f"   warp+composite {1e3 * render / args.frames:5.2f} ms")
        for integrator, steps in CONFIGS:
            print(f"  {integrator:8s} steps/frame={steps:2d}: RMS distance from explicit with 96 steps "
                  f"{deviation(mesh_name, integrator, steps):.4f} x the delta amplitude")


if __name__ == "__main__":
    main()
