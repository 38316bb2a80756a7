"""Where the commands write: FIFOs, devices and descriptor paths are written straight through,
symbolic links are followed, directories are refused, and no output may overwrite an input."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import threading
from pathlib import Path

import pytest
from cli_checks import BIN, check_one_line, device_copy, face_clip, freeze_stream, leftovers

from codec.cli import decode_main, encode_main


@pytest.fixture
def stream(tmp_path, small_clip) -> Path:
    return freeze_stream(small_clip, tmp_path / "s.fcb")


@pytest.fixture
def decoded(tmp_path, stream) -> bytes:
    """What fc-decode writes for ``stream``."""
    out = tmp_path / "reference.y4m"
    assert decode_main([str(stream), "-o", str(out), "--quiet"]) == 0
    data = out.read_bytes()
    out.unlink()
    return data


def test_a_fifo_is_written_through(tmp_path, stream, decoded):
    fifo = tmp_path / "pipe.y4m"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(fifo.read_bytes()), daemon=True)
    reader.start()
    assert decode_main([str(stream), "-o", str(fifo), "--quiet"]) == 0
    reader.join(60)
    assert received == [decoded]
    assert fifo.is_fifo()
    assert leftovers(tmp_path, stream, fifo, tmp_path / "small.y4m") == []


def test_a_device_stays_a_device(tmp_path, stream):
    null = device_copy(tmp_path, "null")
    assert decode_main([str(stream), "-o", null, "--quiet"]) == 0
    assert stat.S_ISCHR(os.stat(null).st_mode)


def test_a_descriptor_link_is_standard_output(tmp_path, stream, decoded):
    """``-o /dev/stdout``: a link into /proc/self/fd, made here so that a regression replaces only it."""
    stdout = tmp_path / "stdout"
    stdout.symlink_to("/proc/self/fd/1")
    run = subprocess.run([str(BIN / "fc-decode"), str(stream), "-o", str(stdout), "--quiet"], capture_output=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout == decoded
    assert stdout.is_symlink()


@pytest.mark.parametrize("target_exists", [True, False])
def test_a_symlink_is_followed_and_kept(tmp_path, stream, decoded, target_exists):
    target, link = tmp_path / "real.y4m", tmp_path / "link.y4m"
    if target_exists:
        target.write_bytes(b"old")
        target.chmod(0o640)
    link.symlink_to(target.name)
    assert decode_main([str(stream), "-o", str(link), "--quiet"]) == 0
    assert link.is_symlink() and target.read_bytes() == decoded
    if target_exists:
        assert target.stat().st_mode & 0o777 == 0o640  # a replaced file keeps its permissions
    assert leftovers(tmp_path, stream, link, target, tmp_path / "small.y4m") == []


@pytest.mark.parametrize("name", ["folder", "folder/", "absent/"])
def test_a_directory_is_refused(tmp_path, capsys, stream, name):
    (tmp_path / "folder").mkdir()
    out = f"{tmp_path}/{name}"  # (a Path would drop the trailing slash)
    assert decode_main([str(stream), "-o", out, "--quiet"]) == 2
    check_one_line(capsys.readouterr().err, out, "cannot write: Is a directory")
    assert not list((tmp_path / "folder").iterdir()) and not (tmp_path / "absent").exists()


def test_an_output_equal_to_the_input_is_refused(tmp_path, capsys, small_clip):
    before = small_clip.read_bytes()
    hard = tmp_path / "hard.y4m"
    os.link(small_clip, hard)
    soft = tmp_path / "soft.y4m"
    soft.symlink_to(small_clip)
    for out in (small_clip, hard, soft):
        assert encode_main([str(small_clip), str(out), "--mode", "freeze", "--quiet"]) == 2
        check_one_line(capsys.readouterr().err, str(out), "is the input", "refusing to overwrite it")
    assert small_clip.read_bytes() == before
    assert leftovers(tmp_path, small_clip, hard, soft) == []


def test_the_default_decode_output_may_not_be_the_stream(tmp_path, capsys, stream):
    named_y4m = tmp_path / "x.y4m"
    named_y4m.write_bytes(stream.read_bytes())
    assert decode_main([str(named_y4m), "--quiet"]) == 2
    check_one_line(capsys.readouterr().err, "x.y4m: is the input (the same file)")
    assert named_y4m.read_bytes() == stream.read_bytes()


def test_stdin_from_the_output_file_is_refused(tmp_path, small_clip):
    before = small_clip.read_bytes()
    with open(small_clip, "rb") as stdin:
        run = subprocess.run([str(BIN / "fc-encode"), "-", str(small_clip), "--mode", "freeze"], stdin=stdin,
                             capture_output=True, text=True)
    assert run.returncode == 2
    check_one_line(run.stderr, str(small_clip), "is the input -")
    assert small_clip.read_bytes() == before


@pytest.mark.parametrize("trace, overlay, message", [
    ("out.fcb", None, "out.fcb: given for two outputs; give each its own file"),
    (None, "face.y4m", "face.y4m: is the input"),
    ("same.txt", "same.txt", "same.txt: given for two outputs"),
])
def test_the_outputs_of_an_encode_are_distinct_files(tmp_path, capsys, monkeypatch, trace, overlay, message):
    monkeypatch.chdir(tmp_path)
    clip = face_clip(tmp_path / "face.y4m", 2)
    before = clip.read_bytes()
    args = (["face.y4m", "out.fcb", "--quiet"] + (["--trace", trace] if trace else [])
            + (["--overlay", overlay] if overlay else []))
    assert encode_main(args) == 2
    check_one_line(capsys.readouterr().err, message)
    assert clip.read_bytes() == before
    assert leftovers(tmp_path, clip) == []


def test_trace_and_overlay_need_model_mode(tmp_path, capsys, small_clip):
    out, trace = tmp_path / "o.fcb", tmp_path / "t.jsonl"
    assert encode_main([str(small_clip), str(out), "--mode", "freeze", "--trace", str(trace)]) == 2
    check_one_line(capsys.readouterr().err, "--trace and --overlay need --mode appearance or model")
    assert not out.exists() and not trace.exists()
    # No face in random pixels: the scene is coded, and the trace says so frame by frame.
    assert encode_main([str(small_clip), str(out), "--trace", str(trace), "--quiet"]) == 0
    rows = [json.loads(line) for line in trace.read_text().splitlines()]
    assert rows and all(r["mode"] == "scene" and r["points5"] is None for r in rows)
