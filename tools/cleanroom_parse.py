#!/usr/bin/env python3
"""Clean-room parser of the .fcb bitstream, version 5.0 (and 4.x).

Written from spec/bitstream.md and spec/conformance.md alone (no code of the
``codec`` package was read or imported), to show that the written
specification is sufficient to parse every conforming stream.

Usage::

    python tools/cleanroom_parse.py STREAM.fcb

prints the parameter trace of spec/conformance.md ("The parameter trace") as
one JSON object on stdout and exits 0.  On input that is not a .fcb stream
(bad signature, §6 step 1) or whose header is unusable (§6 step 3, §3), it
prints one line on stderr and exits 2.

Map onto the specification: §1 ``read_varint`` (at most 4 bytes) and
``ArithReader`` (af(c), as(c); the context probabilities are read from the
table of spec/bitstream.md §5.1 itself; both in tools/cleanroom_codes.py); §2.1 ``crc8`` (CRC-8/SMBUS) for
FRAME and BASE packets, ``zlib.crc32`` for the others, over type, length and
payload; §2.2 types 0x01, 0x02, 0x03 (and short heads), 0x04, 0x0F, others
skipped (§6 step 9); §3 ``parse_header``; §4, §4.2 ``parse_keyframe`` (each
moved vertex's d added to the previous vertex's offset); §4.4 a BASE packet:
frame_number (varint), sequence (u8), image (rest); §5 frame numbers from
frame_lsb and the group length of §5.3 (af(short), as(count), else the
header's group_frames), a FRAME repeating the frame_lsb of the group just
numbered, or that of one of the last 64 frames numbered, is a duplicate; a
KEYFRAME for a frame before the last one's, or with its payload, is a
repeat; §5 the frames that carry levels (position i mod level_interval =
level_interval - 1, or the group's last), the others listed with nulls;
§5.1 ``parse_model_frame`` and the prediction L = values (intra) or
L' + values, L' kept over lost frames and reset by a keyframe; §6
``parse_stream``; §7 payload bytes beyond the known fields are ignored.

Where the specification is silent, this parser does what the reference
trace (``python -m codec.bitstream.param_trace``) was seen to do as a black box:

* Exit 2 only for: bad signature; a first packet that is not an undamaged,
  complete HEADER; a HEADER failing §3 (version_major, size, frame rate,
  chroma_siting, mode; short payload; non-ASCII model_id); and, anywhere in
  the stream, an undamaged KEYFRAME with image_codec not 2 or 3 or a malformed
  undamaged KEYFRAME, FRAME, BASE or END payload (too short, a magnitude
  prefix of more than 24 one bins, a varint over 4 bytes).
* Not checked (decoder-level, not parse-level): zero quantiser steps,
  unknown face model, fit vertex_count, keyframe order, a FRAME before any
  KEYFRAME, a damaged first KEYFRAME (it is listed in "damaged").
* A packet length field over 4 bytes or over 16,777,216 after the HEADER
  ends the trace as truncated.
* A KEYFRAME sets the previous frame number for §5 to max(previous,
  frame_number - 1); "damaged" offsets count from the start of the file.
"""

import json
import sys
import zlib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # its codes, beside it
from cleanroom_codes import ArithReader, BadSyntax, Bytes, Reject, Truncated, crc8, read_varint  # noqa: E402

SIGNATURE = b"\x89FCB"                       # §2
T_HEADER, T_KEYFRAME, T_FRAME, T_BASE, T_END = 0x01, 0x02, 0x03, 0x04, 0x0F   # §2.2
MAX_LENGTH = 16_777_216                      # §2.1
MODE_FREEZE, MODE_MODEL = 0, 1               # §3
N_POSE, N_GROUPS, N_COEFFS = 5, 4, 4         # §5.1


# -------------------------------------------------------------------- §3
def parse_header(payload):
    r = Bytes(payload)
    major, minor = r.uint(1), r.uint(1)
    if major not in (4, 5, 6):              # §3: versions 4.x, 5.x and 6.x
        raise Reject(f"unsupported version {major}.{minor}")
    width, height = r.uint(2), r.uint(2)
    fps = [r.uint(4), r.uint(4)]
    aspect = [r.uint(2), r.uint(2)]
    chroma, mode = r.uint(1), r.uint(1)
    model_id_raw = r.take(r.uint(1))
    model_hash = r.take(8).hex()
    steps = [r.uint(2), r.uint(2), r.uint(2)]
    group_frames, level_interval = r.uint(1), r.uint(1)
    # fields appended by a later minor version are ignored (§7)
    for name, v in (("width", width), ("height", height)):
        if v == 0 or v % 2 or v > 4096:
            raise Reject(f"bad {name} {v}")
    if 0 in fps:
        raise Reject("frame rate with a zero term")
    if level_interval == 0 or group_frames == 0:
        raise Reject("level_interval or group_frames 0")
    if chroma > 3:
        raise Reject(f"unknown chroma_siting {chroma}")
    if mode not in (MODE_FREEZE, MODE_MODEL):
        raise Reject(f"unknown mode {mode}")
    try:
        model_id = model_id_raw.decode("ascii")
    except UnicodeDecodeError:
        raise Reject("model_id is not ASCII") from None
    # The other requirements of §3 (a MODEL stream must have non-zero
    # quantiser steps and name a face model the decoder holds), like the
    # vertex_count check of §4.2, concern decoding pictures, not parsing:
    # the reference trace parses such streams, so they are not checked here.
    return {
        "version": [major, minor], "width": width, "height": height,
        "fps": fps, "aspect": aspect, "chroma_siting": chroma, "mode": mode,
        "model_id": model_id, "model_hash": model_hash,
        "angle_step_urad": steps[0], "translation_step_mpx": steps[1],
        "contour_step_mpx": steps[2], "group_frames": group_frames,
        "level_interval": level_interval,
    }


# ------------------------------------------------------------- §4, §4.2
def parse_keyframe(payload, mode):
    r = Bytes(payload)
    frame = r.varint()
    image_codec = r.uint(1)
    if image_codec not in (2, 3):           # §4: AV1, full or half size
        raise Reject(f"keyframe uses unknown image codec {image_codec}")
    image = r.varbytes()
    fit_raw = r.varbytes()
    fit = None
    if mode == MODE_MODEL and fit_raw:      # §4.3: an empty fit is a scene keyframe
        f = Bytes(fit_raw)
        fit = {"scale_q": f.uint(2), "roll_q": f.int16(),
               "origin_x_q": f.int16(), "origin_y_q": f.int16()}
        n = f.uint(2)
        code = ArithReader(f.rest())
        offsets, prev = [], [0, 0]
        for _ in range(n):
            moved = code.af("moved.after_moved" if code.previous_moved else "moved.after_still")
            code.previous_moved = moved
            if moved:
                prev = [prev[0] + code.as_("offset"), prev[1] + code.as_("offset")]
            else:
                prev = [0, 0]
            offsets.append(prev)
        fit["offsets"] = offsets
    return {"frame": frame, "image_codec": image_codec,
            "image_bytes": len(image), "fit": fit}


# ------------------------------------------------------------------ §5.1
def parse_model_frame(code):
    """One frame's fields from the group's code: (intra, pose values[5],
    contour values[4][4]) as coded."""
    intra = code.af("intra")
    kind = "intra" if intra else "inter"
    pose = [code.as_("pose.intra" if intra else f"pose.inter.{i}") for i in range(N_POSE)]
    contours = []
    for _ in range(N_GROUPS):
        if code.af(f"changed.{kind}"):
            contours.append([code.as_(f"coeff.{kind}") for _ in range(N_COEFFS)])
        else:
            contours.append([0] * N_COEFFS)
    return intra, pose, contours


# -------------------------------------------------------------------- §6
def read_packet(data, pos):
    """One packet at data[pos]: (type, payload, crc_ok, next_pos)."""
    if pos >= len(data):
        raise Truncated
    ptype = data[pos]
    if ptype >= 0x80:                           # short FRAME head (§2.1): length in the low 7 bits
        ptype, length, p = T_FRAME, data[pos] & 0x7F, pos + 1
    else:
        length, p = read_varint(data, pos + 1)  # >4 bytes: BadSyntax
    if length > MAX_LENGTH:
        raise BadSyntax(f"packet length {length} over {MAX_LENGTH}")
    end = p + length
    crc_len = 1 if ptype in (T_FRAME, T_BASE) else 4
    if end + crc_len > len(data):
        raise Truncated
    covered = data[pos:end]
    stored = data[end:end + crc_len]
    if ptype in (T_FRAME, T_BASE):
        ok = crc8(covered) == stored[0]
    else:
        ok = zlib.crc32(covered) == int.from_bytes(stored, "little")  # CRC-32/ISO-HDLC
    return ptype, data[p:end], ok, end + crc_len


RESYNC_WINDOW = 262144
RESYNC_TYPES = (T_FRAME, T_KEYFRAME, T_BASE, T_END)


def intact_size(data, pos, types=None, max_size=None):
    """Size of an intact packet at data[pos] (§6 step 2), or None."""
    try:
        ptype, _, ok, end = read_packet(data, pos)
    except (Truncated, BadSyntax):
        return None
    if not ok or (types is not None and ptype not in types):
        return None
    if max_size is not None and end - pos > max_size:
        return None
    return end - pos


def resync(data, o):
    """§6 step 6: the smallest p, o < p <= o + 262144, where an intact FRAME, KEYFRAME, BASE or END
    packet of at most 262144 bytes begins, followed by an intact packet or the end of stream."""
    for p in range(o + 1, min(len(data), o + RESYNC_WINDOW + 1)):
        n = intact_size(data, p, RESYNC_TYPES, RESYNC_WINDOW)
        if n is not None and (p + n == len(data) or intact_size(data, p + n) is not None):
            return p
    return None


def parse_stream(data):
    if data[:4] != SIGNATURE:
        raise Reject("not a .fcb stream (bad signature)")
    pos = 4
    # §6 step 3: the first packet must be an undamaged HEADER
    try:
        ptype, payload, ok, pos = read_packet(data, pos)
    except Truncated:
        raise Reject("stream ends inside the HEADER") from None
    except BadSyntax as e:
        raise Reject(f"HEADER packet: {e}") from None
    if ptype != T_HEADER:
        raise Reject(f"first packet has type 0x{ptype:02x}, not HEADER")
    if not ok:
        raise Reject("HEADER packet is damaged (CRC mismatch)")
    try:
        header = parse_header(payload)
    except BadSyntax as e:
        raise Reject(f"HEADER: {e}") from None
    mode = header["mode"]

    trace = {"header": header, "keyframes": [], "bases": [], "frames": [], "damaged": [],
             "frame_count": None, "truncated": False}
    prev_frame = -1                         # §5: −1 before the first FRAME
    group_start = None                      # §5: first frame of the last FRAME group
    last_key = None                         # §4: the last KEYFRAME's frame_number and payload
    face = False                            # the last KEYFRAME has a face-model fit
    levels = [0] * N_POSE + [0] * (N_GROUPS * N_COEFFS)      # L'
    while pos < len(data):
        start = pos
        truncation = False
        try:
            ptype, payload, ok, pos = read_packet(data, pos)
        except (Truncated, BadSyntax) as e:   # runs past the end, or cannot be framed (§6 step 2)
            ok, pos, truncation = False, None, isinstance(e, Truncated)
        if not ok:                            # §6 step 6: damaged, then resynchronise
            if pos is not None and (pos == len(data) or intact_size(data, pos) is not None):
                resume = pos
            else:
                resume = resync(data, start)
            if not (resume is None and truncation):   # a last packet cut short is the truncation
                trace["damaged"].append(start)
            if resume is None:
                trace["truncated"] = True     # §6 step 8
                break
            pos = resume
            continue
        if ptype == T_KEYFRAME:
            try:
                kf = parse_keyframe(payload, mode)
            except BadSyntax as e:
                raise Reject(f"KEYFRAME at {start}: {e}") from None
            # §4: a KEYFRAME for a frame before the last one's, or with its
            # payload, is a repeat (a retransmission): discarded.
            if last_key is not None and (kf["frame"] < last_key[0] or payload == last_key[1]):
                continue
            last_key = kf["frame"], payload
            trace["keyframes"].append(kf)
            # §4: "the next FRAME packet after a keyframe codes the
            # keyframe's own frame": frame numbering continues from
            # frame_number - 1 unless FRAME packets already went further
            # (a late keyframe, come again after its first frames).
            prev_frame = max(prev_frame, kf["frame"] - 1)
            group_start = None              # §5: duplicates are looked for after it
            levels = [0] * len(levels)      # L' ← 0 after a keyframe
            face = kf["fit"] is not None    # §4.3: after a scene keyframe, no parameters
        elif ptype == T_FRAME:
            r = Bytes(payload)
            try:
                lsb = r.uint(1)
                code = ArithReader(r.rest())    # §5.3: the group length opens the code
                count = code.as_("count") if code.af("short") else header["group_frames"]
            except BadSyntax as e:
                raise Reject(f"FRAME at {start}: {e}") from None
            if not 1 <= count <= 255:       # §5.3: frame_count 1 to 255
                raise Reject(f"FRAME at {start}: frame_count {count}")
            if group_start is not None and lsb == group_start & 0xFF:
                continue                    # §5: a duplicate (retransmission)
            passed = prev_frame - ((prev_frame - lsb) & 0xFF)   # §5: last frame with these low bits
            if passed >= 0 and passed > prev_frame - 64:
                continue                    # §5: for one of the last 64 frames: a late duplicate
            number = prev_frame + 1 + ((lsb - (prev_frame + 1)) & 0xFF)
            group_start, prev_frame = number, number + count - 1
            k = header["level_interval"]
            for i in range(count):          # §5.1: the frames' fields follow each other in one code
                entry = {"frame": number + i, "intra": None, "pose": None,
                         "contours": None}
                carries = i % k == k - 1 or i == count - 1    # §5: else interpolated
                if face and carries:
                    try:
                        intra, pose, contours = parse_model_frame(code)
                    except BadSyntax as e:
                        raise Reject(f"FRAME at {start}: {e}") from None
                    values = pose + [c for g in contours for c in g]
                    if not intra:
                        values = [a + b for a, b in zip(levels, values)]
                    levels = values
                    entry["intra"] = bool(intra)
                    entry["pose"] = values[:N_POSE]
                    entry["contours"] = [values[N_POSE + N_COEFFS * g:
                                                N_POSE + N_COEFFS * (g + 1)]
                                         for g in range(N_GROUPS)]
                trace["frames"].append(entry)
        elif ptype == T_BASE:               # §4.4
            r = Bytes(payload)
            try:
                base = {"frame": r.varint(), "sequence": r.uint(1)}
            except BadSyntax as e:
                raise Reject(f"BASE at {start}: {e}") from None
            base["image_bytes"] = len(r.rest())
            trace["bases"].append(base)
        elif ptype == T_END:
            try:
                trace["frame_count"] = Bytes(payload).varint()
            except BadSyntax as e:
                raise Reject(f"END at {start}: {e}") from None
            break                           # §6 step 7: the rest is ignored
        # HEADER again, or a reserved type: skipped by its length (§6 step 9)
    if trace["frame_count"] is None:
        trace["truncated"] = True           # ends without an END packet
    return trace


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: cleanroom_parse.py STREAM.fcb", file=sys.stderr)
        return 2
    path = argv[0]
    try:
        with open(path, "rb") as fh:
            data = fh.read()
        trace = parse_stream(data)
    except OSError as e:
        print(f"cleanroom_parse: {path}: {e.strerror}", file=sys.stderr)
        return 2
    except Reject as e:
        print(f"cleanroom_parse: {path}: {e}", file=sys.stderr)
        return 2
    json.dump(trace, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
