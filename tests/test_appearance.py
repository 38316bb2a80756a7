"""The appearance channel (spec §4.4): base pictures under the face model, and ``--rate``."""

from __future__ import annotations

import io
import json
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import clip_path, shared_file, shared_variant

from codec.bench.face_box import face_box_from_landmarks
from codec.bitstream.container import build_packet, read_packets, read_signature
from codec.bitstream.packets import BasePicture, Keyframe
from codec.bitstream.picture import PictureDecoder, bare_frame, base_obus, upsample2
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import BARE_FRAME, RECOVERY_POINT, SEQUENCE_MODULUS, SIGNATURE, ImageCodec, PacketType
from codec.bitstream.walk import BasePacket, FramePacket, KeyframePacket, walk_packets
from codec.decoder import Decoder
from codec.encoder import encode
from codec.encoding.appearance import (
    CRF_STEPS_PER_DOUBLING,
    KEYFRAME_LOAN_S,
    LOAN_REPAID_SHARE,
    MAX_KEYFRAME_LOAN_S,
    MIN_PICTURE_BITS,
    REFERENCE_CRF,
    REFERENCE_PICTURE_BITS,
    AppearanceLayer,
    crf_for_bits,
    plan_rate,
)
from codec.errors import DecodeWarning
from codec.files.y4m import Y4MReader
from codec.frame import Frame, StreamInfo
from codec.metrics import psnr
from codec.report.report import measure


def frames_of(name: str, n: int):
    reader = Y4MReader(clip_path(name))
    return reader.info, [f for _, f in zip(range(n), reader)]


def line_bytes(layer: AppearanceLayer, number: int) -> float:
    """The layer's budget line at the end of frame ``number``, in bytes: a stream exactly on it."""
    return layer.target * (number + 1) / layer.fps / 8


def test_upsampling_is_the_9_3_3_1_filter_of_section_4_1_1():
    """Every output sample is (9 a + 3 b + 3 c + d + 8) >> 4 of its four nearest half-size
    samples, the nearest weighing 9, edges repeated (spec §4.1.1), written out here directly."""
    rng = np.random.default_rng(3)
    y = rng.integers(0, 256, (6, 8), dtype=np.uint8)
    u = rng.integers(0, 256, (3, 4), dtype=np.uint8)
    up = upsample2(Frame(y, u, u.copy()))
    assert up.y.shape == (12, 16) and up.u.shape == (6, 8)
    p = y.astype(int)
    for oy in range(12):
        for ox in range(16):
            j, i = oy // 2, ox // 2
            jn = min(max(j + (1 if oy % 2 else -1), 0), 5)
            i_n = min(max(i + (1 if ox % 2 else -1), 0), 7)
            want = (9 * p[j, i] + 3 * p[j, i_n] + 3 * p[jn, i] + p[jn, i_n] + 8) >> 4
            assert up.y[oy, ox] == want


def test_plan_gives_each_picture_its_bits_and_half_size_at_low_rates():
    lowest, low, high = (plan_rate(r, 176, 144, 30) for r in (1500, 3000, 12000))
    assert lowest.half and low.half and not high.half
    assert high.interval < low.interval < lowest.interval
    for plan in (lowest, low, high):  # pictures as often as MIN_PICTURE_BITS allows
        per_picture = plan.base_rate / (30 / plan.interval)
        assert per_picture >= MIN_PICTURE_BITS
    assert plan_rate(100000, 176, 144, 30).interval == 2  # at most 15 pictures a second
    assert plan_rate(1500, 100, 100, 30).half  # 50x50 codes at constant quality as well
    assert not plan_rate(1500, 178, 144, 30).half  # 178 is not a multiple of 4


def test_a_crf_halves_the_bits_every_steps_per_doubling():
    assert crf_for_bits(REFERENCE_PICTURE_BITS) == REFERENCE_CRF
    assert crf_for_bits(2 * REFERENCE_PICTURE_BITS) == REFERENCE_CRF - CRF_STEPS_PER_DOUBLING
    assert crf_for_bits(REFERENCE_PICTURE_BITS / 2) == 63  # coarser than the coarsest: the coarsest
    assert crf_for_bits(10, crf=40, bits_at_crf=5) == 40 - CRF_STEPS_PER_DOUBLING  # from a measured cost
    assert crf_for_bits(1e9) == 0


def test_constant_quality_spends_on_the_moving_head_what_the_still_one_leaves(tmp_path):
    """suzie at 8 kbit/s, still for a second and then turning her head: the base pictures cost
    more than twice as much while she moves, and every picture comes within a frame of when it is
    due, where the constant-bit-rate layer gave every picture the same share and the budget line
    then held back those of frames 45 and 48 (docs/experiments.md)."""
    info, frames = frames_of("suzie_qcif_120f", 120)
    out = tmp_path / "s.fcb"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        encode(frames, out, info=info, rate=8)
    with FcbReader(out) as reader:
        bases = {e.base.frame_number: len(e.base.image) for e in walk_packets(reader) if isinstance(e, BasePacket)}
    still = [size for number, size in bases.items() if number < 36]
    moving = [size for number, size in bases.items() if 42 <= number < 76]
    assert np.mean(moving) > 2 * np.mean(still), (still, moving)
    assert np.diff(sorted(bases)).max() <= plan_rate(8000, 176, 144, float(info.fps)).interval + 1


def test_a_face_cheaper_than_planned_gets_a_finer_sequence_once_the_budget_pays_its_keyframe():
    """suzie at 32 kbit/s: the planned CRF's pictures cost less than the plan gives them, so
    once they have measured it the layer asks for a keyframe, never while the stream is on its
    budget line, and not again straight after asking; the new sequence is finer."""
    info, frames = frames_of("suzie_qcif_120f", 120)
    fps = float(info.fps)
    layer = AppearanceLayer(176, 144, fps, 32000)
    try:
        first = layer.crf
        spent = len(layer.key(0, frames[0])[0])
        asked = None
        for number in range(1, 120):
            assert not layer.wants_key(number, int(32000 * (number + 1) / fps / 8))  # on the line: no room
            if layer.wants_key(number, spent):
                asked = number
                break
            if layer.due(number, spent):
                base, _ = layer.picture(number, frames[number])
                layer.sent(base)
                spent += len(base.image) + 6
        assert asked is not None and asked >= 0.5 * fps
        assert not layer.wants_key(asked + 1, spent)  # asked once; again only after more pictures
        layer.key(asked, frames[asked])
        assert layer.crf <= first - 5
    finally:
        layer.close()

@pytest.mark.parametrize("clip, half_after", [("suzie_qcif_120f", False), ("foreman_qcif_100f", True)])
def test_a_half_size_plans_next_sequence_is_full_size_where_the_face_costs_less_than_a_typical_one(clip, half_after):
    """At 4 kbit/s the plan codes half-size pictures.  suzie's still start costs so little that
    full-size pictures would fit at REFERENCE_CRF or finer, so her next sequence is full size,
    with the stream's recovery points still; foreman, who moves, stays at half size.  The
    keyframe decodes at its new size as the decoder reads it (its image_codec)."""
    from codec.encoding.config import RECOVERY_PERIOD_S, EncoderConfig

    info, frames = frames_of(clip, 60)
    layer = AppearanceLayer(176, 144, float(info.fps), 4000, recovery_s=EncoderConfig().recovery_seconds(True))
    try:
        assert layer.plan.half and layer.image_codec == ImageCodec.AV1_HALF
        assert layer.recovery_s == RECOVERY_PERIOD_S
        layer.key(0, frames[0])
        for number in range(1, 40):
            if layer.due(number, 0):
                layer.sent(layer.picture(number, frames[number])[0])
        assert (layer.measured_crf(half=False) > REFERENCE_CRF) == half_after
        data, shown = layer.key(40, frames[40])
        assert layer.half == half_after
        assert layer.image_codec == (ImageCodec.AV1_HALF if half_after else ImageCodec.AV1)
        sequence = [layer.picture(number, frames[number])[0].sequence for number in range(41, 60, 2)]
        assert any(flags & RECOVERY_POINT for flags in sequence)  # recovery points at either size
        decoded = PictureDecoder(176, 144, image_codec=layer.image_codec).decode(data)
        assert np.array_equal(decoded.y, shown.y) and decoded.y.shape == (144, 176)
        assert psnr(shown.y, frames[40].y) > 25
    finally:
        layer.close()


def test_a_keyframe_the_stream_has_saved_for_may_cost_more_than_the_loan():
    """A keyframe over the base layer's bits of KEYFRAME_LOAN_S is coded again coarser when the
    stream is on its budget line, since the loan would hold pictures back; but where the stream
    is under its line by that keyframe and a picture, it is paid from what was saved and is
    kept at its CRF (a still face's stream would otherwise never get its finer sequence)."""
    info, frames = frames_of("suzie_qcif_120f", 120)
    fps = float(info.fps)
    loan_bits = KEYFRAME_LOAN_S * plan_rate(4000, 176, 144, fps).base_rate
    sizes = {}
    for saved in (False, True):
        layer = AppearanceLayer(176, 144, fps, 4000)
        try:
            layer.crf = fine = 32  # a keyframe of 11.5 kbit here: over the loan, under the savings
            number = 119
            data, _ = layer.key(number, frames[number], spent_bytes=0 if saved else int(line_bytes(layer, number)))
            sizes[saved] = 8 * len(data), layer.crf
        finally:
            layer.close()
    key_bits, crf = sizes[True]
    assert crf == fine and loan_bits < key_bits < 4000 * 120 / fps - layer.plan.picture_bits(fps)
    coarser_bits, coarser_crf = sizes[False]
    assert coarser_crf > fine and coarser_bits < key_bits



def test_a_stream_with_a_finer_keyframe_and_recovery_points_is_the_same_every_run(tmp_path):
    """suzie at 32 kbit/s with a recovery point every 0.25 s: the finer sequence's keyframe comes
    at the same frame every run (the pictures counted are those written, not those still coded
    in the background), and its recovery points code it again to the same bytes."""
    info, frames = frames_of("suzie_qcif_120f", 120)
    streams = []
    for run in range(2):
        out = tmp_path / f"{run}.fcb"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            summary = encode(frames, out, info=info, rate=32, recovery_period=0.25)
        streams.append(out.read_bytes())
        assert summary.keyframes == 2
    assert streams[0] == streams[1]
    assert len(recovery_points_of(tmp_path / "0.fcb")) >= 4
    assert len(list(Decoder(tmp_path / "0.fcb"))) == 120


@pytest.fixture(scope="module")
def suzie_appearance(tmp_path_factory):
    """suzie's first 60 frames in appearance mode at 8 kbit/s (full-size base pictures), with a
    recovery point every 0.5 s."""
    info, frames = frames_of("suzie_qcif_120f", 60)
    out = tmp_path_factory.mktemp("appearance") / "suzie.fcb"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = encode(frames, out, info=info, rate=8, recovery_period=0.5)
    return frames, out, summary


def test_every_keyframes_bits_are_lent_over_the_loan_time():
    """The budget line lends a keyframe's bits over KEYFRAME_LOAN_S, a later keyframe's as the
    first's: right after one the stream may be past ``target x time`` by the keyframe, and base
    pictures still come; KEYFRAME_LOAN_S later it must be back on the line."""
    info, frames = frames_of("suzie_qcif_120f", 120)
    fps = float(info.fps)
    layer = AppearanceLayer(176, 144, fps, 4000, plan_rate(4000, 176, 144, fps))
    try:
        for number in (0, 90):
            key = 8 * len(layer.key(number, frames[number])[0])
            assert key > 1000
            later = number + layer.plan.interval
            assert layer.due(later, int(line_bytes(layer, later) + 0.8 * key / 8))
            past_loan = number + round(KEYFRAME_LOAN_S * fps)
            assert not layer.due(past_loan, int(line_bytes(layer, past_loan) + 0.2 * key / 8))
    finally:
        layer.close()


def test_a_refit_keyframe_waits_until_the_last_keyframes_loan_is_repaid():
    """Right after a keyframe the stream is over its line by that keyframe: another one then
    would hold back the base pictures until both are repaid, so a re-fit may not come; once the
    loan is repaid it may, and before that only where the stream has room for one more."""
    info, frames = frames_of("suzie_qcif_120f", 60)
    fps = float(info.fps)
    layer = AppearanceLayer(176, 144, fps, 4000)
    try:
        key = 8 * len(layer.key(0, frames[0])[0])

        soon = layer.plan.interval
        assert not layer.affords_key(soon, int(line_bytes(layer, soon) + key / 8))
        assert layer.affords_key(soon, int(line_bytes(layer, soon) - key / 8))  # room for it under the line
        repaid = round(KEYFRAME_LOAN_S * fps)
        assert layer.affords_key(repaid, int(line_bytes(layer, repaid) + key / 8))
    finally:
        layer.close()


def test_a_refit_asked_about_before_the_first_picture_is_told_the_new_loans_time():
    """A later keyframe with the stream far over its line lends all it is over, repaid over up to
    MAX_KEYFRAME_LOAN_S: a re-fit asked about before any picture after it waits that long too,
    not the 2 s of the keyframe before (whose loan time it was once given)."""
    info, frames = frames_of("suzie_qcif_120f", 31)
    fps = float(info.fps)
    layer = AppearanceLayer(176, 144, fps, 4000)
    try:
        layer.key(0, frames[0])

        over = MAX_KEYFRAME_LOAN_S * LOAN_REPAID_SHARE * layer.plan.base_rate / 8  # bytes
        layer.key(30, frames[30], spent_bytes=int(line_bytes(layer, 30) + over))
        within, past = 30 + round(0.75 * MAX_KEYFRAME_LOAN_S * fps), 30 + round(MAX_KEYFRAME_LOAN_S * fps)
        assert KEYFRAME_LOAN_S * fps < within - 30
        assert not layer.affords_key(within, int(line_bytes(layer, within) + over))
        assert layer.affords_key(past, int(line_bytes(layer, past) + over))
    finally:
        layer.close()


def test_a_person_who_walks_in_bows_and_leaves_is_not_left_on_screen(tmp_path):
    """bowing at half size (QCIF) and 4 kbit/s: the tracker loses the walking man again and
    again, and each re-fit was a keyframe that held back every base picture (8 keyframes, 5.1
    kbit/s, no base picture after frame 51): the man stayed on screen after he left.  A re-fit
    after a re-fit now waits for the last keyframe's loan, the base pictures show the scene
    meanwhile, the stream keeps its rate, and the empty room at the end is shown as it is."""
    frames, _ = shared_variant("bowing_cif_300f", "half")
    h, w = frames[0].y.shape
    info = StreamInfo(w, h, Fraction(30000, 1001))
    out, trace = tmp_path / "bowing.fcb", tmp_path / "bowing.jsonl"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = encode(frames, out, info=info, rate=4, trace=trace)
    kbps = 8 * out.stat().st_size / (len(frames) / float(info.fps)) / 1000
    assert abs(kbps / 4 - 1) <= 0.1, kbps
    assert summary.keyframes <= 5
    rows = [json.loads(line) for line in trace.read_text().splitlines()]
    lost = [(a, b) for a, b in zip(rows, rows[1:]) if b["mode"] == "face" and b["lost"] and not b["keyframe"]]
    assert len(lost) > 30  # the walking man is lost often
    # while lost, the levels are the last frame's: the mesh does not chase what fills the face box
    assert all(b["pose_coded"] == a["pose_coded"] for a, b in lost if a["mode"] == "face")
    decoded = list(Decoder(out))
    empty = [psnr(d.y, f.y) for d, f in zip(decoded[250:], frames[250:])]
    assert min(empty) > 25, min(empty)  # 27.4 dB measured; with the man left on screen 15.4


def test_a_keyframe_that_comes_with_the_stream_on_its_line_lends_all_it_is_over():
    """A re-fit's keyframe while the stream is already past its line: the loan is all the stream
    is over its line after it, not the keyframe's bits alone, so base pictures go on; it is
    repaid linearly from the keyframe at LOAN_REPAID_SHARE of the base layer's rate at most (here
    over longer than KEYFRAME_LOAN_S), and over MAX_KEYFRAME_LOAN_S at most."""
    info, frames = frames_of("suzie_qcif_120f", 120)
    fps = float(info.fps)
    layer = AppearanceLayer(176, 144, fps, 4000, plan_rate(4000, 176, 144, fps))
    try:
        layer.key(0, frames[0])
        key = 8 * len(layer.key(30, frames[30])[0])
        behind = 2 * layer.plan.base_rate  # bits over the line before the keyframe came
        later = 30 + layer.plan.interval

        spent = int(line_bytes(layer, later) + (key + behind) / 8)
        layer.due(later, spent)  # the loan is set here: what the stream is over its line
        loan = 8 * spent - 8 * line_bytes(layer, later)
        repaid_s = loan / (LOAN_REPAID_SHARE * layer.plan.base_rate)
        assert KEYFRAME_LOAN_S < min(repaid_s, MAX_KEYFRAME_LOAN_S)
        loan_s = min(repaid_s, MAX_KEYFRAME_LOAN_S)
        # a second later, nothing more spent: the picture comes, where the keyframe's bits alone,
        # lent over KEYFRAME_LOAN_S, would still hold it back
        second = 30 + round(fps)
        assert layer.due(second, spent)
        assert 8 * spent > 8 * line_bytes(layer, second) + key * (1 - (second - 29) / fps / KEYFRAME_LOAN_S)
        halfway = 29 + round(loan_s * fps / 2)  # repaid linearly from the keyframe
        assert layer.due(halfway, int(line_bytes(layer, halfway) + 0.45 * loan / 8))
        assert not layer.due(halfway, int(line_bytes(layer, halfway) + 0.55 * loan / 8))
        past = 30 + round(MAX_KEYFRAME_LOAN_S * fps)
        assert not layer.due(past, int(line_bytes(layer, past) + 0.05 * key / 8))  # back on the line
    finally:
        layer.close()


def test_the_decoder_shows_each_base_picture_as_it_is_for_its_frame(suzie_appearance):
    """The BASE images, decoded as one AV1 sequence with the keyframe's picture (begun again from
    the keyframe's picture at each recovery point, spec §4.4), are exactly the decoded frames of
    their frame numbers; the frames between them are animated (not copies)."""
    frames, out, summary = suzie_appearance
    assert summary.base_pictures >= 10
    with FcbReader(out) as reader:
        events = list(walk_packets(reader))
    key = next(e.keyframe for e in events if isinstance(e, KeyframePacket))
    sequence = PictureDecoder(176, 144, image_codec=key.image_codec)
    pictures = {0: sequence.decode(key.image, "keyframe")}
    bases = [e.base for e in events if isinstance(e, BasePacket)]
    assert [b.sequence % SEQUENCE_MODULUS for b in bases] == list(range(1, len(bases) + 1))
    assert all(b.sequence & BARE_FRAME for b in bases)  # SVT-AV1's pictures are one frame OBU each
    recovery_points = [b.frame_number for b in bases if b.sequence & RECOVERY_POINT]
    assert len(recovery_points) >= 2  # 60 frames at 30 fps, one every 0.5 s
    for base in bases:
        if base.sequence & RECOVERY_POINT:
            sequence = PictureDecoder(176, 144, image_codec=key.image_codec)
            sequence.decode(key.image, "keyframe")
        pictures[base.frame_number] = sequence.decode(base_obus(base.image, bare=True))
    decoded = list(Decoder(out))
    assert len(decoded) == len(frames)
    for number, picture in pictures.items():
        for a, b in zip(decoded[number].planes, picture.planes):
            np.testing.assert_array_equal(a, b)
    between = [n for n in range(1, len(frames)) if n not in pictures]
    assert any(not np.array_equal(decoded[n].y, decoded[n - 1].y) for n in between if n - 1 in pictures)


def test_a_bare_frame_is_the_one_frame_obus_payload_and_nothing_else_is():
    """§4.4: a BASE image is sent bare only when its OBUs are one frame OBU (header 0x32, no
    extension) whose size runs to the end; restoring the header and size gives the OBU back."""
    payload = bytes(range(200))
    obu = bytes([0x32, 0xC8, 0x01]) + payload  # obu_size 200 as a two-byte leb128
    assert bare_frame(obu) == payload and base_obus(payload, bare=True) == obu
    assert bare_frame(bytes([0x32, 0x03]) + b"abc") == b"abc"
    assert bare_frame(bytes([0x32, 0x04]) + b"abc") is None            # size past the end
    assert bare_frame(bytes([0x32, 0x01]) + b"a" + bytes([0x32, 0x01]) + b"b") is None  # two OBUs
    assert bare_frame(bytes([0x36, 0x00, 0x03]) + b"abc") is None      # an extension header
    assert bare_frame(bytes([0x0A, 0x01, 0x00])) is None                # a sequence header
    assert bare_frame(b"") is None and base_obus(b"xy", bare=False) == b"xy"


def as_version_5(data: bytes) -> bytes:
    """A version-6 stream as 5.0 wrote it: the header says 5.0, and every BASE packet carries its
    image as whole OBUs and counts in bits 0-6 of its sequence, modulo 128 (spec §7)."""
    out, count, stream = SIGNATURE, 0, io.BytesIO(data)
    read_signature(stream, "t")
    for packet in read_packets(stream, "t"):
        payload = packet.payload
        if packet.type == PacketType.HEADER:
            payload = bytes([5, 0]) + payload[2:]
        elif packet.type == PacketType.KEYFRAME:
            count = 0
        elif packet.type == PacketType.BASE:
            base = BasePicture.from_payload(payload, "t")
            count += 1
            payload = BasePicture(base.frame_number, count % 128 | base.sequence & RECOVERY_POINT,
                                  base_obus(base.image, bool(base.sequence & BARE_FRAME))).to_payload()
        out += build_packet(packet.type, payload)
    return out


def test_a_version_5_stream_decodes_as_it_did(suzie_appearance, tmp_path):
    """§7: a 6.0 decoder reads a 5.x stream by 5.0's rule (whole OBUs, a count modulo 128), so
    the same pictures written as 5.0 wrote them decode to the same frames."""
    frames, out, _ = suzie_appearance
    old = tmp_path / "v5.fcb"
    old.write_bytes(as_version_5(out.read_bytes()))
    assert old.stat().st_size > out.stat().st_size  # the header and size of every picture
    for a, b in zip(Decoder(old), Decoder(out), strict=True):
        for p, q in zip(a.planes, b.planes):
            np.testing.assert_array_equal(p, q)


def test_a_lost_base_packet_breaks_the_sequence_until_the_next_recovery_point(suzie_appearance, tmp_path):
    """With the third BASE packet lost, the decoder warns, shows every frame, and discards the
    later BASE packets up to the next recovery point (they predict from the lost picture): its
    output is exactly that of the stream without those packets — the face model animating the
    last good picture — the frames before the loss are untouched, and from the recovery point on
    the frames are those of the undamaged stream (spec §4.4)."""
    frames, out, _ = suzie_appearance
    data = out.read_bytes()
    with FcbReader(out) as reader:
        bases = [e for e in walk_packets(reader) if isinstance(e, BasePacket)]
    first_lost = bases[2].base.frame_number
    recovery = next(i for i, e in enumerate(bases) if i > 2 and e.base.sequence & 0x80)

    def without(packets) -> bytes:
        kept, pos = b"", 0
        for p in packets:
            kept, pos = kept + data[pos : p.offset], p.offset + p.size
        return kept + data[pos:]

    damaged, cut = tmp_path / "lost.fcb", tmp_path / "cut.fcb"
    damaged.write_bytes(without([bases[2].packet]))
    cut.write_bytes(without([e.packet for e in bases[2:recovery]]))
    with pytest.warns(DecodeWarning, match="a base picture was lost"):
        decoded = list(Decoder(damaged))
    assert len(decoded) == len(frames)
    for a, b in zip(decoded, Decoder(cut)):
        np.testing.assert_array_equal(a.y, b.y)
    clean = list(Decoder(out))
    for a, b in zip(decoded[:first_lost], clean):
        np.testing.assert_array_equal(a.y, b.y)
    back = bases[recovery].base.frame_number
    assert any(not np.array_equal(a.y, b.y) for a, b in zip(decoded[first_lost:back], clean[first_lost:back]))
    for a, b in zip(decoded[back:], clean[back:]):
        np.testing.assert_array_equal(a.y, b.y)


def test_frames_after_a_lost_frame_packet_are_held_not_drawn_from_wrong_levels(suzie_appearance, tmp_path):
    """With a FRAME packet lost, its frames repeat the last picture, and the frames after it up
    to the next intra frame (their levels predicted from the lost ones) are held: each is the
    picture before it or its own base picture as the undamaged stream shows it (spec §6 step 5),
    never a render; from the next base picture after that the output is the undamaged one's."""
    frames, out, _ = suzie_appearance
    data = out.read_bytes()
    with FcbReader(out) as reader:
        packets = [e.packet for e in walk_packets(reader) if isinstance(e, FramePacket)]
    lost = packets[2]
    damaged = tmp_path / "lost.fcb"
    damaged.write_bytes(data[: lost.offset] + data[lost.offset + lost.size:])
    clean = list(Decoder(out))
    with pytest.warns(DecodeWarning, match="predicted from lost parameters"):
        decoder = Decoder(damaged)
        decoded = list(decoder)
    held = list(decoder.concealed)
    assert len(decoded) == len(frames) and len(held) > 0
    for number in held:
        same_as_before = np.array_equal(decoded[number].y, decoded[number - 1].y)
        own_base = np.array_equal(decoded[number].y, clean[number].y)
        assert same_as_before or own_base, number
    after = held[-1] + 1
    assert any(not np.array_equal(a.y, b.y) for a, b in zip(decoded[:after], clean[:after]))
    resumed = next(n for n in range(after, len(clean)) if np.array_equal(decoded[n].y, clean[n].y))
    for a, b in zip(decoded[resumed:], clean[resumed:]):
        np.testing.assert_array_equal(a.y, b.y)


# the first keyframe is never lost: without it nothing decodes
@pytest.mark.parametrize("kind, original", [(KeyframePacket, "kept"), (BasePacket, "kept"), (FramePacket, "kept"),
                                            (FramePacket, "lost")])
def test_a_retransmission_that_comes_late_changes_nothing(suzie_appearance, tmp_path, kind, original):
    """A packet sent again three packets later (an ARQ retransmission after a round trip) of
    each type: the decoder drops the copy, so the frames are those of the stream without it —
    the undamaged stream's where the original came (spec §4, §4.4, §5), the loss's where it was
    lost.  Read forward, the late FRAME copy was once numbered 256 frames on and had the decoder
    conceal hundreds of frames; the late BASE and KEYFRAME copies broke the base layer.  (A lost
    BASE packet come again is the next test's.)"""
    frames, out, _ = suzie_appearance
    data = out.read_bytes()
    with FcbReader(out) as reader:
        events = [e for e in walk_packets(reader) if hasattr(e, "packet")]
    sent = [e for e in events if isinstance(e, kind)][0 if kind is KeyframePacket else 2].packet
    later = events[[e.packet for e in events].index(sent) + 3].packet
    copy = data[sent.offset : sent.offset + sent.size]
    kept = data if original == "kept" else data[: sent.offset] + data[sent.offset + sent.size :]
    at = later.offset + later.size - (0 if original == "kept" else sent.size)
    resent = tmp_path / "resent.fcb"
    resent.write_bytes(kept[:at] + copy + kept[at:])
    expected = tmp_path / "expected.fcb"
    expected.write_bytes(kept)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DecodeWarning)
        decoded, wanted = list(Decoder(resent)), list(Decoder(expected))
    assert len(decoded) == len(wanted) == len(frames)
    for a, b in zip(decoded, wanted):
        np.testing.assert_array_equal(a.y, b.y)


def test_a_lost_base_picture_that_comes_again_repairs_the_sequence(tmp_path):
    """suzie at 8 kbit/s without recovery points, its third BASE packet lost and sent again three
    packets later, after the next two: the decoder keeps those two, decodes the lost one when it
    comes and then them, so every frame from the next base picture on is the undamaged stream's
    (spec §4.4); without the copy the sequence stays broken to the end."""
    info, frames = frames_of("suzie_qcif_120f", 60)
    out = tmp_path / "s.fcb"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        encode(frames, out, info=info, rate=8, recovery_period=0)
    data = out.read_bytes()
    with FcbReader(out) as reader:
        events = [e for e in walk_packets(reader) if hasattr(e, "packet")]
    bases = [e for e in events if isinstance(e, BasePacket)]
    lost = bases[2].packet
    later = events[[e.packet for e in events].index(lost) + 3].packet
    assert bases[4].packet.offset < later.offset + later.size  # two BASE packets come before the copy
    kept = data[: lost.offset] + data[lost.offset + lost.size :]
    at = later.offset + later.size - lost.size
    resent, cut = tmp_path / "resent.fcb", tmp_path / "cut.fcb"
    resent.write_bytes(kept[:at] + data[lost.offset : lost.offset + lost.size] + kept[at:])
    cut.write_bytes(kept)
    with pytest.warns(DecodeWarning, match="a base picture was lost"):
        repaired = list(Decoder(resent))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DecodeWarning)
        broken = list(Decoder(cut))
    clean = list(Decoder(out))
    after = bases[3].base.frame_number
    assert len(repaired) == len(clean) == len(frames)
    for a, b in zip(repaired[after:], clean[after:]):
        np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(broken[-1].y, clean[-1].y)


def test_a_keyframe_that_comes_again_late_takes_over_its_sequence():
    """The conformance case appearance_late_keyframe: appearance_rekey with its second keyframe
    (frame 20) lost and sent again after its first FRAME packet and two BASE packets of its
    sequence.  The decoder takes it late, holds the frames until intra levels, and decodes those
    two BASE packets as its sequence's: from the first base picture after the hold, every frame
    is within the conformance limits of the undamaged stream's (the spring mesh, which began
    again later, converges), where the keyframe was once dropped and the old fit animated."""
    cases = Path(__file__).resolve().parents[1] / "conformance" / "cases"
    with pytest.warns(DecodeWarning, match="came after its frame was shown"):
        late = list(Decoder(cases / "appearance_late_keyframe" / "stream.fcb"))
    clean = list(Decoder(cases / "appearance_rekey" / "stream.fcb"))
    limits = json.loads((cases / "appearance_late_keyframe" / "test.json").read_text())["limits"]
    with FcbReader(cases / "appearance_late_keyframe" / "stream.fcb") as reader:
        bases = [e.base.frame_number for e in walk_packets(reader) if isinstance(e, BasePacket)]
    assert len(late) == len(clean) == 40
    back = min(n for n in bases if n > 30)  # held to the intra frame at 30, then its next picture
    for a, b in zip(late[back:], clean[back:]):
        d = a.y.astype(np.float64) - b.y
        assert np.sqrt(np.mean(d**2)) <= limits["rmse"] and np.abs(d).max() <= limits["peak"]
    assert np.sqrt(np.mean((late[25].y.astype(np.float64) - clean[25].y) ** 2)) > 5  # before it came


@pytest.mark.slow
@pytest.mark.parametrize("clip", ["suzie_qcif_120f", "foreman_qcif_100f"])
def test_rate_control_reaches_the_target_and_quality_climbs_with_it(clip, tmp_path):
    """--rate 3, 6 and 12 on a whole 4 s clip: within 10 % of the target, face PSNR rising."""
    ref = clip_path(clip)
    marks = shared_file(f"{clip}.landmarks.npz")
    faces = []
    for rate in (3, 6, 12):
        out = tmp_path / f"{rate}.fcb"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            summary = encode(ref, out, rate=rate)
            report = measure(ref, out, box=face_box_from_landmarks(marks, 176, 144))
        assert abs(report["kbps"]["total"] / rate - 1) <= 0.10, (rate, report["kbps"]["total"])
        assert summary.target_kbps == rate
        faces.append(report["face_psnr_y"])
    assert faces[0] < faces[1] < faces[2], faces


def test_appearance_beats_the_pure_model_when_it_spends_more(suzie_appearance, tmp_path):
    """The thesis's mode is one operating point whose face does not improve with more bits; the
    appearance channel at 8 kbit/s is several dB above it (2.7 dB at 6.9 kbit/s: suzie's first
    two seconds are still, and constant-quality pictures of a still face cost under the plan)."""
    frames, out, _ = suzie_appearance
    info = Y4MReader(clip_path("suzie_qcif_120f")).info
    model = tmp_path / "model.fcb"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        encode(frames, model, info=info, mode="model")
        box = face_box_from_landmarks(shared_file("suzie_qcif_120f.landmarks.npz"), 176, 144, 60)
        x0, y0, x1, y1 = box

        def face_psnr(path):
            return np.mean([10 * np.log10(255 ** 2 / max(1e-9, np.mean((d.y[y0:y1, x0:x1].astype(float)
                                                                          - s.y[y0:y1, x0:x1]) ** 2)))
                            for d, s in zip(Decoder(path), frames)])

        assert face_psnr(out) > face_psnr(model) + 2.5


def test_rate_needs_appearance_mode_and_a_positive_target(tmp_path, small_clip):
    with pytest.raises(ValueError, match="appearance mode"):
        encode(small_clip, tmp_path / "a.fcb", mode="model", rate=4)
    with pytest.raises(ValueError, match="positive"):
        encode(small_clip, tmp_path / "a.fcb", rate=0)


def test_a_picture_this_small_still_codes(tmp_path, small_clip):
    """32x24: the base layer codes it, as every picture, at constant quality, and the stream
    decodes."""
    out = tmp_path / "small.fcb"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        encode(small_clip, out)
        assert len(list(Decoder(out))) == 5


def test_keyframe_of_an_appearance_stream_is_a_standalone_av1_key_frame(suzie_appearance):
    """A 2.0 decoder, which skips BASE packets, still decodes the keyframe picture on its own."""
    from codec.bitstream.picture import decode_keyframe

    _, out, _ = suzie_appearance
    with FcbReader(out) as reader:
        key: Keyframe = next(e.keyframe for e in walk_packets(reader) if isinstance(e, KeyframePacket))
    picture = decode_keyframe(key.image, *((176, 144) if key.image_codec == 2 else (88, 72)))
    assert picture.y.shape in ((144, 176), (72, 88))


@pytest.mark.parametrize("argv, message", [
    (["--mode", "model", "--rate", "3"], "rate is an option of appearance mode, not of model mode"),
    (["--rate", "0"], "outside 0-100000"),
    (["--rate", "fast"], "is not a number"),
    (["--recovery-period", "-1"], "outside 0-3600 s"),
])
def test_fc_encode_refuses_a_rate_it_cannot_honour(tmp_path, small_clip, capsys, argv, message):
    from cli_checks import check_one_line

    from codec.cli import encode_main

    out = tmp_path / "out.fcb"
    if message.startswith("rate is an option"):
        assert encode_main([str(small_clip), str(out), *argv]) == 2
        check_one_line(capsys.readouterr().err, message)
    else:  # refused while the arguments are parsed: argparse's usage line and exit status 2
        with pytest.raises(SystemExit) as stop:
            encode_main([str(small_clip), str(out), *argv])
        assert stop.value.code == 2 and message in capsys.readouterr().err
    assert not out.exists()


def test_fc_encode_summary_names_the_target_and_warns_when_it_cannot_be_met(tmp_path, small_clip, capsys):
    """32x24: the keyframe alone is over a 0.1 kbit/s budget; the summary says so."""
    from codec.cli import encode_main

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert encode_main([str(small_clip), str(tmp_path / "o.fcb"), "--rate", "0.1"]) == 0
    err = capsys.readouterr().err
    assert "(target 0.1)" in err and "warning:" in err and "--mode model goes lower" in err


def test_fc_encode_summary_notes_a_rate_it_stays_under(tmp_path, capsys):
    """A face that does not move at all (the sample's first frame, 2 s): its base pictures cost
    next to nothing at the quality planned for a typical face, and the summary says why the
    stream stays under its rate."""
    from codec.cli import encode_main
    from codec.demo import sample_clip
    from codec.files.y4m import Y4MReader, Y4MWriter

    still = tmp_path / "still.y4m"
    with Y4MReader(sample_clip()) as reader, open(still, "wb") as f:
        writer, first = Y4MWriter(f, reader.info), next(iter(reader))
        for _ in range(60):
            writer.write(first)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert encode_main([str(still), str(tmp_path / "o.fcb"), "--rate", "16"]) == 0
    err = capsys.readouterr().err
    kbps = float(err.split(" kbit/s (target 16)")[0].rsplit(", ", 1)[1])
    assert kbps < 0.9 * 16 and "note:" in err and "under the 16 kbit/s asked for" in err and "warning:" not in err


def test_overshoot_warning_names_its_cause():
    """Over the rate with the keyframe and parameters alone past the budget, the warning says so;
    over it with base pictures within their share, it names the budget line's allowances."""
    from codec.cli import _overshoot_cause
    from codec.encoder import EncodeSummary

    def summary(keyframe: int, base: int) -> EncodeSummary:  # 60 frames at 30 fps, 16 kbit/s: 4,000 bytes
        return EncodeSummary(60, 30.0, {"keyframe": keyframe, "base": base}, target_bit_rate=16_000)

    assert "keyframe and the parameters alone" in _overshoot_cause(summary(4_500, 500))
    cause = _overshoot_cause(summary(900, 4_000))
    assert "one base picture" in cause and "(2.0 s)" in cause


def recovery_points_of(stream) -> list[int]:
    with FcbReader(stream) as reader:
        bases = [e.base for e in walk_packets(reader) if isinstance(e, BasePacket)]
    return [b.frame_number for b in bases if b.sequence & 0x80]


@pytest.mark.parametrize("rate, recovery_period, expected", [
    (None, None, "every 0.25 s"),   # the default rate at QCIF: half-size pictures
    (8, None, "none"),              # full-size pictures
    (None, 0, "none"),              # asked for none
    (8, 0.5, "every 0.5 s"),
])
def test_recovery_points_by_default_on_half_size_pictures_only(rate, recovery_period, expected, tmp_path):
    """Recovery points every RECOVERY_PERIOD_S where the base layer codes half-size pictures, where
    they cost nothing measurable, and none at full size, where they cost more and leave most of
    the loss (docs/failure.md); ``recovery_period`` 0 turns them off, a number sets them."""
    info, frames = frames_of("suzie_qcif_120f", 45)
    out = tmp_path / "s.fcb"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        encode(frames, out, info=info, rate=rate, recovery_period=recovery_period)
    points = recovery_points_of(out)
    if expected == "none":
        assert points == []
    else:
        period = 30 * float(expected.split()[1])  # frames; base pictures come every few frames
        gaps = np.diff(points)
        assert len(points) >= 2 and points[0] <= 30, points  # the first waits for the keyframe's loan
        assert (gaps >= period - 1).all() and (gaps <= 2 * period + 4).all(), points


def test_fc_encode_takes_a_recovery_period_of_zero_for_none(tmp_path, small_clip):
    from codec.cli import encode_main

    out = tmp_path / "out.fcb"
    assert encode_main([str(small_clip), str(out), "-q", "--recovery-period", "0"]) == 0
    assert recovery_points_of(out) == []


def test_recovery_seconds_follow_the_picture_size():
    from codec.encoding.config import RECOVERY_PERIOD_S, ConfigError, EncoderConfig

    assert EncoderConfig().recovery_seconds(half_size=True) == RECOVERY_PERIOD_S
    assert EncoderConfig().recovery_seconds(half_size=False) is None
    assert EncoderConfig(recovery_period=0).recovery_seconds(half_size=True) is None
    assert EncoderConfig(recovery_period=2).recovery_seconds(half_size=False) == 2
    with pytest.raises(ConfigError, match="negative"):
        EncoderConfig(recovery_period=-1)
