"""The commands under a hostile environment: stopping signals, a full disk, closed descriptors,
a closed pipe, and a seeded mix of output targets.  Each outcome: one line naming the file, exit
2 (or 128 + the signal), nothing partial left, the inputs intact."""

from __future__ import annotations

import errno
import io
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from cli_checks import BIN, check_one_line, device_copy, face_clip, freeze_stream, leftovers
from conftest import y4m_bytes

from codec.cli import decode_main, encode_main, report_main
from codec.files.atomic import OutputFiles
from codec.files.interrupts import Interrupted, stop_signals_raise

#: Longest a test waits for a command to reach the point it is checking, in seconds (it takes
#: well under one on an idle machine; the slack is for a loaded one).
PATIENCE = 60


# --- stopping signals -------------------------------------------------------------------------

def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def _stop_midway(command: list[str], head: bytes, folder: Path, expected_temporaries: int, sig: int):
    """Run ``command`` in ``folder`` with ``head`` on a stdin kept open, send ``sig`` once its
    temporary outputs exist, and return (exit status, stderr)."""
    # The signal's default disposition in the child, whatever this process inherited (a test run
    # under nohup ignores SIGHUP, and an ignored signal rightly stays ignored: see the nohup test).
    proc = subprocess.Popen(command, cwd=folder, stdin=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(sig, signal.SIG_DFL))
    proc.stdin.write(head)
    proc.stdin.flush()
    deadline = time.monotonic() + PATIENCE
    while len(_temporaries(folder)) < expected_temporaries:
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, "the command never opened its outputs"
        time.sleep(0.01)
    proc.send_signal(sig)
    status = proc.wait(PATIENCE)  # stdin stays open: the command cannot finish on its own
    err = proc.stderr.read().decode()
    proc.stdin.close()
    return status, err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_during_an_encode_leaves_no_output(tmp_path, sig):
    clip = face_clip(tmp_path / "face.y4m", 3)
    head = clip.read_bytes()[: -len(b"FRAME\n") - 176 * 144 * 3 // 2]  # two frames; the encoder waits for more
    command = [str(BIN / "fc-encode"), "-", "out.fcb", "--trace", "out.jsonl", "--overlay", "out.ov.y4m", "--quiet"]
    status, err = _stop_midway(command, head, tmp_path, 3, sig)
    assert status == 128 + sig
    check_one_line(err, "fc-encode: interrupted by", signal.Signals(sig).name)
    assert leftovers(tmp_path, clip) == []


def _large_stream(folder: Path) -> bytes:
    """A FREEZE stream of three frames whose keyframe (random 384x384 at keyframe quality 100, about
    100 kB) outgrows the 64 KiB the stream reader asks of stdin at a time, so that the decoder
    has read its header, and opened its output, while it waits for the rest."""
    clip = folder / "noise.y4m"
    clip.write_bytes(y4m_bytes(384, 384, 3))
    argv = [str(clip), str(folder / "s.fcb"), "--mode", "freeze", "--keyframe-quality", "100", "--quiet"]
    assert encode_main(argv) == 0
    clip.unlink()
    stream = (folder / "s.fcb").read_bytes()
    assert len(stream) > 65536 + 7
    return stream


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_during_a_decode_leaves_no_output(tmp_path, sig):
    head = _large_stream(tmp_path)[:-7]  # without the END packet: the decoder waits for more
    status, err = _stop_midway([str(BIN / "fc-decode"), "-", "-o", "out.y4m", "--quiet"], head, tmp_path, 1, sig)
    assert status == 128 + sig
    check_one_line(err, "fc-decode: interrupted by", signal.Signals(sig).name)
    assert leftovers(tmp_path, tmp_path / "s.fcb") == []


def test_an_ignored_hangup_stays_ignored(tmp_path):
    """Under nohup (SIGHUP ignored by the parent) a hang-up does not stop the command."""
    stream = _large_stream(tmp_path)
    proc = subprocess.Popen([str(BIN / "fc-decode"), "-", "-o", "out.y4m", "--quiet"], cwd=tmp_path,
                            stdin=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN))
    proc.stdin.write(stream[:-7])
    proc.stdin.flush()
    deadline = time.monotonic() + PATIENCE
    while not _temporaries(tmp_path):
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.01)
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(stream[-7:])
    assert proc.returncode == 0, err
    assert (tmp_path / "out.y4m").read_bytes().count(b"FRAME\n") == 3


def test_a_signal_during_the_renames_waits_for_them(tmp_path, monkeypatch):
    """All outputs or none: a signal that arrives while they are renamed into place is raised
    once the last is there."""
    real_replace, renamed = os.replace, []

    def replace(source, target):
        if not renamed:
            signal.raise_signal(signal.SIGTERM)
        real_replace(source, target)
        renamed.append(target)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(Interrupted) as stopped, stop_signals_raise(), OutputFiles() as outputs:
        outputs.open(tmp_path / "a.bin").write(b"a")
        outputs.open(tmp_path / "b.txt", encoding="utf-8").write("b")
    assert stopped.value.signum == signal.SIGTERM
    assert len(renamed) == 2 and (tmp_path / "a.bin").read_bytes() == b"a" and (tmp_path / "b.txt").read_text() == "b"
    assert leftovers(tmp_path, tmp_path / "a.bin", tmp_path / "b.txt") == []


def test_the_commands_run_outside_the_main_thread(tmp_path):
    """Signal handlers can only be set in the main thread; elsewhere the commands run without them."""
    clip, results = tmp_path / "noise.y4m", []
    clip.write_bytes(y4m_bytes(16, 16, 2))
    worker = threading.Thread(target=lambda: results.append(
        encode_main([str(clip), str(tmp_path / "o.fcb"), "--mode", "freeze", "--quiet"])))
    worker.start()
    worker.join(PATIENCE)
    assert results == [0] and (tmp_path / "o.fcb").exists()


# --- a full disk ------------------------------------------------------------------------------

NO_SPACE = os.strerror(errno.ENOSPC)


def _mount_full_tmpfs(folder: Path) -> bool:
    """Mount a small tmpfs on ``folder`` and fill it (root only); False where that is not possible."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)], capture_output=True).returncode:
        return False
    with open(folder / "filler", "wb", buffering=0) as filler:
        with pytest.raises(OSError) as full:
            while True:
                filler.write(bytes(4096))
    assert full.value.errno == errno.ENOSPC
    return True


def _inject_full_disk(monkeypatch, folder: Path) -> None:
    """Make every temporary file that codec.files.atomic opens in ``folder`` fail as a full disk does."""
    real_fdopen, where = os.fdopen, os.path.realpath(folder)

    class Full(io.RawIOBase):
        def __init__(self, fd):
            super().__init__()
            self._file = real_fdopen(fd, "wb", buffering=0)

        def writable(self):
            return True

        def write(self, data):
            raise OSError(errno.ENOSPC, NO_SPACE)

        def close(self):
            self._file.close()
            super().close()

    def fdopen(fd, *args, **kwargs):
        if os.path.dirname(os.readlink(f"/proc/self/fd/{fd}")) == where:
            return Full(fd)
        return real_fdopen(fd, *args, **kwargs)

    monkeypatch.setattr(os, "fdopen", fdopen)


@pytest.fixture
def full_folder(tmp_path, monkeypatch):
    """A folder on a full disk: a filled tmpfs where mount works, else an injected ENOSPC."""
    folder = tmp_path / "full"
    folder.mkdir()
    if _mount_full_tmpfs(folder):
        yield folder
        subprocess.run(["umount", str(folder)], check=True)
    else:
        _inject_full_disk(monkeypatch, folder)
        yield folder


def check_no_space(capsys, status: int, name: str, full: Path) -> None:
    assert status == 2
    check_one_line(capsys.readouterr().err, name, f"cannot write: {NO_SPACE}")
    assert leftovers(full, full / "filler") == []


def test_a_full_disk_fails_an_encode_cleanly(capsys, small_clip, full_folder):
    before = small_clip.read_bytes()
    out = full_folder / "out.fcb"
    status = encode_main([str(small_clip), str(out), "--mode", "freeze", "--quiet"])
    check_no_space(capsys, status, "out.fcb", full_folder)
    assert small_clip.read_bytes() == before


@pytest.mark.parametrize("on_full_disk", ["out.fcb", "out.jsonl", "out.ov.y4m"])
def test_a_full_disk_under_one_output_leaves_none_of_them(tmp_path, capsys, full_folder, on_full_disk):
    clip = face_clip(tmp_path / "face.y4m", 2)
    paths = {name: (full_folder if name == on_full_disk else tmp_path) / name
             for name in ("out.fcb", "out.jsonl", "out.ov.y4m")}
    status = encode_main([str(clip), str(paths["out.fcb"]), "--trace", str(paths["out.jsonl"]),
                          "--overlay", str(paths["out.ov.y4m"]), "--quiet"])
    check_no_space(capsys, status, on_full_disk, full_folder)
    assert leftovers(tmp_path, clip, full_folder) == []


def test_a_full_disk_fails_a_decode_and_a_plot_cleanly(tmp_path, capsys, small_clip, full_folder):
    stream = freeze_stream(small_clip, tmp_path / "s.fcb")
    status = decode_main([str(stream), "-o", str(full_folder / "out.y4m"), "--quiet"])
    check_no_space(capsys, status, "out.y4m", full_folder)
    status = report_main([str(small_clip), str(stream), "--plot", str(full_folder / "p.png")])
    check_no_space(capsys, status, "p.png", full_folder)
    assert capsys.readouterr().out == ""  # no report printed for a command that failed


# --- a full device, closed descriptors, a closed pipe -----------------------------------------

NEEDS_DEV_FULL = pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
CLOSED = "cannot write: standard output is closed"


@pytest.mark.parametrize("command, message", [
    pytest.param("fc-decode s.fcb -o FULL", f"full: cannot write: {NO_SPACE}", marks=NEEDS_DEV_FULL),
    pytest.param("fc-decode s.fcb -o - > FULL", f"<stdout>: cannot write: {NO_SPACE}", marks=NEEDS_DEV_FULL),
    pytest.param("fc-inspect s.fcb > FULL", f"<stdout>: cannot write: {NO_SPACE}", marks=NEEDS_DEV_FULL),
    ("fc-encode - out.y4m --mode freeze <&-", "<stdin>: cannot read: standard input is closed"),
    ("fc-decode s.fcb -o - >&-", f"<stdout>: {CLOSED}"),
    ("fc-inspect s.fcb >&-", f"<stdout>: {CLOSED}"),
])
def test_a_full_or_closed_standard_stream_is_one_line(tmp_path, small_clip, command, message):
    freeze_stream(small_clip, tmp_path / "s.fcb")
    if "FULL" in command:
        full = device_copy(tmp_path, "full")
        command = command.replace("FULL", full)
    run = subprocess.run(f"exec {BIN}/{command}", shell=True, cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 2
    check_one_line(run.stderr, message)
    assert leftovers(tmp_path, small_clip, tmp_path / "s.fcb", tmp_path / "full") == []


def test_a_closed_stderr_keeps_warnings_out_of_the_output(tmp_path, small_clip):
    stream = freeze_stream(small_clip, tmp_path / "s.fcb")
    cut = tmp_path / "cut.fcb"
    cut.write_bytes(stream.read_bytes()[:-7])  # no END packet: a warning
    run = subprocess.run(f"exec {BIN}/fc-decode cut.fcb -o - 2>&-", shell=True, cwd=tmp_path, capture_output=True)
    assert run.returncode == 0
    assert run.stdout.startswith(b"YUV4MPEG2 ") and run.stdout.count(b"FRAME\n") == 5
    assert b"warning" not in run.stdout


@pytest.mark.parametrize("command", ["fc-decode s.fcb -o -", "fc-inspect s.fcb",
                                     "fc-encode face.y4m - --trace t.jsonl --quiet"])
def test_a_closed_pipe_ends_quietly_with_141(tmp_path, small_clip, command):
    freeze_stream(small_clip, tmp_path / "s.fcb")
    face_clip(tmp_path / "face.y4m", 2)
    # The reader is gone before the command starts, as `| head -c 0` would be: closing it after
    # Popen raced the command's first write when this process stalled (a garbage collection).
    read_end, write_end = os.pipe()
    os.close(read_end)
    proc = subprocess.Popen([str(BIN / command.split()[0]), *command.split()[1:]], cwd=tmp_path,
                            stdout=write_end, stderr=subprocess.PIPE)
    os.close(write_end)
    err = proc.stderr.read()
    assert proc.wait(PATIENCE) == 128 + signal.SIGPIPE
    assert err == b""
    assert leftovers(tmp_path, small_clip, tmp_path / "s.fcb", tmp_path / "face.y4m") == []


# --- a seeded mix of output targets and standard streams --------------------------------------

#: Output kinds the fuzz test draws from, and whether each must be refused.
TARGET_KINDS = {
    "new": False, "existing": False, "symlink": False, "dangling symlink": False, "fifo": False,
    "null device": False, "stdout": False, "directory": True, "trailing slash": True, "missing folder": True,
    "the input": True, "closed stdout": True,
}


def _make_target(kind: str, folder: Path, source: Path) -> tuple[str, Path | None]:
    """(output argument, the file whose content must be the result, or None)."""
    out = folder / "out.bin"
    if kind == "existing":
        out.write_bytes(b"old")
    elif kind in ("symlink", "dangling symlink"):
        target = folder / "target.bin"
        if kind == "symlink":
            target.write_bytes(b"old")
        out.symlink_to(target)
        return str(out), target
    elif kind == "fifo":
        os.mkfifo(out)
        return str(out), None
    elif kind == "null device":
        return device_copy(folder, "null"), None
    elif kind in ("stdout", "closed stdout"):
        return "-", None
    elif kind == "directory":
        out.mkdir()
    elif kind == "trailing slash":
        return str(out) + "/", None
    elif kind == "missing folder":
        return str(folder / "no" / "out.bin"), None
    elif kind == "the input":
        return str(source), None
    return str(out), out


class _FifoReader(threading.Thread):
    def __init__(self, path: str):
        super().__init__(daemon=True)
        self.path, self.data = path, b""

    def run(self):
        with open(self.path, "rb") as stream:
            self.data = stream.read()


def test_fuzz_output_targets_and_standard_streams(tmp_path, small_clip, monkeypatch, capsys):
    rng = np.random.default_rng(20240517)
    stream = freeze_stream(small_clip, tmp_path / "s.fcb")
    expected = {"fc-encode": stream.read_bytes()}
    assert decode_main([str(stream), "-o", str(tmp_path / "ref.y4m"), "--quiet"]) == 0
    expected["fc-decode"] = (tmp_path / "ref.y4m").read_bytes()
    kinds = sorted(TARGET_KINDS)
    for case in range(40):
        command = ["fc-encode", "fc-decode"][rng.integers(2)]
        kind = kinds[rng.integers(len(kinds))]
        stdin = "path" if kind == "the input" else ["path", "stdin", "closed stdin"][rng.integers(3)]
        folder = tmp_path / f"case{case}"
        folder.mkdir()
        source = folder / ("in.y4m" if command == "fc-encode" else "in.fcb")
        source.write_bytes(small_clip.read_bytes() if command == "fc-encode" else stream.read_bytes())
        output, result = _make_target(kind, folder, source)
        refused = TARGET_KINDS[kind] or stdin == "closed stdin"
        named = "<stdin>" if stdin == "closed stdin" else "<stdout>" if kind == "closed stdout" else output
        captured = io.TextIOWrapper(io.BytesIO())
        monkeypatch.setattr(sys, "stdout", None if kind == "closed stdout" else captured)
        fake_stdin = None if stdin == "closed stdin" else io.TextIOWrapper(io.BytesIO(source.read_bytes()))
        monkeypatch.setattr(sys, "stdin", fake_stdin)
        reader = _FifoReader(output) if kind == "fifo" and not refused else None
        if reader is not None:
            reader.start()
        args = ([str(source) if stdin == "path" else "-"] + (["-o"] if command == "fc-decode" else [])
                + [output, "--quiet"])
        if command == "fc-encode":
            args += ["--mode", "freeze"]
        status = (encode_main if command == "fc-encode" else decode_main)(args)
        monkeypatch.undo()
        err = capsys.readouterr().err
        label = f"case {case}: {command} {stdin} -> {kind}"
        if refused:
            assert status == 2, label
            check_one_line(err, named)
        else:
            assert status == 0, f"{label}: {err}"
            if reader is not None:
                reader.join(PATIENCE)
            got = (reader.data if reader is not None else result.read_bytes() if result is not None
                   else captured.buffer.getvalue() if kind == "stdout" else None)
            assert got is None or got == expected[command], label
        assert not list(folder.rglob("*.tmp")), label
        assert source.read_bytes() == (small_clip if command == "fc-encode" else stream).read_bytes(), label
        assert kind != "symlink" or (folder / "out.bin").is_symlink(), label
        assert kind != "fifo" or (folder / "out.bin").is_fifo(), label
        assert kind != "null device" or Path(output).is_char_device(), label
