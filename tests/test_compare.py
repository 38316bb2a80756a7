"""The peer comparison: elementary-stream parsing, the face box, and one real ffmpeg peer encode."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess

import numpy as np
import pytest
from conftest import clip_path

import codec.eval.compare as compare_module
from codec.cli import report_main, report_parser
from codec.eval.compare import compare
from codec.eval.elementary import access_unit_sizes
from codec.eval.face_box import face_box_from_landmarks
from codec.eval.fc_sweep import encode_defaults, fc_label, is_default, resolve
from codec.eval.peers import PEERS, parse_peers
from codec.eval.rd_markdown import format_markdown
from codec.eval.rd_plot import plot_rd

needs_ffmpeg = pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")


def nal(header: bytes, body: bytes = b"\x11\x22", long: bool = False) -> bytes:
    return (b"\x00\x00\x00\x01" if long else b"\x00\x00\x01") + header + body


def test_h264_access_units_split_at_first_slices_and_parameter_sets():
    sps, pps, sei = nal(b"\x67"), nal(b"\x68"), nal(b"\x06")
    idr = nal(b"\x65", b"\x88\x01")  # first_mb_in_slice = 0
    idr2 = nal(b"\x65", b"\x48\x01")  # a second slice of the same picture (first_mb != 0)
    p1, p2 = nal(b"\x41", b"\x9a\x02", long=True), nal(b"\x41", b"\x9a\x01")
    stream = sps + pps + sei + idr + idr2 + p1 + sei + p2
    sizes = access_unit_sizes(stream, "h264")
    assert sizes == [len(sps + pps + sei + idr + idr2), len(p1), len(sei + p2)]
    assert sum(sizes) == len(stream)


def test_hevc_access_units_keep_suffix_sei_with_their_picture():
    vps, sps, pps = nal(b"\x40\x01"), nal(b"\x42\x01"), nal(b"\x44\x01")
    idr = nal(b"\x26\x01", b"\xaf\x08")  # IDR_W_RADL, first_slice_segment_in_pic_flag = 1
    suffix = nal(b"\x50\x01")  # suffix SEI (type 40)
    trail = nal(b"\x02\x01", b"\xd0\x04", long=True)  # TRAIL_R, first slice
    sizes = access_unit_sizes(vps + sps + pps + idr + suffix + trail, "hevc")
    assert sizes == [len(vps + sps + pps + idr + suffix), len(trail)]


def test_av1_temporal_units_begin_at_temporal_delimiters():
    td = b"\x12\x00"  # OBU_TEMPORAL_DELIMITER, has_size, size 0
    seq = b"\x0a\x03abc"  # OBU_SEQUENCE_HEADER, size 3
    frame = b"\x32\x82\x01" + bytes(130)  # OBU_FRAME, LEB128 size 130
    sizes = access_unit_sizes(td + seq + frame + td + frame, "obu")
    assert sizes == [2 + 5 + 133, 2 + 133]


def test_face_box_is_the_bounding_box_of_the_mesh_points(tmp_path):
    pts = np.full((3, 478, 2), 50.0, np.float32)
    pts[1, 10] = (20.2, 30.7)
    pts[2, 400] = (120.9, 99.1)
    pts[0, 470] = (0.0, 0.0)  # an iris point: not part of the mesh
    path = tmp_path / "x.landmarks.npz"
    np.savez(path, landmarks=pts)
    assert face_box_from_landmarks(path, 176, 144) == (20, 30, 121, 100)
    assert face_box_from_landmarks(path, 176, 144, frames=2) == (20, 30, 51, 51)
    assert face_box_from_landmarks(path, 100, 144) == (20, 30, 100, 100)


def test_parse_peers():
    assert parse_peers("x264,x265,av1") == ["x264", "x265", "av1"]
    assert parse_peers("all") == list(PEERS)
    with pytest.raises(ValueError, match="unknown peer 'vp9'"):
        parse_peers("x264,vp9")


def test_compare_options_parse_on_fc_reports_parser(capsys):
    p = report_parser()
    args = p.parse_args(["REF.y4m", "--compare", "x264,av1", "--frames", "10", "--markdown", "r.md"])
    assert args.compare == ["x264", "av1"] and args.frames == 10 and args.markdown == "r.md"
    assert p.parse_args(["REF.y4m", "S.fcb"]).compare is None
    args = p.parse_args(["REF.y4m", "S.fcb", "--compare", "all", "--plot", "rd.png", "--json"])
    assert args.compare == list(PEERS) and args.plot == "rd.png" and args.json
    with pytest.raises(SystemExit):
        p.parse_args(["REF.y4m", "--compare", "vp9"])
    assert "unknown peer 'vp9'" in capsys.readouterr().err


def test_fc_only_comparison_needs_no_ffmpeg(tmp_path):
    ref = clip_path("suzie_qcif_120f")
    default_q = encode_defaults()["keyframe_quality"]
    sweep = [{"mode": "freeze", "keyframe_quality": min(100, default_q + 40)}]
    result = compare(ref, [], frames=6, fc_sweep=sweep)
    pts = result["curves"]["fc-freeze"]
    # The freeze point at encode()'s defaults is added to the sweep.
    assert [p["params"] for p in pts] == [resolve(sweep[0]), {"mode": "freeze", "keyframe_quality": default_q}]
    assert [p["default"] for p in pts] == [False, True]
    assert all(p["frames_decoded"] == 6 and p["face_psnr_y"] is not None for p in pts)
    assert pts[0]["bytes_total"] > pts[1]["bytes_total"]
    assert result["bd_vs_anchor"] == {}
    json.dumps(result)
    assert f"| fc-freeze | freeze Q={default_q} (default) |" in format_markdown(result)


def test_sweep_keywords_take_encode_defaults():
    d = encode_defaults()
    assert {"mode", "keyframe_quality"} <= set(d)
    assert is_default({}) and is_default({"mode": "freeze"})
    assert not is_default({"keyframe_quality": d["keyframe_quality"] + 1})
    assert "quality" not in resolve({"mode": "freeze"})  # freeze has no parameter quality
    assert fc_label({"mode": "freeze", "keyframe_quality": 7}) == "freeze Q=7"


@needs_ffmpeg
def test_x264_on_a_short_cut(tmp_path, monkeypatch, capsys):
    ref = clip_path("foreman_qcif_100f")
    monkeypatch.setattr(compare_module, "FC_SWEEP", [{"mode": "freeze"}])
    monkeypatch.setitem(PEERS, "x264", dataclasses.replace(PEERS["x264"], crfs=(45, 51)))
    status = report_main([str(ref), "--compare", "x264", "--frames", "10", "--compare-dir", str(tmp_path / "streams"),
                          "--plot", str(tmp_path / "rd.png"), "--markdown", str(tmp_path / "rd.md"), "--json"])
    assert status == 0
    result = json.loads(capsys.readouterr().out)
    x264 = result["curves"]["x264"]
    assert [p["params"]["crf"] for p in x264] == [45, 51]
    for p in x264:
        data = open(p["stream"], "rb").read()
        assert len(data) == p["bytes_total"]  # the raw elementary stream is what is counted
        assert data.startswith(b"\x00\x00\x00\x01")  # Annex B, no container
        assert p["frames_decoded"] == 10 and p["access_units"] == 10
        assert p["bytes_info_sei"] > 0 and b"x264 - core" not in data  # the info SEI was removed
        steady = p["kbps_steady_state"] * result["duration_s"] * 1000 / 8
        assert steady + p["bytes_first_frame"] == pytest.approx(p["bytes_total"])
        if shutil.which("ffprobe"):
            probe = subprocess.run(
                ["ffprobe", "-v", "error", "-f", "h264", "-show_entries", "frame=pict_type", "-of", "csv=p=0",
                 p["stream"]], capture_output=True, text=True, check=True,
            ).stdout.split()
            assert len(probe) == 10 and probe.count("I") == 1 and probe[0] == "I"  # one keyframe
    assert x264[0]["kbps_total"] > x264[1]["kbps_total"]
    assert x264[1]["psnr_y"] < x264[0]["psnr_y"]
    assert result["face_box"] is not None and set(result["bd_vs_anchor"]) == {"fc-freeze"}
    assert (tmp_path / "rd.png").stat().st_size > 0
    md = (tmp_path / "rd.md").read_text()
    assert "](rd.png)" in md and "| x264 | CRF 51 |" in md
    plot_rd(result, tmp_path / "again.png")

