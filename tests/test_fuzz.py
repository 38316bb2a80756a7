"""Fuzzing the .fcb parser and decoder (issue 8): every input ends in a CodecError or in a decode
(concealment with a DecodeWarning) — never another exception, a hang or a memory blow-up.

Hypothesis drives the mutators of tools/fuzz_decoder.py (random bytes, bit flips, truncations,
oversized lengths, absurd header fields, unknown packet types, repeated, missing and shuffled
frame numbers) over small FREEZE and MODEL seed streams.  derandomize=True keeps CI
deterministic; the example counts keep the whole file near a minute on a shared core.  The long
run is ``python tools/fuzz_decoder.py``.  The regression tests at the end pin the bugs the fuzzer
found.
"""

from __future__ import annotations

import importlib.util
import io
import random
import resource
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
from codec.decoder import Decoder
from codec.errors import BitstreamError, CodecError, DecodeWarning
from codec.frame import StreamInfo

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fuzz_decoder", REPO / "tools" / "fuzz_decoder.py")
fuzz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fuzz)

FREEZE16 = fuzz.freeze_stream(16, 16, 3)
FREEZE32 = fuzz.freeze_stream(32, 32, 5)
MODEL32 = fuzz.model_stream(32, 32, 4)
MODEL32_REKEY = fuzz.model_stream(32, 32, 5, rekey_at=3)

FAST = dict(derandomize=True, deadline=None, database=None, suppress_health_check=list(HealthCheck))


def _mutated(seed: bytes, rng_seed: int, rounds: int) -> bytes:
    rng = random.Random(rng_seed)
    data = seed
    for _ in range(rounds):
        data = fuzz.mutate(rng, data)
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


@settings(max_examples=3000, **FAST)
@given(st.sampled_from([FREEZE16, FREEZE32]), st.integers(0, 2**32), st.integers(1, 4))
def test_mutated_freeze_streams(seed, rng_seed, rounds):
    data = _mutated(seed, rng_seed, rounds)
    fuzz.trace_case(data)
    fuzz.decode_case(data)


@settings(max_examples=1200, **FAST)
@given(st.sampled_from([MODEL32, MODEL32_REKEY]), st.integers(0, 2**32), st.integers(1, 4))
def test_mutated_model_streams_parameter_layer(seed, rng_seed, rounds):
    fuzz.trace_case(_mutated(seed, rng_seed, rounds))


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


@settings(max_examples=200, **FAST)
@given(st.lists(st.integers(0, 255), min_size=1, max_size=12), st.integers(1, 300))
def test_repeated_missing_and_shuffled_frame_numbers(lsbs, count):
    """FRAME packets with any low bytes and any END count: frames come out in order, with gaps concealed."""
    packets = fuzz.split_packets(FREEZE16)
    head, frames = packets[:2], [(PacketType.FRAME, bytes([b])) for b in lsbs]
    data = fuzz.join_packets(head + frames + [(PacketType.END, end_payload(count))])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DecodeWarning)
        decoder = Decoder(io.BytesIO(data))
        out = sum(1 for _ in decoder)
    assert out == decoder.frame_count >= count
    assert len(decoder.concealed) == len(set(decoder.concealed))


@settings(max_examples=200, **FAST)
@given(st.integers(0, 65535), st.integers(0, 65535), st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1),
       st.integers(0, 255), st.integers(0, 255))
def test_header_fields_any_value(width, height, fps_num, fps_den, siting, mode):
    """Every HEADER value is accepted only within the spec's ranges, and checked before allocating."""
    payload = bytearray(StreamHeader.for_stream(StreamInfo(16, 16, Fraction(25)), Mode.FREEZE).to_payload())
    payload[2:4], payload[4:6] = width.to_bytes(2, "little"), height.to_bytes(2, "little")
    payload[6:10], payload[10:14] = fps_num.to_bytes(4, "little"), fps_den.to_bytes(4, "little")
    payload[18], payload[19] = siting, mode
    packets = fuzz.split_packets(FREEZE16)
    data = fuzz.join_packets([(PacketType.HEADER, bytes(payload))] + packets[1:])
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
    head = fuzz.split_packets(FREEZE16)[:2]
    return fuzz.join_packets(head) + b"".join(packets)


def test_a_huge_gap_costs_nothing_until_its_frames_are_taken():
    """A KEYFRAME at frame 2^28 - 1, or an END claiming 2^28 - 1 frames, is legal: the concealed
    frames are produced one at a time (once, concealed.extend(range(...)) allocated all of them
    first: a MemoryError)."""
    image = Keyframe.from_payload(fuzz.split_packets(FREEZE16)[1][1], "seed").image
    late_key = build_packet(PacketType.KEYFRAME, Keyframe((1 << 28) - 1, image).to_payload())
    for data in (_freeze_with(build_packet(PacketType.END, end_payload((1 << 28) - 1))),
                 _freeze_with(late_key, build_packet(PacketType.FRAME, b"\xff"), build_packet(PacketType.END, end_payload(1 << 27)))):
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        with pytest.warns(DecodeWarning):
            decoder = Decoder(io.BytesIO(data))
            frames = iter(decoder)
            for _ in range(100):
                next(frames)
        assert decoder.concealed == list(range(100))
        assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 100 * 1024  # KiB: under 100 MB


@pytest.mark.parametrize("varint", [b"\x80\x80\x80\x80\x00", b"\xff\xff\xff\xff\x7f", b"\x80\x80\x80\x80\x80\x01"])
def test_payload_varints_over_4_bytes_are_refused(varint):
    """spec §1: a reader accepts at most 4 varint bytes (values below 2^28) — in payloads too."""
    with pytest.raises(BitstreamError, match="longer than 4 bytes"):
        parse_end(varint, "s")
    image = Keyframe.from_payload(fuzz.split_packets(FREEZE16)[1][1], "seed").image
    with pytest.raises(BitstreamError, match="longer than 4 bytes"):
        Keyframe.from_payload(varint + b"\x01" + bytes([len(image)]) + image + b"\x00", "s")
    with pytest.raises(BitstreamError, match="longer than 4 bytes"):
        Keyframe.from_payload(b"\x00\x01" + varint + image, "s")
    bad_end = _freeze_with(build_packet(PacketType.FRAME, b"\x00"), build_packet(PacketType.END, varint))
    with pytest.raises(BitstreamError):
        stream_trace(io.BytesIO(bad_end))
    assert parse_end(b"\xff\xff\xff\x7f", "s") == (1 << 28) - 1


def test_keyframe_picture_size_is_checked_before_decoding():
    """The picture's size is read from its WebP header and refused before decoding: a 466 kB
    WebP of 16383x16383 grey took about 1 GB (peak RSS, measured) to decode before its size was
    refused.  Here a small WebP with its VP8 frame size patched stands for it."""
    image = bytearray(Keyframe.from_payload(fuzz.split_packets(FREEZE16)[1][1], "seed").image)
    assert image[12:16] == b"VP8 " and image[23:26] == b"\x9d\x01\x2a"
    image[26:30] = (0x3FFF).to_bytes(2, "little") * 2
    packets = fuzz.split_packets(FREEZE16)
    packets[1] = (PacketType.KEYFRAME, Keyframe(0, bytes(image)).to_payload())
    with pytest.raises(BitstreamError, match="16383x16383"):
        list(Decoder(io.BytesIO(fuzz.join_packets(packets))))


def test_a_keyframe_picture_that_is_not_webp_is_refused():
    ok, png = cv2.imencode(".png", np.zeros((24, 16), np.uint8))
    packets = fuzz.split_packets(FREEZE16)
    packets[1] = (PacketType.KEYFRAME, Keyframe(0, png.tobytes()).to_payload())
    with pytest.raises(BitstreamError, match="not a WebP"):
        list(Decoder(io.BytesIO(fuzz.join_packets(packets))))


def test_a_damaged_header_typed_packet_mid_stream_is_discarded():
    """A damaged packet typed HEADER after the stream header made the whole decode fail ("the
    HEADER packet at offset N is damaged"), losing every frame — one bit flip in a FRAME head
    does it.  The stream header was already read undamaged, so it is discarded like any damaged
    packet (spec §6 step 6), as the parameter trace does.  (Found by tools/loss_sim.py --damage
    corrupt.)"""
    packets = fuzz.split_packets(FREEZE32)
    frames = [i for i, (t, _) in enumerate(packets) if t == PacketType.FRAME]
    head = fuzz.join_packets(packets[: frames[2]])
    bad = fuzz.raw_packet(PacketType.HEADER, bytes([len(packets[0][1])]), packets[0][1], good_crc=False)
    data = head + bad + fuzz.join_packets(packets[frames[2]:])[len(SIGNATURE):]
    with pytest.warns(DecodeWarning, match="damaged HEADER packet"):
        decoder = Decoder(io.BytesIO(data))
        assert len(list(decoder)) == 5 and not decoder.concealed
    assert len(head) in stream_trace(io.BytesIO(data))["damaged"]
    # The bit flip itself: FRAME head -> type 0x01; the framing after it is lost, the frames before it kept.
    flipped = bytearray(fuzz.join_packets(packets))
    flipped[len(head)] = PacketType.HEADER
    with pytest.warns(DecodeWarning):
        assert len(list(Decoder(io.BytesIO(bytes(flipped))))) >= 2
