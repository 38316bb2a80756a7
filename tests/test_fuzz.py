"""Fuzzing the .fcb parser and decoder: every input ends in a CodecError or in a decode
(concealment with a DecodeWarning) — never another exception, a hang or a memory blow-up.

Hypothesis drives the mutators of tools/fuzz_streams.py (random bytes, bit flips, truncations,
oversized lengths, absurd header fields, unknown packet types, repeated, missing and shuffled
frame numbers, huge END counts and keyframe numbers) over small FREEZE and MODEL seed streams,
through the checks of tools/fuzz_decoder.py (output within spec §6 step 11's bound, FRAME
packets sent again in place changing nothing).  derandomize=True keeps CI
deterministic; the example counts keep the whole file near a minute on a shared core.  The long
run is ``python tools/fuzz_decoder.py``.  The regression tests at the end pin the bugs the fuzzer
found.
"""

from __future__ import annotations

import io
import json
import random
import resource
import subprocess
import sys
import warnings
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from codec.bitstream.container import build_packet
from codec.bitstream.packets import Keyframe, StreamHeader, end_payload, parse_end
from codec.bitstream.param_trace import stream_trace
from codec.bitstream.syntax import SIGNATURE, Mode, PacketType
from codec.bitstream.walk import REPEAT_WINDOW
from codec.decoder import Decoder
from codec.encoding.pictures import encode_keyframe
from codec.errors import BitstreamError, CodecError, DecodeWarning
from codec.frame import Frame, StreamInfo

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
if str(REPO / "tools") not in sys.path:
    sys.path.insert(0, str(REPO / "tools"))
import fuzz_decoder as fuzz  # noqa: E402  (tools/fuzz_decoder.py: the harness)
import fuzz_streams as streams  # noqa: E402  (tools/fuzz_streams.py: seeds and mutations)

FREEZE16 = streams.freeze_stream(16, 16, 3)
FREEZE32 = streams.freeze_stream(32, 32, 5)
MODEL32 = streams.model_stream(32, 32, 4)
MODEL32_REKEY = streams.model_stream(32, 32, 5, rekey_at=3)

FAST = dict(derandomize=True, deadline=None, database=None, suppress_health_check=list(HealthCheck))


def _mutated(seed: bytes, rng_seed: int, rounds: int) -> bytes:
    rng = random.Random(rng_seed)
    data = seed
    for _ in range(rounds):
        data = streams.mutate(rng, data)
    return data


# --------------------------------------------------------------------------- the seeds are good
@pytest.mark.parametrize("data", [FREEZE16, FREEZE32, MODEL32, MODEL32_REKEY], ids=["f16", "f32", "m32", "m32rekey"])
def test_seed_streams_decode_cleanly(data):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert fuzz.decode_case(data)[0] == "ok"
        assert fuzz.trace_case(data) == "ok"


# --------------------------------------------------------------------------- hypothesis fuzzing
@settings(max_examples=400, **FAST)
@given(st.binary(max_size=200))
def test_random_bytes(data):
    assert fuzz.decode_case(data)[0] in ("ok", "capped", "error")
    assert fuzz.decode_case(SIGNATURE + data)[0] in ("ok", "capped", "error")


@pytest.mark.slow
@settings(max_examples=3000, **FAST)
@given(st.sampled_from([FREEZE16, FREEZE32]), st.integers(0, 2**32), st.integers(1, 4))
def test_mutated_freeze_streams(seed, rng_seed, rounds):
    data = _mutated(seed, rng_seed, rounds)
    fuzz.trace_case(data)
    fuzz.decode_case(data)


@pytest.mark.slow
@settings(max_examples=1200, **FAST)
@given(st.sampled_from([MODEL32, MODEL32_REKEY]), st.integers(0, 2**32), st.integers(1, 4))
def test_mutated_model_streams_parameter_layer(seed, rng_seed, rounds):
    fuzz.trace_case(_mutated(seed, rng_seed, rounds))


@pytest.mark.slow
@settings(max_examples=300, **FAST)
@given(st.sampled_from([MODEL32, MODEL32_REKEY]), st.integers(0, 2**32), st.integers(1, 3))
def test_mutated_model_streams_full_decode(seed, rng_seed, rounds):
    fuzz.decode_case(_mutated(seed, rng_seed, rounds), max_frames=16)


@settings(max_examples=600, **FAST)
@given(st.sampled_from([FREEZE16, MODEL32]), st.data())
def test_truncation_and_bit_flips_everywhere(seed, data):
    """Cut at any byte, or flip any bit: a clean error, or frames with a DecodeWarning."""
    if data.draw(st.booleans()):
        cut = data.draw(st.integers(0, len(seed) - 1))
        mutated = seed[:cut]
    else:
        pos = data.draw(st.integers(0, len(seed) - 1))
        mutated = bytearray(seed)
        mutated[pos] ^= 1 << data.draw(st.integers(0, 7))
        mutated = bytes(mutated)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            frames = list(Decoder(io.BytesIO(mutated)))
            outcome = "ok"
        except CodecError:
            outcome = "error"
    if outcome != "error":
        assert all(f.y.shape == (Decoder(io.BytesIO(seed)).header.height,) * 2 for f in frames)
        # Every byte after the signature is under a CRC, and the cut removes the END packet:
        # whatever still decodes was concealed or cut short, and says so.
        assert any(issubclass(w.category, DecodeWarning) for w in caught)


def expected_frames(lsbs: list[int], count: int) -> tuple[int, int, bool]:
    """(frames output, frames concealed, stopped) for FRAME packets with these low bytes after a
    keyframe for frame 0, then END ``count``: spec §5 (packets for one of the last REPEAT_WINDOW
    frames dropped) and §6 steps 5, 7 and 11 (at most 256 + 16 n frames concealed, n the FRAME
    packets numbered), worked by hand."""
    last, coded, concealed = -1, 0, 0
    for lsb in lsbs:
        passed = last - (last - lsb) % 256  # the last frame numbered with this low byte
        if passed >= 0 and passed > last - REPEAT_WINDOW:  # a retransmission of a frame just passed
            continue
        number = last + 1 + (lsb - last - 1) % 256
        coded += 1
        if concealed + number - last - 1 > 256 + 16 * coded:
            return last + 1, concealed, True
        concealed, last = concealed + number - last - 1, number
    gap = max(0, count - last - 1)
    if concealed + gap > 256 + 16 * coded:
        return last + 1, concealed, True
    return last + 1 + gap, concealed + gap, False


@settings(max_examples=200, **FAST)
@given(st.lists(st.integers(0, 255), min_size=1, max_size=12), st.integers(1, 300))
def test_repeated_missing_and_shuffled_frame_numbers(lsbs, count):
    """FRAME packets with any low bytes and any END count: frames come out in order, a packet
    for one of the frames just numbered is dropped, gaps are concealed up to the bound of spec §6
    step 11, past which decoding stops with a warning."""
    packets = streams.split_packets(FREEZE16)
    head, frames = packets[:2], [(PacketType.FRAME, bytes([b, 1])) for b in lsbs]
    data = streams.join_packets(head + frames + [(PacketType.END, end_payload(count))])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DecodeWarning)
        decoder = Decoder(io.BytesIO(data))
        out = sum(1 for _ in decoder)
    want_out, want_concealed, stopped = expected_frames(lsbs, count)
    assert out == decoder.frame_count == want_out
    assert len(decoder.concealed) == want_concealed == len(set(decoder.concealed))
    assert any("decoding stops" in str(w.message) for w in caught) == stopped


@settings(max_examples=150, **FAST)
@given(st.sampled_from([FREEZE16, FREEZE32, MODEL32]), st.integers(0, 2**32), st.integers(0, 3))
def test_frame_packets_sent_again_change_nothing(seed, rng_seed, rounds):
    """A retransmission (1-300 copies of FRAME packets, in place) of a mutated stream traces, and
    for FREEZE decodes, exactly as the stream without it."""
    rng = random.Random(rng_seed)
    assert fuzz.duplicate_case(rng, _mutated(seed, rng_seed, rounds), decode=seed is not MODEL32) in ("ok", "skipped")


@settings(max_examples=150, **FAST)
@given(st.integers(0, (1 << 28) - 1), st.integers(0, (1 << 28) - 1), st.integers(0, 4), st.booleans())
def test_end_counts_and_keyframe_numbers_keep_the_output_bounded(end_count, key_number, frames_before, rekey):
    """Any END count and any later keyframe number below 2^28: the whole decode stays within what
    spec §6 step 11 lets the stream's bytes claim (decode_case asserts it), and ends."""
    packets = streams.split_packets(FREEZE16)
    middle = [(PacketType.FRAME, bytes([i, 1])) for i in range(frames_before)]
    if rekey:
        image = Keyframe.from_payload(packets[1][1], "s").image
        middle.append((PacketType.KEYFRAME, Keyframe(key_number, image).to_payload()))
        middle.append((PacketType.FRAME, bytes([key_number % 256, 1])))
    data = streams.join_packets(packets[:2] + middle + [(PacketType.END, end_payload(end_count))])
    outcome, frames = fuzz.decode_case(data, max_frames=None)
    assert outcome == "ok" and frames <= fuzz.output_bound(data)


@settings(max_examples=200, **FAST)
@given(st.integers(0, 65535), st.integers(0, 65535), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.integers(0, 255), st.integers(0, 255))
def test_header_fields_any_value(width, height, fps_num, fps_den, siting, mode):
    """Every HEADER value is accepted only within the spec's ranges, and checked before allocating."""
    payload = bytearray(StreamHeader.for_stream(StreamInfo(16, 16, Fraction(25)), Mode.FREEZE).to_payload())
    payload[2:4], payload[4:6] = width.to_bytes(2, "little"), height.to_bytes(2, "little")
    payload[6:10], payload[10:14] = fps_num.to_bytes(4, "little"), fps_den.to_bytes(4, "little")
    payload[18], payload[19] = siting, mode
    packets = streams.split_packets(FREEZE16)
    data = streams.join_packets([(PacketType.HEADER, bytes(payload))] + packets[1:])
    valid = (2 <= width <= 4096 and 2 <= height <= 4096 and width % 2 == 0 and height % 2 == 0
             and fps_num and fps_den and siting <= 3 and mode == 0)
    outcome, _ = fuzz.decode_case(data)
    if not valid:
        assert outcome == "error"
    elif (width, height) != (16, 16):
        assert outcome == "error"  # the keyframe picture does not fit the header
    else:
        assert outcome == "ok"


# --------------------------------------------------------------------------- CLI: exit 2, one line
@settings(max_examples=60, **FAST)
@given(st.integers(0, 2**32))
def test_cli_decode_of_fuzzed_streams_fails_in_one_line(tmp_path_factory, rng_seed):
    from codec.cli import decode_main

    tmp = tmp_path_factory.mktemp("cli")
    data = _mutated(FREEZE16, rng_seed, 2)
    (tmp / "in.fcb").write_bytes(data)
    import contextlib

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        status = decode_main([str(tmp / "in.fcb"), "-o", str(tmp / "out.y4m"), "--quiet"])
    lines = err.getvalue().splitlines()
    if status == 0:
        assert (tmp / "out.y4m").exists()
        assert all(": warning: " in line for line in lines)
    else:
        assert status == 2
        assert len([line for line in lines if ": warning: " not in line]) == 1
        assert not (tmp / "out.y4m").exists()


# --------------------------------------------------------------------------- regressions
def _freeze_with(*packets: bytes) -> bytes:
    head = streams.split_packets(FREEZE16)[:2]
    return streams.join_packets(head) + b"".join(packets)


def test_claims_of_2_28_frames_stop_decoding():
    """A KEYFRAME at frame 2^28 - 1, or an END claiming 2^28 - 1 frames, is legal syntax, but a
    decoder does not conceal what a tiny stream cannot justify (spec §6 step 11): it stops there
    with a warning, in small memory.  (Without the bound the decoder concealed them all, one at a time,
    keeping every number: 40 MB per million frames, and 100 GB of output for a 16x16 stream.)"""
    image = Keyframe.from_payload(streams.split_packets(FREEZE16)[1][1], "seed").image
    late_key = build_packet(PacketType.KEYFRAME, Keyframe((1 << 28) - 1, image).to_payload())
    one_frame = build_packet(PacketType.FRAME, b"\x00\x01")
    for data, delivered in ((_freeze_with(one_frame, build_packet(PacketType.END, end_payload((1 << 28) - 1))), 1),
                            (_freeze_with(one_frame, late_key, build_packet(PacketType.FRAME, b"\xff\x01")), 1)):
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        with pytest.warns(DecodeWarning, match=r"claims frames 1-268435\d+ missing, but 1 FRAME packet let a stream "
                                               r"conceal at most 272 frames .*decoding stops after frame 0"):
            decoder = Decoder(io.BytesIO(data))
            assert sum(1 for _ in decoder) == delivered == decoder.frame_count
        assert not decoder.concealed
        assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 100 * 1024  # KiB: under 100 MB


def test_a_gap_within_the_bound_is_concealed_lazily():
    """A keyframe 255 frames on, after one frame: within 256 + 16 x 1, so concealed — one frame at
    a time as they are taken, and recorded as one range."""
    image = Keyframe.from_payload(streams.split_packets(FREEZE16)[1][1], "seed").image
    data = _freeze_with(build_packet(PacketType.FRAME, b"\x00\x01"),
                        build_packet(PacketType.KEYFRAME, Keyframe(256, image).to_payload()),
                        build_packet(PacketType.FRAME, b"\x00\x01"), build_packet(PacketType.END, end_payload(257)))
    with pytest.warns(DecodeWarning, match="frames 1-255 missing before a keyframe"):
        decoder = Decoder(io.BytesIO(data))
        frames = iter(decoder)
        for _ in range(100):
            next(frames)
        assert list(decoder.concealed) == list(range(1, 100)) and decoder.concealed.spans == [range(1, 100)]
        assert sum(1 for _ in frames) == 157 and decoder.frame_count == 257 and len(decoder.concealed) == 255


@pytest.mark.parametrize("varint", [b"\x80\x80\x80\x80\x00", b"\xff\xff\xff\xff\x7f", b"\x80\x80\x80\x80\x80\x01"])
def test_payload_varints_over_4_bytes_are_refused(varint):
    """spec §1: a reader accepts at most 4 varint bytes (values below 2^28) — in payloads too."""
    with pytest.raises(BitstreamError, match="longer than 4 bytes"):
        parse_end(varint, "s")
    image = Keyframe.from_payload(streams.split_packets(FREEZE16)[1][1], "seed").image
    with pytest.raises(BitstreamError, match="longer than 4 bytes"):
        Keyframe.from_payload(varint + b"\x01" + bytes([len(image)]) + image + b"\x00", "s")
    with pytest.raises(BitstreamError, match="longer than 4 bytes"):
        Keyframe.from_payload(b"\x00\x01" + varint + image, "s")
    bad_end = _freeze_with(build_packet(PacketType.FRAME, b"\x00\x01"), build_packet(PacketType.END, varint))
    with pytest.raises(BitstreamError):
        stream_trace(io.BytesIO(bad_end))
    assert parse_end(b"\xff\xff\xff\x7f", "s") == (1 << 28) - 1


@pytest.mark.parametrize("side, message", [
    # A picture larger than the stream's frame is refused by the AV1 decoder's frame-size limit
    # before it is allocated (a small packet must not make the decoder decode a huge frame).
    ((64, 64), "not one decodable AV1 frame"),
    ((8, 16), "is 16x8 yuv420p, expected 16x16"),
])
def test_a_keyframe_picture_of_another_size_is_refused(side, message):
    h, w = side
    chroma = np.zeros((h // 2, w // 2), np.uint8)
    other = encode_keyframe(Frame(np.zeros((h, w), np.uint8), chroma, chroma.copy()))
    packets = streams.split_packets(FREEZE16)
    packets[1] = (PacketType.KEYFRAME, Keyframe(0, other).to_payload())
    with pytest.raises(BitstreamError, match=message):
        list(Decoder(io.BytesIO(streams.join_packets(packets))))


def test_a_keyframe_picture_that_is_not_av1_is_refused():
    ok, png = cv2.imencode(".png", np.zeros((24, 16), np.uint8))
    packets = streams.split_packets(FREEZE16)
    packets[1] = (PacketType.KEYFRAME, Keyframe(0, png.tobytes()).to_payload())
    with pytest.raises(BitstreamError, match="not one decodable AV1 frame"):
        list(Decoder(io.BytesIO(streams.join_packets(packets))))


def test_a_damaged_header_typed_packet_mid_stream_is_discarded():
    """A damaged packet typed HEADER after the stream header made the whole decode fail ("the
    HEADER packet at offset N is damaged"), losing every frame — one bit flip in a FRAME head
    does it.  The stream header was already read undamaged, so it is discarded like any damaged
    packet (spec §6 step 6), as the parameter trace does.  (Found by tools/loss_sim.py --damage
    corrupt.)"""
    packets = streams.split_packets(FREEZE32)
    frames = [i for i, (t, _) in enumerate(packets) if t == PacketType.FRAME]
    head = streams.join_packets(packets[: frames[2]])
    bad = streams.raw_packet(PacketType.HEADER, bytes([len(packets[0][1])]), packets[0][1], good_crc=False)
    data = head + bad + streams.join_packets(packets[frames[2]:])[len(SIGNATURE):]
    with pytest.warns(DecodeWarning, match="damaged HEADER packet"):
        decoder = Decoder(io.BytesIO(data))
        assert len(list(decoder)) == 5 and not decoder.concealed
    assert len(head) in stream_trace(io.BytesIO(data))["damaged"]
    # The bit flip itself: FRAME head -> type 0x01; the framing after it is lost, the frames before it kept.
    flipped = bytearray(streams.join_packets(packets))
    flipped[len(head)] = PacketType.HEADER
    with pytest.warns(DecodeWarning):
        assert len(list(Decoder(io.BytesIO(bytes(flipped))))) >= 2


def _limits():
    """For a child process: 1 GiB of address space and 1 MiB per written file."""
    resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))
    resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))


def test_fc_decode_of_a_tiny_stream_claiming_2_28_frames_stops_in_small_memory(tmp_path):
    """The 16x16 stream of one frame whose END declares 2^28 - 1 frames (about 130 bytes): fc-decode,
    under 1 GiB of address space and 1 MiB per file, writes the one frame, warns in one line naming
    the file, and exits 0 at once.  (It wrote until 100 GB or a MemoryError.)"""
    stream = tmp_path / "claims.fcb"
    stream.write_bytes(_freeze_with(build_packet(PacketType.FRAME, b"\x00\x01"),
                                    build_packet(PacketType.END, end_payload((1 << 28) - 1))))
    assert len(stream.read_bytes()) < 200
    out = tmp_path / "out.y4m"
    run = subprocess.run([str(BIN / "fc-decode"), str(stream), "-o", str(out), "--quiet"], preexec_fn=_limits,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "claims.fcb" in lines[0] and "decoding stops after frame 0" in lines[0]
    assert out.read_bytes().count(b"FRAME\n") == 1


def test_a_packet_repeated_300_times_is_one_frame(tmp_path):
    """One FRAME packet of a 100-frame stream sent 300 more times in a row (a retransmitting link):
    the copies are dropped, 100 frames come out, none concealed.  (They became 76,900 frames.)"""
    from codec.cli import inspect_main

    packets = streams.split_packets(streams.freeze_stream(16, 16, 100))
    frames = [i for i, (t, _) in enumerate(packets) if t == PacketType.FRAME]
    repeated = packets[: frames[10] + 1] + [packets[frames[10]]] * 300 + packets[frames[10] + 1 :]
    data = streams.join_packets(repeated)
    first_copy = len(streams.join_packets(packets[: frames[10] + 1]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        decoder = Decoder(io.BytesIO(data))
        assert sum(1 for _ in decoder) == 100 and not decoder.concealed
    assert [str(w.message) for w in caught] == [
        f"<stream>: FRAME packet at offset {first_copy} repeats frame 10: dropped, as are any more copies"]
    trace = stream_trace(io.BytesIO(data))
    assert [f["frame"] for f in trace["frames"]] == list(range(100)) and trace["frame_count"] == 100
    stream = tmp_path / "repeated.fcb"
    stream.write_bytes(data)
    import contextlib

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert inspect_main([str(stream)]) == 0
    rows = [row for row in map(json.loads, out.getvalue().splitlines()) if row["type"] == "frame"]
    assert sum(r.get("duplicate", False) for r in rows) == 300
    assert {r["frame"] for r in rows if r.get("duplicate")} == {10}
    assert [r["frame"] for r in rows if not r.get("duplicate")] == list(range(100))
