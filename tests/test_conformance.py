"""The conformance suite: traces of every case, and the runner's verdicts."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import REPO

from codec.bitstream.param_trace import stream_trace

CASES = sorted(p for p in (REPO / "conformance" / "cases").iterdir() if p.is_dir())
RUN = [sys.executable, str(REPO / "conformance" / "run")]


def test_there_are_cases():
    assert len(CASES) >= 14


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.name)
def test_reference_trace_matches_expected(case):
    assert stream_trace(case / "stream.fcb") == json.loads((case / "trace.json").read_text())


def test_runner_passes_the_reference_decoder():
    run = subprocess.run(RUN + ["--case", "model_qcif", "--case", "model_damaged", "--case", "smallest"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.splitlines()[-1] == "3 passed, 0 failed"


def test_runner_fails_a_wrong_decoder(tmp_path):
    # A "decoder" that writes the keyframe for every frame: right count, wrong pictures.
    fake = tmp_path / "freeze_decoder.py"
    fake.write_text(
        "import sys, warnings\n"
        "from codec.decoder import Decoder\nfrom codec.files.y4m import Y4MWriter\n"
        "warnings.simplefilter('ignore')\n"
        "d = Decoder(sys.argv[1]); frames = list(d)\n"
        "with open(sys.argv[2], 'wb') as f:\n"
        "    w = Y4MWriter(f, d.info)\n"
        "    [w.write(frames[0]) for _ in frames]\n"
    )
    run = subprocess.run(RUN + [f"{sys.executable} {fake} {{stream}} {{output}}",
                                "--case", "model_qcif", "--case", "freeze_qcif"],
                         capture_output=True, text=True)
    assert run.returncode == 1
    assert "FAIL  model_qcif" in run.stdout and "PASS  freeze_qcif" in run.stdout
    assert "RMSE" in run.stdout


def test_runner_fails_a_wrong_parser(tmp_path):
    fake = tmp_path / "parser.py"
    fake.write_text("import json, sys\nfrom codec.bitstream.param_trace import stream_trace\n"
                    "t = stream_trace(sys.argv[1]); t['frames'] = t['frames'][:-1]; print(json.dumps(t))\n")
    run = subprocess.run(RUN + ["--parser", f"{sys.executable} {fake} {{stream}}", "--case", "smallest"],
                         capture_output=True, text=True)
    assert run.returncode == 1 and "trace differs" in run.stdout


CLEANROOM = REPO / "tools" / "cleanroom_parse.py"


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.name)
def test_cleanroom_parser_agrees_on_every_case(case):
    """The parser written from spec/bitstream.md alone prints the expected trace: the spec is complete."""
    run = subprocess.run([sys.executable, str(CLEANROOM), str(case / "stream.fcb")], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout) == json.loads((case / "trace.json").read_text())


def test_cleanroom_parser_imports_nothing_from_the_codec():
    for path in (CLEANROOM, CLEANROOM.with_name("cleanroom_codes.py")):  # the parser and its codes
        source = path.read_text()
        assert "import codec" not in source and "from codec" not in source
        assert "construct" not in source.split('"""', 2)[-1]  # plain byte and bit reading


def test_cleanroom_parser_refuses_non_streams(tmp_path):
    bad = tmp_path / "x.fcb"
    bad.write_bytes(b"RIFF not a stream")
    run = subprocess.run([sys.executable, str(CLEANROOM), str(bad)], capture_output=True, text=True)
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_cleanroom_parser_agrees_on_randomly_damaged_streams():
    """Bit flips, deletions and insertions: both parsers give the same trace, or both refuse."""
    import importlib.util
    import io
    import random

    from codec.errors import CodecError

    spec = importlib.util.spec_from_file_location("cleanroom_parse", CLEANROOM)
    cleanroom = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cleanroom)
    seeds = [(c / "stream.fcb").read_bytes() for c in CASES if c.name not in ("largest", "long")]
    rng = random.Random(11)
    for _ in range(300):
        data = bytearray(rng.choice(seeds))
        where = rng.randrange(45, len(data))
        kind = rng.random()
        if kind < 0.5:
            data[where] ^= 1 << rng.randrange(8)
        elif kind < 0.75:
            del data[where : where + rng.randint(1, 6)]
        else:
            data[where:where] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 5)))
        try:
            ours = stream_trace(io.BytesIO(bytes(data)))
        except CodecError:
            ours = "refused"
        try:
            theirs = cleanroom.parse_stream(bytes(data))
        except cleanroom.Reject:
            theirs = "refused"
        assert json.loads(json.dumps(ours)) == json.loads(json.dumps(theirs))


def test_the_duplicates_case_carries_retransmitted_packets():
    """model_duplicates sends FRAME packets 4, 9 and 19 again in place: six packets that the old
    frame-number rule read as frames 256 on (the decode then had 6 x 256 more frames)."""
    import io

    from codec.report.packet_listing import inspect_packets

    data = (REPO / "conformance" / "cases" / "model_duplicates" / "stream.fcb").read_bytes()
    rows = [r for r in inspect_packets(io.BytesIO(data)) if r["type"] == "frame"]
    assert [r["frame"] for r in rows if r.get("duplicate")] == [4, 4, 4, 9, 19, 19]
    assert [r["frame"] for r in rows if not r.get("duplicate")] == list(range(20))
    assert json.loads((REPO / "conformance" / "cases" / "model_duplicates" / "test.json").read_text())["frames"] == 20
