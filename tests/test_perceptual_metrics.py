"""MS-SSIM against pytorch-msssim, VMAF against libvmaf run alongside, chroma PSNR in the face box."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import sample_clip

from codec.files.y4m import Y4MReader
from codec.frame import Frame
from codec.metrics import MS_SSIM_WEIGHTS, ms_ssim, ms_ssim_scales, similarity_db, ssim
from codec.report.frame_quality import chroma_box, compare_frames

SAMPLE = Path(__file__).resolve().parents[1] / "codec" / "data" / "foreman_qcif_50f.y4m"


def _window64():
    torch = pytest.importorskip("torch")
    x = torch.arange(11, dtype=torch.float64) - 5
    w = torch.exp(-(x**2) / (2 * 1.5**2))
    return (w / w.sum()).reshape(1, 1, 1, 11)


def _cif_pair():
    rng = np.random.default_rng(7)
    with Y4MReader(SAMPLE) as reader:
        y = next(iter(reader)).y
    a = cv2.resize(y, (352, 288), interpolation=cv2.INTER_CUBIC)
    b = np.clip(cv2.GaussianBlur(a, (5, 5), 1.2) + rng.normal(0, 6, a.shape), 0, 255).astype(np.uint8)
    return a, b


def test_ms_ssim_matches_pytorch_msssim_on_cif():
    torch = pytest.importorskip("torch")
    pytorch_msssim = pytest.importorskip("pytorch_msssim")
    a, b = _cif_pair()
    ref = pytorch_msssim.ms_ssim(torch.from_numpy(a[None, None].astype(np.float64)),
                                 torch.from_numpy(b[None, None].astype(np.float64)), data_range=255,
                                 win=_window64())  # its own window is float32; the definition's, in float64
    assert ms_ssim_scales(*a.shape) == 5
    assert ms_ssim(a, b) == pytest.approx(float(ref), abs=1e-12)
    assert 0.5 < ms_ssim(a, b) < 0.99 and ms_ssim(a, a) == pytest.approx(1.0)


def test_ms_ssim_on_small_planes_drops_the_scales_without_a_window():
    torch = pytest.importorskip("torch")
    ssim_module = pytest.importorskip("pytorch_msssim.ssim")
    a, b = (p[40:136, 60:140] for p in _cif_pair())  # 96 x 80: scales 80, 40, 20 hold an 11-px window
    assert ms_ssim_scales(*a.shape) == 3
    x, y = (torch.from_numpy(p[None, None].astype(np.float64)) for p in (a, b))
    terms = []
    for level in range(3):
        s, cs = ssim_module._ssim(x, y, data_range=255, win=_window64(), size_average=False)
        terms.append(float(cs) if level < 2 else float(s))
        x, y = torch.nn.functional.avg_pool2d(x, 2), torch.nn.functional.avg_pool2d(y, 2)
    w = np.array(MS_SSIM_WEIGHTS[:3]) * sum(MS_SSIM_WEIGHTS) / sum(MS_SSIM_WEIGHTS[:3])
    assert ms_ssim(a, b) == pytest.approx(float(np.prod(np.array(terms) ** w)), abs=1e-12)
    assert ms_ssim(a, b) > ssim(a, b)  # the coarse scales forgive the noise


def test_similarity_db():
    assert similarity_db(0.9) == pytest.approx(10.0)
    assert similarity_db(1.0) == 100.0


def _libvmaf(ref: list[Frame], dist: list[Frame], log: Path) -> float:
    """libvmaf's VMAF of ``dist`` against ``ref`` (its default model, vmaf_v0.6.1; mean over frames),
    through the FFmpeg that PyAV bundles: the reference implementation, run on this machine."""
    import gc

    av = pytest.importorskip("av")
    if "libvmaf" not in av.filter.filters_available:
        pytest.skip("PyAV's FFmpeg has no libvmaf filter")
    height, width = ref[0].y.shape

    def drain(sink):
        try:
            while True:
                sink.pull()
        except (av.BlockingIOError, av.EOFError):
            pass

    def run():
        graph = av.filter.Graph()
        args = f"video_size={width}x{height}:pix_fmt=yuv420p:time_base=1/25:pixel_aspect=1/1"
        sources = [graph.add("buffer", args) for _ in range(2)]  # libvmaf takes the distorted clip first
        vmaf, sink = graph.add("libvmaf", f"log_fmt=json:log_path={log}"), graph.add("buffersink")
        for pad, source in enumerate(sources):
            source.link_to(vmaf, 0, pad)
        vmaf.link_to(sink)
        graph.configure()
        for i, pair in enumerate(zip(dist, ref)):
            for source, f in zip(sources, pair):
                frame = av.VideoFrame.from_ndarray(np.concatenate([p.ravel() for p in f.planes]).reshape(-1, width),
                                                   format="yuv420p")
                frame.pts = i
                source.push(frame)
            drain(sink)
        for source in sources:
            source.push(None)
        drain(sink)

    run()
    gc.collect()  # libvmaf pools the frames and writes its log when the graph is freed
    return json.loads(log.read_text())["pooled_metrics"]["vmaf"]["mean"]


def _blurred(frames: list[Frame], sigma: float, step: int) -> list[Frame]:
    """The frames' luma blurred by ``sigma`` and quantised to ``step`` levels."""
    return [Frame((cv2.GaussianBlur(f.y, (5, 5), sigma) // step * step + step // 2).astype(np.uint8), f.u, f.v)
            for f in frames]


def test_vmaf_agrees_with_libvmaf(tmp_path):
    """The bundled sample's first 30 frames against their luma blurred and quantised, scored by
    vmaf-torch here and by libvmaf on the same machine.

    vmaf-torch computes in floating point where libvmaf uses fixed point; its authors measured
    differences of at most 0.027 (mean 0.006) against libvmaf on the 79 clips of the Netflix
    public dataset (vmaf-torch 1.1.0's README).  0.05 is that bound with a margin.
    """
    pytest.importorskip("vmaf_torch")
    with Y4MReader(SAMPLE) as reader:
        ref = [f for _, f in zip(range(30), reader)]
    dist = _blurred(ref, 1.0, 8)
    expected = _libvmaf(ref, dist, tmp_path / "vmaf.json")
    assert 40 < expected < 95  # a middling distortion: neither end of the scale, where clipping hides errors
    assert compare_frames(ref, dist, vmaf=True).vmaf == pytest.approx(expected, abs=0.05)


def test_vmaf_is_highest_for_identical_clips_and_falls_as_the_distortion_grows():
    pytest.importorskip("vmaf_torch")
    with Y4MReader(SAMPLE) as reader:
        ref = [f for _, f in zip(range(8), reader)]
    scores = [compare_frames(ref, dist, vmaf=True).vmaf
              for dist in (ref, _blurred(ref, 0.8, 4), _blurred(ref, 1.0, 8), _blurred(ref, 2.0, 16))]
    assert scores[0] > 99  # identical clips: the top of the scale
    assert all(0 <= s <= 100 for s in scores)
    assert scores == sorted(scores, reverse=True) and len(set(scores)) == 4, scores


def test_face_chroma_psnr_sees_a_chroma_defect_inside_the_box():
    with Y4MReader(SAMPLE) as reader:
        ref = [f for _, f in zip(range(2), reader)]
    box = (40, 20, 120, 110)
    x0, y0, x1, y1 = chroma_box(box)
    assert (x0, y0, x1, y1) == (20, 10, 60, 55)
    bad = []
    for f in ref:
        u = f.u.copy()
        u[y0:y0 + 4, x0:x1] = 255  # a colour stripe across the top of the face
        bad.append(Frame(f.y, u, f.v))
    q = compare_frames(ref, bad, box, perceptual=True)
    row = q.rows[0]
    assert row["face_psnr_y"] == 100.0 and row["face_psnr_v"] == 100.0
    assert row["face_psnr_u"] < row["psnr_u"] < 100.0  # the box's U PSNR shows the stripe most
    assert row["face_msssim_y"] == pytest.approx(1.0) and row["msssim_y"] == pytest.approx(1.0)


def test_fc_report_perceptual_adds_measures_and_leaves_the_default_report_alone(tmp_path):
    import codec
    from codec.report.report import format_report, measure

    clip = sample_clip(tmp_path / "clip.y4m", 5)
    codec.encode(clip, tmp_path / "s.fcb", mode="freeze", quiet=True)
    box = (40, 20, 120, 110)
    plain = measure(clip, tmp_path / "s.fcb", box=box)
    rich = measure(clip, tmp_path / "s.fcb", box=box, perceptual=True)
    assert "perceptual" not in plain and "msssim_y" not in plain["per_frame"][0]
    assert {k: rich[k] for k in plain if k != "per_frame"} == {k: plain[k] for k in plain if k != "per_frame"}
    q = rich["perceptual"]
    assert 0 < q["face_msssim_y"] <= 1 and 0 <= q["vmaf"] <= 100 and q["face_psnr_u"] > 20
    assert {"msssim_y", "face_msssim_y", "face_psnr_u", "face_psnr_v"} <= set(rich["per_frame"][0])
    assert "VMAF" in format_report(rich) and "VMAF" not in format_report(plain)
