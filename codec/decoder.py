"""The decoder: a .fcb stream in, 4:2:0 frames out, one frame at a time.

``Decoder`` is the API behind ``fc-decode``: iterate it for frames, in frame-number order, one
per coded frame.  FREEZE streams show the keyframe throughout; MODEL streams animate the face
model from each frame's pose and contour coefficients (:mod:`codec.synthesis.animator`), and
show a scene keyframe (one with an empty fit) as it is until the next keyframe.  In a stream
with an appearance channel (spec §4.4), BASE packets carry the later frames of the
AV1 sequence the keyframe picture began: each is shown as it is for its own frame, and the face
model animates the latest one until the next (model-based frame interpolation); a scene shows
the latest one.  A lost or undecodable BASE packet breaks that sequence: the decoder animates
the last picture it has until the next recovery point or keyframe, or, for a lost one, until it
comes again (a retransmission: the sequence waits for it, keeping up to REPAIR_PACKETS later
BASE packets).

A damaged or missing FRAME packet is concealed by repeating the previous frame (and the
previous parameters), with a :class:`codec.errors.DecodeWarning`; so is a stream cut short
after its keyframe.  The frames after it whose levels are predicted from the lost ones are held
until the next intra frame (spec §6 step 5): each repeats the last picture or shows its own base
picture as it is, so none is drawn from wrong levels or worse than a freeze of the last good one.
A stream whose signature, header or first keyframe is missing or damaged cannot be decoded
and raises :class:`codec.errors.BitstreamError`.  A later keyframe restarts decoding there
(re-sync).  A retransmission of any packet, straight after it or late, is dropped: a FRAME
packet for frames already numbered, a KEYFRAME for a frame before the last keyframe's or the
last keyframe again (both found by :func:`codec.bitstream.walk.walk_packets`), a BASE packet
for a frame already shown or not after the last base picture.  A keyframe that comes again
after its first frames is taken late (:meth:`Decoder._start_keyframe`).

Memory stays bounded whatever the stream claims: gaps are concealed one frame at a time, the
concealed frames are kept as ranges (:class:`ConcealedFrames`), and a stream that claims more
missing frames than spec §6 step 11 lets it — a KEYFRAME or END packet numbering frames up to
2^28 - 1 — stops decoding there with a warning instead of making the decoder output them.
"""

from __future__ import annotations

import os
import warnings
from typing import BinaryIO, Iterator

from codec.bitstream.packets import BasePicture, Keyframe, StreamHeader
from codec.bitstream.params import ParamDecoder, Quantiser, decode_fit
from codec.bitstream.picture import PictureDecoder, base_obus
from codec.bitstream.reader import FcbReader
from codec.bitstream.syntax import BARE_FRAME, RECOVERY_POINT, SEQUENCE_MODULI, Mode, PacketType
from codec.bitstream.walk import (
    BasePacket,
    Damaged,
    Duplicate,
    EndPacket,
    FramePacket,
    KeyframePacket,
    Overclaim,
    RepeatedKeyframe,
    Truncated,
    walk_packets,
)
from codec.errors import BitstreamError, DecodeWarning
from codec.face.model import FaceModel, default_model
from codec.files.atomic import atomic_output
from codec.files.progress import progress_bar
from codec.files.y4m import Y4MWriter
from codec.frame import Frame, StreamInfo
from codec.synthesis.animator import FaceAnimator


def stream_model(header: StreamHeader, name: str) -> FaceModel:
    """The face model a MODEL stream names, checked against its id and hash."""
    model = default_model()
    if header.model_id != model.model_id or header.model_hash != bytes.fromhex(model.content_hash)[:8]:
        raise BitstreamError(
            f"{name}: the stream needs face model {header.model_id!r} (hash {header.model_hash.hex()}); "
            f"this decoder has {model.model_id!r} ({model.content_hash[:16]})"
        )
    return model


class ConcealedFrames:
    """The frame numbers a decode concealed, held as merged ranges.

    Memory grows with the number of separate gaps, not with their length.  ``len`` is the
    number of frames; iterating gives the frame numbers in order; ``spans`` the ranges.
    """

    def __init__(self):
        self.spans: list[range] = []
        self._count = 0

    def add(self, number: int) -> None:
        """Record a concealed frame (numbers come in increasing order)."""
        if self.spans and self.spans[-1].stop == number:
            self.spans[-1] = range(self.spans[-1].start, number + 1)
        else:
            self.spans.append(range(number, number + 1))
        self._count += 1

    def __len__(self) -> int:
        return self._count

    def __iter__(self) -> Iterator[int]:
        for span in self.spans:
            yield from span

    def __repr__(self) -> str:
        return f"ConcealedFrames({self.spans})"


#: The most bytes of decoded BASE pictures a decoder holds for frames not yet shown (spec §4.4).
PENDING_BYTES = 128 << 20


#: After a lost BASE packet, the most later BASE packets a decoder keeps, undecoded, for the lost
#: one to come again (a retransmission, spec §4.4): a round trip's worth at 15 pictures a second
#: (half a second), and at most 8 packets' bytes held.
REPAIR_PACKETS = 8


def _span(frames) -> str:
    """Frame numbers for a warning: ``frame 7`` or ``frames 7-9`` (first to last)."""
    return f"frame {frames[0]}" if len(frames) == 1 else f"frames {frames[0]}-{frames[-1]}"


def pending_limit(group_frames: int, width: int, height: int) -> int:
    """How many decoded BASE pictures a decoder holds for frames not yet shown (spec §4.4): a
    writer holds back at most one group's, and at most :data:`PENDING_BYTES` of 4:2:0 samples."""
    return max(1, min(group_frames, PENDING_BYTES // (width * height * 3 // 2)))


class Decoder:
    """Decode a .fcb stream (a path, ``-`` or a binary stream) frame by frame.

    ``info`` gives the Y4M parameters to write the frames with; after iteration,
    ``concealed`` holds the frame numbers that were concealed (:class:`ConcealedFrames`) and
    ``frame_count`` the number of frames delivered.
    """

    def __init__(self, source: str | os.PathLike | BinaryIO):
        self._reader = FcbReader(source)
        self.name = self._reader.name
        self.header = self._reader.header
        self.info: StreamInfo = self.header.stream_info()
        self.concealed = ConcealedFrames()
        self.frame_count = 0
        self._model = stream_model(self.header, self.name) if self.header.mode == Mode.MODEL else None
        if self._model is not None:
            self._quantiser = Quantiser.from_header(self.header, self.name)
            self._params = ParamDecoder(self.header.level_interval)
        self._picture: Frame | None = None  # the last frame delivered
        self._animator: FaceAnimator | None = None
        self._keyframe: Frame | None = None  # the picture a scene (or FREEZE) frame shows
        self._base: PictureDecoder | None = None  # the keyframe's AV1 sequence, while intact
        self._keyframe_packet: Keyframe | None = None  # the last keyframe: a recovery point begins it again
        #: BASE sequences mark recovery points from version 5 on, and bare frames from 6 on (§4.4, §7)
        self._recovery_points = self.header.version[0] >= 5
        self._bare_frames = self.header.version[0] >= 6
        self._base_sequence = 0  # the sequence number of the last BASE packet decoded
        self._base_frame = -1  # the frame of the last BASE picture decoded; -1 at a keyframe
        self._pending: dict[int, Frame] = {}  # base pictures of frames not yet shown
        #: after a lost BASE packet: the sequence's decoder, stalled until the lost one comes
        #: again, and the BASE packets after it by count, not yet decoded (None, {}: no loss)
        self._stalled: PictureDecoder | None = None
        self._kept: dict[int, tuple[BasePicture, int]] = {}  # (packet, its offset) by count
        #: frames were concealed since the last intra levels: the levels now decoded are predicted
        #: from ones the decoder lacks, and frames are held until intra levels come (§6 step 5) ...
        self._drifting = False
        #: ... and a base picture shown as it is while they were, newer than the face model's
        #: texture: frames are held on it until the next base picture textures the mesh again
        self._texture_behind = False
        self._max_pending = pending_limit(self.header.group_frames, self.header.width, self.header.height)

    def _warn(self, message: str) -> None:
        warnings.warn(f"{self.name}: {message}", DecodeWarning, stacklevel=4)

    def _unnamed(self, error: BitstreamError | str) -> str:
        """An error's message without the stream name it starts with."""
        return str(error).removeprefix(self.name + ": ")

    def _deliver(self, picture: Frame) -> Frame:
        self.frame_count += 1
        return picture

    def _conceal(self, frames: range, why: str) -> Iterator[Frame]:
        if len(frames):
            self._warn(f"{_span(frames)} {why}; concealed by repeating the previous frame")
            self._drifting = self._animator is not None
        for number in frames:  # one at a time, as the frames are taken
            self.concealed.add(number)
            yield self._deliver(self._picture if self._picture is not None else self._keyframe)

    def _start_keyframe(self, keyframe: Keyframe) -> bool:
        """Decode a KEYFRAME's picture and, in MODEL mode, its fit (spec §4, §6 step 5a); a MODEL
        keyframe with an empty fit is a scene keyframe (§4.3): no face to animate.

        A late keyframe, one whose frame was already shown (it was lost and came again), takes
        over as any does, but the levels decoded since its frame were predicted from ones it
        resets, so frames are held until intra levels; and the BASE packets of its sequence that
        came before it, kept while the last sequence waited, are decoded (§4.4).  Returns whether
        it was late."""
        base, picture = self._begin_sequence(keyframe)
        fit = None
        if self._model is not None and keyframe.fit:
            fit = decode_fit(keyframe.fit, self.name, len(self._model.vertices))
        # decoded whole: from here on the keyframe replaces the last one
        late = keyframe.frame_number < self.frame_count
        kept = {n: b for n, b in self._kept.items() if b[0].frame_number > keyframe.frame_number} if late else {}
        self._base, self._keyframe, self._keyframe_packet = base, picture, keyframe
        self._base_sequence, self._base_frame, self._pending = 0, -1, {}
        self._stalled, self._kept = None, {}
        self._animator, self._drifting, self._texture_behind = None, False, False
        if fit is not None:
            self._animator = FaceAnimator(self._keyframe, self._model, fit, self.header.chroma)
            self._params.reset()
            self._drifting = late
        if kept:  # its sequence's first pictures came before it: decode them as they run on
            self._stalled, self._base, self._kept = self._base, None, kept
            if 1 in kept:
                self._repair(*self._kept.pop(1), 1, self._modulus)
        return late

    @property
    def _modulus(self) -> int:
        """What BASE counts run modulo (§4.4, §7): 64 from version 6 on, whose bit 6 marks a bare
        frame and bit 7 a recovery point; 128 in version 5; 256 in version 4."""
        return SEQUENCE_MODULI[self.header.version[0]]

    def _begin_sequence(self, keyframe: Keyframe) -> tuple[PictureDecoder, Frame]:
        """A new decoder of the AV1 sequence ``keyframe``'s picture begins, and that picture."""
        base = PictureDecoder(self.header.width, self.header.height, self.name, keyframe.image_codec)
        return base, base.decode(keyframe.image, "keyframe picture")

    def _base_picture(self, base: BasePicture, offset: int) -> None:
        """Decode a BASE packet's picture in sequence order and hold it for its frame (§4.4); a
        recovery point begins the sequence again, broken or not.  A retransmission, come late
        or not, is dropped first: its frame was shown, or a later base picture came before it;
        but after a loss, the lost picture come again repairs the sequence (:meth:`_repair`)."""
        if self._keyframe is None:  # before any keyframe
            return
        modulus = self._modulus
        sequence = base.sequence % modulus
        recovery = self._recovery_points and bool(base.sequence & RECOVERY_POINT)
        if (not recovery and self._stalled is not None and base.frame_number > self._base_frame
                and sequence not in self._kept):
            self._repair(base, offset, sequence, modulus)
            return
        if base.frame_number < self.frame_count or base.frame_number <= self._base_frame:
            return  # a retransmission: its frame was shown, or a later BASE packet came before it
        if recovery:
            self._base, _ = self._begin_sequence(self._keyframe_packet)  # begun again, broken or not
            self._base_sequence, self._stalled, self._kept = (sequence - 1) % modulus, None, {}
        if self._base is None:  # the sequence is broken until a recovery point or keyframe
            return
        expected = (self._base_sequence + 1) % modulus
        if sequence != expected:
            self._warn(f"BASE packet at offset {offset} is number {sequence} of its sequence, expected {expected}: "
                       "a base picture was lost; animating the last one until it comes again, a recovery point "
                       "or a keyframe")
            self._stalled, self._kept, self._base = self._base, {sequence: (base, offset)}, None
            return
        self._decode_base(base, sequence, offset)

    def _repair(self, base: BasePicture, offset: int, sequence: int, modulus: int) -> None:
        """After a lost BASE packet: keep ``base`` (at most REPAIR_PACKETS of them), or, when it
        is the lost one come again, decode it and the kept ones that follow on from it (§4.4)."""
        expected = (self._base_sequence + 1) % modulus
        if sequence != expected:
            self._kept[sequence] = base, offset
            if len(self._kept) > REPAIR_PACKETS:  # it is not coming: broken until a recovery point
                self._stalled, self._kept = None, {}
            return
        self._base, self._stalled = self._stalled, None
        while self._base is not None:
            self._decode_base(base, sequence, offset)
            sequence = (sequence + 1) % modulus
            if sequence not in self._kept:
                break
            base, offset = self._kept.pop(sequence)
        if self._base is not None and self._kept:  # another one lost after it: wait for that too
            self._stalled, self._base = self._base, None

    def _decode_base(self, base: BasePicture, sequence: int, offset: int) -> None:
        """Decode the sequence's next picture and hold it for its frame, if that is still to come."""
        bare = self._bare_frames and bool(base.sequence & BARE_FRAME)
        try:
            picture = self._base.decode(base_obus(base.image, bare))
        except BitstreamError as exc:
            self._warn(f"{self._unnamed(exc)} (offset {offset}); animating the last picture until a recovery point "
                       "or keyframe")
            self._base, self._kept = None, {}
            return
        self._base_sequence, self._base_frame = sequence, base.frame_number
        if base.frame_number >= self.frame_count:  # a frame still to come
            self._pending[base.frame_number] = picture
            while len(self._pending) > self._max_pending:  # a writer never holds back more (spec §4.4)
                del self._pending[min(self._pending)]

    def _take_base(self, number: int) -> Frame | None:
        """The base picture of frame ``number``, if one came; pictures of earlier frames, whose
        FRAME packets were lost, are dropped."""
        for stale in [n for n in self._pending if n < number]:
            del self._pending[stale]
        return self._pending.pop(number, None)

    def _frame(self, event: FramePacket) -> Iterator[Frame]:
        """The frames a FRAME packet shows: the lost ones before it, concealed, then its group's."""
        if self._keyframe is None:
            raise BitstreamError(f"{self.name}: frame packet at offset {event.packet.offset} comes before any keyframe")
        yield from self._conceal(event.missing, "missing")
        if self._animator is None:  # FREEZE, or a MODEL stream's scene: the latest picture as it is
            for number in event.numbers:
                base = self._take_base(number)
                if base is not None:
                    self._keyframe = base
                self._picture = self._keyframe
                yield self._deliver(self._picture)
            return
        try:
            group = self._params.decode(event.params, len(event.numbers), self.name)
        except BitstreamError as exc:
            self._warn(f"{self._unnamed(exc)} in {_span(event.numbers)}")
            yield from self._conceal(event.numbers, "undecodable")
            return
        held = []
        for number, levels in zip(event.numbers, group):
            self._drifting = self._drifting and not levels.intra
            vertices = self._animator.vertices(*self._quantiser.dequantise(levels.pose, levels.coeffs))
            base = self._take_base(number)
            if self._drifting or (self._texture_behind and base is None):
                # levels predicted from lost ones, or a texture older than the picture shown: held
                held.append(number)
                self.concealed.add(number)
                if base is not None:  # its own frame's picture, as it is (no mesh to texture with)
                    self._picture, self._texture_behind = base, True
                elif self._picture is None:
                    self._picture = self._keyframe
            elif base is not None:
                self._animator.retexture(base, vertices)
                self._picture, self._texture_behind = base, False
            else:
                self._picture = self._animator.draw(vertices)
            yield self._deliver(self._picture)
        if held:
            self._warn(f"{_span(held)} predicted from lost parameters; held (base pictures shown as they are) until "
                       "the next intra frame and base picture")

    def _stop(self, claim: Overclaim) -> None:
        """Warn that decoding stops at a packet that claims too many missing frames (§6 step 11)."""
        frames, packets = claim.frames, "packet" if claim.coded == 1 else "packets"
        self._warn(
            f"the {claim.packet.type_name} packet at offset {claim.packet.offset} claims frames "
            f"{frames[0]}-{frames[-1]} missing, but {claim.coded} FRAME {packets} let a stream conceal at most "
            f"{claim.bound} frames (spec §6 step 11); decoding stops after frame {self.frame_count - 1}"
        )

    def __iter__(self) -> Iterator[Frame]:
        declared = None
        overclaim: Overclaim | None = None
        repeated = range(0)  # the group whose duplicates were last reported
        try:
            for event in walk_packets(self._reader):
                if isinstance(event, Truncated):
                    if self._keyframe is None:
                        raise BitstreamError(event.message)
                    self._warn(f"{self._unnamed(event.message)}; decoding stops there")
                elif isinstance(event, Damaged):
                    # The stream header was read (undamaged) by FcbReader; a damaged HEADER-typed
                    # packet later on — often a FRAME packet whose type byte was hit — is discarded.
                    packet = event.packet
                    if packet.type == PacketType.KEYFRAME and self._keyframe is None:
                        raise BitstreamError(f"{self.name}: the {packet.type_name} packet at offset {packet.offset} "
                                             "is damaged")
                    self._warn(f"damaged {packet.type_name} packet at offset {packet.offset} skipped")
                elif isinstance(event, KeyframePacket):
                    try:
                        if self._start_keyframe(event.keyframe):
                            self._warn(f"KEYFRAME packet at offset {event.packet.offset} for frame "
                                       f"{event.keyframe.frame_number} came after its frame was shown (lost and "
                                       "sent again): taken, and frames held until intra levels")
                    except BitstreamError as exc:
                        if self._keyframe is None:  # nothing to show without the first
                            raise
                        # a later keyframe that does not decode is damaged though its CRC holds
                        self._warn(f"{self._unnamed(exc)} (KEYFRAME packet at offset {event.packet.offset}): "
                                   "skipped as damaged")
                    yield from self._conceal(event.missing, "missing before a keyframe")
                elif isinstance(event, FramePacket):
                    yield from self._frame(event)
                elif isinstance(event, BasePacket):
                    self._base_picture(event.base, event.packet.offset)
                elif isinstance(event, RepeatedKeyframe):
                    self._warn(f"KEYFRAME packet at offset {event.packet.offset} repeats the keyframe of frame "
                               f"{event.keyframe.frame_number}: dropped")
                elif isinstance(event, Duplicate):
                    if event.numbers != repeated:  # one warning per repeated group
                        repeated = event.numbers
                        first = event.numbers[0]
                        self._warn(f"FRAME packet at offset {event.packet.offset} repeats frame {first}: dropped, "
                                   "as are any more copies")
                elif isinstance(event, Overclaim):
                    overclaim = event
                    break
                elif isinstance(event, EndPacket):
                    declared = event.frame_count
                    if self._keyframe is not None:
                        yield from self._conceal(event.missing, "missing at the end")
                elif event.packet.type == PacketType.HEADER:
                    self._warn(f"repeated HEADER packet at offset {event.packet.offset} ignored")
                # Unknown packet types are skipped, as the spec's versioning rules ask.
            if self._keyframe is None:
                raise BitstreamError(f"{self.name}: the stream has no keyframe")
            if overclaim is not None:
                self._stop(overclaim)
            elif declared is None:
                where = f"after frame {self.frame_count - 1}" if self.frame_count else "before any frame"
                self._warn(f"the stream ends without an END packet (truncated?) {where}")
            elif declared < self.frame_count:
                self._warn(f"the END packet declares {declared} frames but {self.frame_count} were coded")
        finally:
            self._reader.close()


def decode(source: str | os.PathLike | BinaryIO) -> Iterator[Frame]:
    """Yield the decoded frames of a .fcb stream."""
    yield from Decoder(source)


def decode_to_file(source: str | os.PathLike | BinaryIO, output: str | os.PathLike, quiet: bool = True) -> Decoder:
    """Decode a .fcb stream to a Y4M file (``-`` for stdout) that appears only when complete.

    Returns the finished :class:`Decoder`, whose ``frame_count`` and ``concealed`` tell what
    was written.
    """
    decoder = Decoder(source)
    with atomic_output(output) as stream, progress_bar(None, "fc-decode", quiet) as bar:
        writer = Y4MWriter(stream, decoder.info)
        for frame in decoder:
            writer.write(frame)
            bar.update()
    return decoder
