"""The peer comparison: elementary-stream parsing, the face box, and one real ffmpeg peer encode."""

from __future__ import annotations

import dataclasses
import functools
import json
import shutil
import subprocess

import cv2
import numpy as np
import pytest
from conftest import clip_path, sample_clip

import codec
import codec.bench.compare as compare_module
import codec.bench.strip as strip_module
from codec.bench.compare import compare
from codec.bench.elementary import access_unit_sizes
from codec.bench.envelope import best_within, envelope, nearest_rate
from codec.bench.face_box import face_box_from_landmarks
from codec.bench.fc_sweep import encode_defaults, fc_label, for_clip, is_default, resolve
from codec.bench.peer_configs import Config, repeat_frames
from codec.bench.peers import PEERS, parse_peers
from codec.bench.rd_markdown import format_markdown
from codec.bench.rd_points import peer_point
from codec.cli import report_main, report_parser
from codec.files.y4m import Y4MReader, Y4MWriter

SAMPLE = codec.__path__[0] + "/data/foreman_qcif_50f.y4m"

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


@pytest.mark.slow
def test_fc_only_comparison_needs_no_ffmpeg(tmp_path):
    ref = clip_path("suzie_qcif_120f")
    default_q = encode_defaults()["keyframe_quality"]
    sweep = [{"mode": "freeze", "keyframe_quality": min(100, default_q + 40)}]
    result = compare(ref, [], frames=6, fc_sweep=sweep)
    pts = result["fc"]["fc-freeze"]
    # The freeze point at encode()'s defaults is added to the sweep.
    assert [p["params"] for p in pts] == [resolve(sweep[0]), {"mode": "freeze", "keyframe_quality": default_q}]
    assert [p["default"] for p in pts] == [False, True]
    assert all(p["frames_decoded"] == 6 and p["face_psnr_y"] is not None for p in pts)
    assert pts[0]["bytes_total"] > pts[1]["bytes_total"]
    assert result["bd"] == {"fc-freeze": {}} and result["points"] == {}
    json.dumps(result)
    assert f"| fc-freeze | sweep | freeze Q={default_q} (default) |" in format_markdown(result)


def test_sweep_keywords_take_encode_defaults():
    d = encode_defaults()
    assert {"mode", "keyframe_quality"} <= set(d)
    assert is_default({}) and is_default({"mode": "freeze"})
    assert not is_default({"mode": "model", "keyframe_quality": d["keyframe_quality"] + 1})
    assert not is_default({"rate": 3})
    assert is_default({"keyframe_quality": 99})  # appearance mode's keyframe is its base layer's
    assert "quality" not in resolve({"mode": "freeze"})  # freeze has no parameter quality
    assert fc_label({"mode": "freeze", "keyframe_quality": 7}) == "freeze Q=7"
    assert fc_label({"rate": 3}) == "appearance 3 kbit/s q=25"
    assert for_clip({"rate": 3}, 352, 288, 15.0)["rate"] == 6  # 4x the pixels, half the frame rate


@pytest.mark.slow
@needs_ffmpeg
def test_x264_on_a_short_cut(tmp_path, monkeypatch, capsys):
    ref = clip_path("foreman_qcif_100f")
    monkeypatch.setattr(compare_module, "FC_SWEEP", [{"mode": "freeze"}])
    narrow = functools.partial(compare, crfs={"x264": (45, 51)}, fps_divisors=(1, 3), scale_divisors=(1, 2))
    monkeypatch.setattr(compare_module, "compare", narrow)  # the CLI imports it when --compare runs
    status = report_main([str(ref), "--compare", "x264", "--frames", "10", "--compare-dir", str(tmp_path / "streams"),
                          "--plot", str(tmp_path / "rd.png"), "--markdown", str(tmp_path / "rd.md"),
                          "--strip", str(tmp_path / "strip.png"), "--rate-plot", str(tmp_path / "rate.png"),
                          "--jobs", "2", "--json"])
    assert status == 0
    result = json.loads(capsys.readouterr().out)
    x264 = result["points"]["x264"]
    assert [(p["params"]["crf"], p["params"]["fps_divisor"], p["params"]["scale"]) for p in x264] == [
        (45, 1, 1.0), (51, 1, 1.0), (45, 1, 0.5), (51, 1, 0.5), (45, 3, 1.0), (51, 3, 1.0), (45, 3, 0.5), (51, 3, 0.5)]
    for p in x264:
        data = open(p["stream"], "rb").read()
        assert len(data) == p["bytes_total"]  # the raw elementary stream is what is counted
        assert data.startswith(b"\x00\x00\x00\x01")  # Annex B, no container
        coded = 10 if p["params"]["fps_divisor"] == 1 else 4
        assert p["frames_decoded"] == coded and p["access_units"] == coded
        assert p["bytes_info_sei"] > 0 and b"x264 - core" not in data  # the info SEI was removed
        steady = p["kbps_steady_state"] * result["duration_s"] * 1000 / 8
        assert steady + p["bytes_first_frame"] == pytest.approx(p["bytes_total"])
        assert all(p[k] is not None for k in ("face_psnr_y", "psnr_y", "msssim_y", "face_msssim_y", "vmaf",
                                              "face_vmaf", "face_psnr_u", "face_psnr_v"))
        if shutil.which("ffprobe") and p["params"]["fps_divisor"] == 1:
            probe = subprocess.run(
                ["ffprobe", "-v", "error", "-f", "h264", "-show_entries", "frame=pict_type", "-of", "csv=p=0",
                 p["stream"]], capture_output=True, text=True, check=True,
            ).stdout.split()
            assert len(probe) == 10 and probe.count("I") == 1 and probe[0] == "I"  # one keyframe
    assert x264[0]["kbps_total"] > x264[1]["kbps_total"] and x264[1]["psnr_y"] < x264[0]["psnr_y"]
    assert x264[1]["conversational"] and not x264[5]["conversational"]  # 25 fps / 3 < 10 fps
    assert [p["setting"] for p in result["curves"]["x264"]["full_rate"]] == ["CRF 51, 25 fps 176x144",
                                                                           "CRF 45, 25 fps 176x144"]
    assert set(result["bd"]["fc-freeze"]["x264"]) == {"all", "conversational", "full_rate"}
    for name in ("rd.png", "strip.png", "rate.png"):
        assert (tmp_path / name).stat().st_size > 0
    md = (tmp_path / "rd.md").read_text()
    assert "](rd.png)" in md and "](strip.png)" in md and "| x264 | full rate | CRF 51, 25 fps 176x144 |" in md
    assert len(result["rate_over_time"][0]["kbps"]) == 10


def test_envelope_keeps_exactly_the_undominated_points():
    rng = np.random.default_rng(3)
    pts = [{"kbps_total": float(r), "face_psnr_y": float(q)}
           for r, q in zip(rng.uniform(1, 50, 200), rng.uniform(18, 35, 200))]
    pts += [dict(pts[0]), {"kbps_total": pts[1]["kbps_total"], "face_psnr_y": pts[1]["face_psnr_y"] - 1}]
    env = envelope(pts)

    def dominated(p):
        return any(o["kbps_total"] <= p["kbps_total"] and o["face_psnr_y"] >= p["face_psnr_y"]
                   and (o["kbps_total"], o["face_psnr_y"]) != (p["kbps_total"], p["face_psnr_y"]) for o in pts)

    assert env and not any(dominated(p) for p in env)
    assert all(dominated(p) or any(p is e or p == e for e in env) for p in pts)
    assert [p["kbps_total"] for p in env] == sorted(p["kbps_total"] for p in env)
    assert best_within(env, 10.0) == max((p for p in pts if p["kbps_total"] <= 10), key=lambda p: p["face_psnr_y"])
    assert nearest_rate(env, env[3]["kbps_total"] * 1.01) is env[3]


@needs_ffmpeg
def test_a_static_clip_decimated_by_three_scores_like_its_full_rate_encode(tmp_path):
    with Y4MReader(SAMPLE) as reader:
        info, first = reader.info, next(iter(reader))
    clip = tmp_path / "static.y4m"
    with open(clip, "wb") as f:
        writer = Y4MWriter(f, info)
        for _ in range(24):
            writer.write(first)
    box = (50, 20, 130, 120)
    # A constant quantiser, so that the rate control's view of the frame rate does not enter.
    x264 = dataclasses.replace(PEERS["x264"], args=("-qp", "{crf}", "-g", "{gop}", "-threads", "1"))
    full, third = (peer_point(x264, clip, 30, Config(d, 1, info.width, info.height, info.fps), tmp_path,
                              24, box, perceptual=False) for d in (1, 3))
    assert third["frames_decoded"] == 8 and full["frames_decoded"] == 24
    assert third["face_psnr_y"] == pytest.approx(full["face_psnr_y"], abs=0.1)
    assert third["psnr_y"] == pytest.approx(full["psnr_y"], abs=0.1)
    assert third["kbps_total"] < full["kbps_total"]


def test_repeat_frames_brings_back_the_rate():
    assert list(repeat_frames(iter("abcd"), 3, 10)) == list("aaabbbcccd")
    assert list(repeat_frames(iter("ab"), 3, 10)) == list("aaabbb")


@pytest.mark.slow
@needs_ffmpeg
def test_strip_layout(tmp_path):
    ref = clip_path("suzie_qcif_120f")
    out = tmp_path / "strip.png"
    result = compare(ref, ["x264", "av1"], frames=6, fc_sweep=[{"mode": "freeze"}], crfs={"x264": (51,), "av1": (63,)},
                     fps_divisors=(1, 2), scale_divisors=(1,), perceptual="curves", strip=out)
    layout = result["strip"]
    assert layout["columns"][:2] == ["reference", "fc (fc-freeze)"] and len(layout["columns"]) == 4
    rows = len(layout["frames"])
    assert rows in (3, 4) and layout["frames"][:3] == [0, 3, 5]
    pw, ph = layout["panel"]
    assert (pw, ph) == (176, 144)  # QCIF at its pixels
    top = strip_module.HEADER_LINES * strip_module.LINE_PX + strip_module.GAP
    assert layout["size"] == [4 * pw + 3 * strip_module.GAP, top + rows * ph + (rows - 1) * strip_module.GAP]
    img = cv2.imread(str(out))
    assert img.shape[:2] == (layout["size"][1], layout["size"][0])


def test_side_by_side_has_every_frame(tmp_path):
    src = sample_clip(tmp_path / "clip.y4m", 7)
    codec.encode(src, tmp_path / "s.fcb", mode="freeze", quiet=True)
    assert report_main([str(src), str(tmp_path / "s.fcb"), "--side-by-side", str(tmp_path / "sbs.y4m")]) == 0
    with Y4MReader(tmp_path / "sbs.y4m") as out:
        frames = list(out)
        assert (out.info.width, out.info.height) == (352, 144)
    assert len(frames) == 7
    with Y4MReader(src) as reader:
        assert np.array_equal(frames[3].y[:, :176], list(reader)[3].y)  # the reference on the left
