"""The freeze baseline end to end on the real clips: encode, decode, report, inspect."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import CLIPS, clip_path

from codec.cli import decode_main, encode_main, inspect_main, report_main


def read_y4m_independently(path: Path) -> tuple[bytes, list[np.ndarray]]:
    """Header line and the luma planes of a 4:2:0 Y4M file, parsed without codec.files.y4m."""
    data = path.read_bytes()
    end = data.index(b"\n")
    header = data[:end]
    tokens = {t[0]: t[1:] for t in header.decode().split()[1:]}
    w, h = int(tokens["W"]), int(tokens["H"])
    size = w * h * 3 // 2
    lumas, pos = [], end + 1
    while pos < len(data):
        assert data[pos : pos + 6] == b"FRAME\n"
        pos += 6
        lumas.append(np.frombuffer(data, np.uint8, w * h, pos).reshape(h, w))
        pos += size
    return header, lumas


def independent_mean_psnr(ref: list[np.ndarray], dec: list[np.ndarray]) -> float:
    values = []
    for a, b in zip(ref, dec):
        err = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
        values.append(10 * np.log10(255**2 / err))
    return float(np.mean(values))


@pytest.fixture(scope="module")
def freeze_runs(tmp_path_factory):
    """Each shared clip encoded in freeze mode, decoded and reported (JSON)."""
    out = tmp_path_factory.mktemp("freeze")
    runs = {}
    for name in CLIPS:
        ref = clip_path(name)
        fcb, dec = out / f"{name}.fcb", out / f"{name}.y4m"
        assert encode_main([str(ref), str(fcb), "--mode", "freeze", "--quiet"]) == 0
        assert decode_main([str(fcb), "-o", str(dec), "--quiet"]) == 0
        runs[name] = (ref, fcb, dec)
    return runs


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_freeze_decode_has_the_right_frames_and_header(freeze_runs, name):
    ref, fcb, dec = freeze_runs[name]
    width, height, frames = CLIPS[name]
    ref_header, ref_lumas = read_y4m_independently(ref)
    dec_header, dec_lumas = read_y4m_independently(dec)
    assert len(dec_lumas) == frames
    assert dec_lumas[0].shape == (height, width)
    for key in (b"W", b"H", b"F", b"A", b"C"):
        ref_tok = [t for t in ref_header.split() if t.startswith(key)]
        dec_tok = [t for t in dec_header.split() if t.startswith(key)]
        assert ref_tok == dec_tok
    # Every frame is the keyframe.
    assert all(np.array_equal(d, dec_lumas[0]) for d in dec_lumas)


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_report_psnr_agrees_with_independent_computation(freeze_runs, name, capsys):
    ref, fcb, dec = freeze_runs[name]
    assert report_main([str(ref), str(fcb), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    _, ref_lumas = read_y4m_independently(ref)
    _, dec_lumas = read_y4m_independently(dec)
    assert report["frames"] == CLIPS[name][2]
    assert abs(report["psnr"]["y"] - independent_mean_psnr(ref_lumas, dec_lumas)) <= 0.05
    assert report["bytes"]["total"] == fcb.stat().st_size
    assert sum(report["bytes"][c] for c in ("header", "keyframe", "pose", "contours", "overhead")) == fcb.stat().st_size
    assert report["bytes"]["pose"] == report["bytes"]["contours"] == 0
    seconds = report["frames"] / report["fps"]
    assert report["kbps"]["total"] == pytest.approx(fcb.stat().st_size * 8 / seconds / 1000)
    assert 0 < report["kbps"]["steady_state"] < report["kbps"]["total"]
    # The first frame is the keyframe itself: its PSNR is far above the frozen later frames.
    assert report["per_frame"][0]["psnr_y"] > report["psnr"]["y"]


def test_report_with_decoded_file_box_and_plot(freeze_runs, tmp_path, capsys):
    ref, fcb, dec = freeze_runs["suzie_qcif_120f"]
    plot = tmp_path / "psnr.png"
    argv = [str(ref), str(fcb), "--decoded", str(dec), "--box", "40,10,130,130", "--json", "--plot", str(plot)]
    assert report_main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["face_box"] == [40, 10, 130, 130]
    assert report["face_psnr_y"] is not None and 5 < report["face_psnr_y"] < 60
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert report_main([str(ref), str(fcb)]) == 0
    assert "PSNR Y" in capsys.readouterr().out


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_encoding_is_deterministic(freeze_runs, name, tmp_path):
    ref, fcb, _ = freeze_runs[name]
    again = tmp_path / "again.fcb"
    assert encode_main([str(ref), str(again), "--mode", "freeze", "--quiet"]) == 0
    assert again.read_bytes() == fcb.read_bytes()


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_inspect_lists_every_packet(freeze_runs, name, capsys):
    _, fcb, _ = freeze_runs[name]
    assert inspect_main([str(fcb)]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    frames = CLIPS[name][2]
    groups = [r for r in rows if r["type"] == "frame"]
    assert [r["type"] for r in rows] == ["header", "keyframe"] + ["frame"] * len(groups) + ["end"]
    assert [r["frame"] + i for r in groups for i in range(r["frames"])] == list(range(frames))
    offset = 4
    for r in rows:
        assert r["offset"] == offset and r["crc_ok"]
        offset += r["size"]
    assert offset == fcb.stat().st_size
    assert rows[-1]["frame_count"] == frames
