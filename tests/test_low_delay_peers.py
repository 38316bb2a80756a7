"""The low-delay peers of ``fc-report --compare`` (what a call codec runs): their streams are
checked free of frame reordering, and a random-access stream is refused."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from conftest import sample_clip

from codec.bench.elementary import av1_shows_every_frame_at_once
from codec.bench.peers import PEERS, CompareError, peer_command, run_ffmpeg
from codec.bench.rd_points import check_low_delay

needs_ffmpeg = pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")


def encode(tmp_path, args: list[str], fmt: str):
    clip = sample_clip(tmp_path / "clip.y4m", 20)
    out = tmp_path / f"out.{fmt}"
    subprocess.run(["ffmpeg", "-loglevel", "error", "-y", "-i", str(clip), *args, "-f", fmt, str(out)], check=True)
    return out


@needs_ffmpeg
@pytest.mark.parametrize("name", [n for n, p in PEERS.items() if p.low_delay])
def test_every_low_delay_peer_gives_a_reorder_free_stream(tmp_path, name):
    peer = PEERS[name]
    clip = sample_clip(tmp_path / "clip.y4m", 20)
    out = tmp_path / f"out.{peer.fmt}"
    crf = peer.max_crf - 6
    run_ffmpeg(peer_command(peer, clip, crf, out), name)
    check_low_delay(out.read_bytes(), out, peer.fmt, name)  # raises if it reorders


@needs_ffmpeg
def test_random_access_streams_are_refused(tmp_path):
    x264 = encode(tmp_path, ["-c:v", "libx264", "-preset", "veryslow", "-crf", "40", "-threads", "1"], "h264")
    with pytest.raises(CompareError, match="reorders frames"):
        check_low_delay(x264.read_bytes(), x264, "h264", "x264 with B-frames")
    aom = encode(tmp_path, ["-c:v", "libaom-av1", "-cpu-used", "6", "-crf", "50", "-b:v", "0", "-threads", "1"], "obu")
    assert not av1_shows_every_frame_at_once(aom.read_bytes())  # libaom's default lag codes hidden alt-refs
