"""The encoder's side of the appearance channel: when to send a base picture, and at what rate.

The face model animates one picture well for a fraction of a second: the geometry follows the
head, but the eyes, mouth and shading stay those of the picture (docs/appearance.md).  The
appearance channel refreshes the picture: base pictures, the frames of a
low-delay AV1 sequence (:class:`codec.encoding.pictures.BaseLayerEncoder`), every ``interval`` frames, and the face
model animates the latest one in between.

Rate control (``fc-encode --rate``) splits the target between the parameters (pose and contours
every frame, whose rate barely depends on the target) and the base layer, and chooses the base
frame rate so that each base picture gets at least :data:`MIN_PICTURE_BITS`: below that an AV1
picture is too coarse to be worth its framing, and the face model carries the frames between two
pictures further instead.  The base layer codes at constant quality, one CRF a sequence: the
first sequence's CRF is the one whose pictures would fit the plan's bits per picture for a face
of typical motion (:func:`crf_for_bits`), and once its pictures have measured what this face
costs, the next keyframe takes the CRF that fits, a keyframe coming early when the CRF is far
off (:meth:`AppearanceLayer.wants_key`).  A budget line over the whole stream holds the total:
a base picture waits while the stream's bytes are past ``target x elapsed time``
(:meth:`AppearanceLayer.due`), and keyframes are paid for by later pictures, over
KEYFRAME_LOAN_S or, for a large keyframe after the first, longer.  Below
HALF_SIZE_BELOW_BITS_PER_FRAME the first sequence codes half-size pictures; a later one codes
full-size pictures where the face's measured cost lets them fit at REFERENCE_CRF or finer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from codec.bitstream.packets import BasePicture
from codec.bitstream.picture import PictureDecoder, bare_frame, half_size
from codec.bitstream.syntax import BARE_FRAME, RECOVERY_POINT, SEQUENCE_MODULUS, ImageCodec
from codec.encoding.pictures import MAX_CRF, BaseLayerEncoder
from codec.frame import Frame

#: Bits of parameters and FRAME framing per coded frame, at the default parameter quality:
#: measured on the shared QCIF clips in appearance mode (16-24 bits a frame, ``tools/clip_table.py``).
#: The rate control sets this much aside.
PARAM_BITS_PER_FRAME = 20
#: Bits of framing per BASE packet: type, length, frame number, sequence, CRC-8 (spec §4.4).
BASE_FRAMING_BITS = 6 * 8
#: Fewest bits a base picture should get: the base frame rate is the highest that leaves each
#: picture this much (set with tools/appearance_grid.py): fewer bits, and an AV1 inter picture
#: cannot follow the face's changes; more, and the model must carry the frames in between too far.
MIN_PICTURE_BITS = 500
#: Below this target, in bits per frame (5 kbit/s at 30 fps), the base layer codes half-size
#: pictures (``image_codec`` 3): the crossover measured with tools/appearance_grid.py, which does
#: not grow with the picture's size, so the threshold is a rate, not a rate per pixel.
HALF_SIZE_BELOW_BITS_PER_FRAME = 5000 / 30
#: Longest time between base pictures, in seconds: beyond it the face model's picture is too
#: old (eyes and mouth in another state) whatever the rate.
MAX_BASE_INTERVAL_S = 0.5
#: Shortest time between base pictures, in seconds (two frames at 25-30 fps): SVT-AV1 takes
#: 20-40 ms a CIF picture, which at every frame would leave no time for the analysis.
MIN_BASE_INTERVAL_S = 1 / 15
#: Fewest bits per second the base layer is given: every plan leaves its pictures some bits.
MIN_BASE_RATE = 1000
#: The CRF of a typical face, and what its inter pictures cost there, in bits per picture per
#: square root of the picture's pixels (an AV1 inter picture of one scene at four times the
#: pixels costs about twice the bits: suzie's half-size pictures fit twice full size's bits per
#: pixel).  The first sequence of a stream starts from the CRF that fits the plan's bits per
#: picture for such a face.  Measured with SVT-AV1 as the base layer runs it, 10 pictures a
#: second, at CRF 59: suzie 3.9, foreman 7.1 (akiyo, who barely moves, 2.0); between the two
#: heads that move, since a CRF too fine costs more (the budget line holds pictures back) than
#: one too coarse (the stream stays under its target).
REFERENCE_CRF = 59
REFERENCE_PICTURE_BITS = 5.6
#: CRF steps that double an inter picture's bits: 9-10.6 on suzie, foreman and akiyo between
#: CRF 43 and 63, so a CRF moves by this times log2 of the ratio of bits it must answer.
CRF_STEPS_PER_DOUBLING = 10
#: A sequence's pictures measure what the face costs once this many have been sent over at
#: least RETUNE_AFTER_S: fewer, and the first picture after the keyframe (half the cost of the
#: others) weighs too much.
RETUNE_PICTURES = 4
RETUNE_AFTER_S = 0.5
#: Most CRF steps one sequence moves from the last (2x the bits): the pictures measured come
#: from one stretch of the call, and a face that was still costs less than one that moves.
RETUNE_MAX_STEPS = 10
#: A keyframe comes early for a finer CRF only when the measured one is this many steps finer
#: (1.4x the bits) and the stream is under its budget line by the new keyframe's bits: a
#: keyframe paid for by holding back pictures costs more than finer pictures gain.  At a
#: keyframe that comes anyway the measured CRF is always taken.
RETUNE_STEPS = 5
#: Seconds over which the budget line lends a keyframe's bits: the stream may run that far
#: ahead of ``target x time`` after a keyframe and must be back on the line by then, so the
#: keyframe does not hold back the next base pictures for a second or more.  Every keyframe's
#: bits are lent, a face's or a scene's.
KEYFRAME_LOAN_S = 2.0
#: What is lent is all the stream is over its line after the keyframe (the keyframe's bits at
#: least); after a later keyframe than the first, it is paid back at most at this share of the
#: base layer's rate, over longer than KEYFRAME_LOAN_S if need be: base pictures go on at half
#: the rate, where a re-fit's keyframe that came with the stream on its line held them all back
#: for the loan (docs/experiments.md, "A keyframe's loan").  The first keyframe keeps
#: KEYFRAME_LOAN_S: a longer loan there left a 2 s clip 44 % over its target.
LOAN_REPAID_SHARE = 0.5
#: ... over this long at most: a longer loan leaves a short stream over its target when it ends.
MAX_KEYFRAME_LOAN_S = 4.0


def picture_scale(width: int, height: int, half: bool) -> float:
    """The square root of a base picture's pixels, at half size or not: what its bits are
    measured against (REFERENCE_PICTURE_BITS)."""
    coded = half_size(width, height) if half else (width, height)
    return math.sqrt(coded[0] * coded[1])


@dataclass(frozen=True)
class RatePlan:
    """How the appearance channel spends a target rate.

    ``interval``: frames from one base picture to the next; ``base_rate``: the base layer's
    bits per second (pictures, without their framing); ``half``: half-size pictures.
    """

    interval: int
    base_rate: int
    half: bool = False

    def base_frame_rate(self, fps: float) -> Fraction:
        return Fraction(fps).limit_denominator(1001) / self.interval

    def picture_bits(self, fps: float) -> float:
        """Bits each base picture may take."""
        return self.base_rate * self.interval / fps


def plan_rate(target: float, width: int, height: int, fps: float) -> RatePlan:
    """The interval, base-layer rate and picture size for a total of ``target`` bits per second.

    The parameters take PARAM_BITS_PER_FRAME a frame; the rest goes to base pictures, as many a
    second as give each MIN_PICTURE_BITS (at least one every
    MAX_BASE_INTERVAL_S, at most one every MIN_BASE_INTERVAL_S), at half size below
    HALF_SIZE_BELOW_BITS_PER_FRAME (where the frame's sides allow it).
    """
    base = max(MIN_BASE_RATE, target - PARAM_BITS_PER_FRAME * fps)
    longest = max(1, round(MAX_BASE_INTERVAL_S * fps))
    shortest = max(1, round(MIN_BASE_INTERVAL_S * fps))
    interval = min(longest, max(shortest, math.ceil(fps * (MIN_PICTURE_BITS + BASE_FRAMING_BITS) / base)))
    half = target < HALF_SIZE_BELOW_BITS_PER_FRAME * fps and half_size(width, height) is not None
    pictures = base - BASE_FRAMING_BITS * fps / interval
    return RatePlan(interval, int(max(MIN_BASE_RATE, pictures)), half)


def crf_for_bits(bits: float, crf: float = REFERENCE_CRF, bits_at_crf: float = REFERENCE_PICTURE_BITS) -> int:
    """The CRF whose inter pictures cost ``bits``, for a face whose pictures cost
    ``bits_at_crf`` at ``crf`` (both per picture per square root of its pixels): each
    CRF_STEPS_PER_DOUBLING steps halve the bits."""
    steps = CRF_STEPS_PER_DOUBLING * math.log2(bits_at_crf / bits)
    return int(min(MAX_CRF, max(0, round(crf + steps))))


class AppearanceLayer:
    """Codes the base pictures of one stream and knows what the decoder makes of them: the
    picture strategy of appearance mode (:class:`codec.encoding.model_stream.KeyframePictures`
    has the interface).

    Every KEYFRAME picture starts a sequence (:meth:`key`); :meth:`due` says whether a frame
    gets a base picture; :meth:`picture` codes it as the sequence's next frame and returns the
    BASE packet with the decoded picture the decoder will show.  ``target`` is the stream's
    total in bits per second; ``recovery_s`` the seconds between recovery points (None: none),
    in every sequence, whatever its picture size.
    """

    #: Base pictures keep the scene up to date: scene keyframes only where a face comes or goes.
    refreshes_scene = False
    #: A base picture is texture-mapped from the decoder's mesh of its own frame.
    follows_mesh = True

    def __init__(self, width: int, height: int, fps: float, target: float, plan: RatePlan | None = None,
                 recovery_s: float | None = None):
        plan = plan_rate(target, width, height, fps) if plan is None else plan
        self.plan, self.width, self.height, self.fps, self.target = plan, width, height, fps, target
        self.recovery_s = recovery_s
        self.half = plan.half  # the running sequence's picture size; the first takes the plan's
        self.crf = crf_for_bits(plan.picture_bits(fps) / self._scale)  # the running sequence's, or the first's
        self._encoder: BaseLayerEncoder | None = None  # one for each keyframe's sequence
        self._decoder: PictureDecoder | None = None
        self._key: tuple[Frame, bytes] | None = None  # the keyframe's source and picture
        self._sequence = 0
        self._last = -plan.interval
        self._recovered = 0  # the frame of the last recovery point or keyframe
        self.pictures = 0  # base pictures sent
        # the sequence's keyframe: its bits (lent by the budget line, and what a finer one would
        # cost) and its frame
        self._key_bits, self._key_number = 0, 0
        # the keyframe's loan: what the stream was over its line after it, and the seconds from
        # the keyframe it is repaid over (None until the first due() after it)
        self._loan: tuple[float, float] | None = None
        self._measured_bits = self._pictures_measured = 0  # its pictures written: their bits, their number
        self._sent_last, self._ask_after = 0, 0  # the frame of the last picture written; when to ask for a key

    @property
    def image_codec(self) -> ImageCodec:
        """The running sequence's image codec (spec §4.1): its pictures at half size or not."""
        return ImageCodec.AV1_HALF if self.half else ImageCodec.AV1

    @property
    def _scale(self) -> float:
        return picture_scale(self.width, self.height, self.half)

    def _new_encoder(self) -> BaseLayerEncoder:
        return BaseLayerEncoder(self.width, self.height, self.plan.base_frame_rate(self.fps), self.crf, self.half)

    def _line(self, number: int) -> float:
        """The budget line at the end of frame ``number``, bits: ``target`` bits a second."""
        return self.target * (number + 1) / self.fps

    def _saved(self, number: int, spent_bytes: int) -> float:
        """What the stream's ``spent_bytes`` are under the line at frame ``number`` by, less a
        picture still to be coded: what a keyframe may take and hold no picture back."""
        return self._line(number) - 8 * spent_bytes - self.plan.picture_bits(self.fps)

    def _keyframe_budget(self, number: int, spent_bytes: int) -> float:
        """The most bits a keyframe for frame ``number`` may take: the base layer's bits of
        KEYFRAME_LOAN_S, by when the budget line wants the stream back on it, or, if more, what
        the stream has saved (:meth:`_saved`)."""
        return max(self.plan.base_rate * KEYFRAME_LOAN_S, self._saved(number, spent_bytes))

    def measured_crf(self, half: bool | None = None) -> int | None:
        """The CRF at which this sequence's pictures would cost the plan's bits per picture
        (:func:`crf_for_bits` from what they cost at the sequence's own CRF, at most
        RETUNE_MAX_STEPS away), once RETUNE_PICTURES have been sent over RETUNE_AFTER_S; None
        before.  ``half``: what the same face would take in pictures of that size (4x the
        pixels cost 2x the bits at one CRF), RETUNE_MAX_STEPS from the sequence's CRF there."""
        if self._pictures_measured < RETUNE_PICTURES or self._sent_last - self._key_number < RETUNE_AFTER_S * self.fps:
            return None
        scale = picture_scale(self.width, self.height, self.half if half is None else half)
        cost = self._measured_bits / self._pictures_measured / self._scale
        crf = crf_for_bits(self.plan.picture_bits(self.fps) / scale, self.crf, cost)
        here = round(self.crf + CRF_STEPS_PER_DOUBLING * math.log2(scale / self._scale))
        return min(MAX_CRF, here + RETUNE_MAX_STEPS, max(here - RETUNE_MAX_STEPS, crf))

    def wants_key(self, number: int, spent_bytes: int) -> bool:
        """Whether frame ``number`` should be a keyframe, to begin a sequence at a CRF
        RETUNE_STEPS or more finer than the running one: with the stream's ``spent_bytes`` under
        the budget line by what that keyframe will cost (this sequence's keyframe, with twice the
        bits every CRF_STEPS_PER_DOUBLING steps finer) and a picture still being coded, so
        :meth:`key` pays it from what was saved.  Asked again, after a keyframe that did not come
        (the face not found again), only once RETUNE_PICTURES more pictures are in."""
        crf = self.measured_crf()
        if crf is None or self.crf - crf < RETUNE_STEPS or self._pictures_measured < self._ask_after:
            return False
        keyframe = self._key_bits * 2 ** ((self.crf - crf) / CRF_STEPS_PER_DOUBLING)
        if keyframe > self._saved(number, spent_bytes):
            return False
        self._ask_after = self._pictures_measured + RETUNE_PICTURES
        return True

    def key(self, number: int, frame: Frame, decoded: bool = True, spent_bytes: int = 0) -> tuple[bytes, Frame]:
        """A KEYFRAME picture for frame ``number``: an AV1 key frame that starts a new sequence,
        at the CRF the last sequence's pictures measured (the planned one at the first); returns
        its bytes and the decoded picture (always: the sequence's decoder needs it).  Where the
        plan codes half-size pictures, the new sequence's are full size if that CRF at full size
        is REFERENCE_CRF or finer (a face that costs less than a typical one: half-size pictures
        would lose the detail the bits could carry), and half size otherwise.

        A keyframe over :meth:`_keyframe_budget` would hold back every picture until the budget
        line has it back: it is coded again coarser, by the CRF steps that should bring it within
        that, and its sequence goes on at that CRF."""
        measured = self.measured_crf()
        if measured is not None and self.plan.half:
            full, half = self.measured_crf(half=False), self.measured_crf(half=True)  # before the size changes
            self.half = full > REFERENCE_CRF
            measured = half if self.half else full
        self.crf = self.crf if measured is None else measured
        data = self._begin_sequence(frame)
        allowed = self._keyframe_budget(number, spent_bytes)
        if 8 * len(data) > allowed and self.crf < MAX_CRF:
            self.crf = min(MAX_CRF, self.crf + math.ceil(CRF_STEPS_PER_DOUBLING * math.log2(8 * len(data) / allowed)))
            data = self._begin_sequence(frame)
        self._key = frame, data
        self._sequence, self._last, self._recovered = 0, number, number
        self._key_bits, self._key_number, self._loan = 8 * len(data), number, None
        self._measured_bits = self._pictures_measured = self._ask_after = 0
        self._sent_last = number
        return data, self._begin_decoding(data)

    def _begin_sequence(self, frame: Frame) -> bytes:
        """A new encoder at ``crf``, and ``frame`` coded as its key frame."""
        self.close()
        self._encoder = self._new_encoder()
        return self._encoder.encode(frame, key=True)

    def _begin_decoding(self, keyframe_image: bytes) -> Frame:
        """A new decoder of the sequence, as the decoder has it: the keyframe picture decoded."""
        self._decoder = PictureDecoder(self.width, self.height, image_codec=self.image_codec)
        return self._decoder.decode(keyframe_image, "keyframe picture")

    def _restart(self) -> None:
        """Begin the keyframe's sequence again, so the next picture is a recovery point (spec
        §4.4): a new encoder codes the keyframe's source again, which gives the same bytes (one
        thread, the same settings), and then the picture, predicted from the keyframe alone."""
        encoder = self._new_encoder()
        source, image = self._key
        if encoder.encode(source, key=True) != image:
            encoder.close()
            raise RuntimeError("SVT-AV1 coded the keyframe again differently: the base layer cannot restart")
        self._encoder.close()
        self._encoder = encoder
        self._begin_decoding(image)

    def due(self, number: int, spent_bytes: int) -> bool:
        """Whether frame ``number`` gets a base picture: ``interval`` frames after the last, if
        the stream's ``spent_bytes`` are within the budget line (``target`` bits a second up to
        the end of this frame) and what is left of the keyframe's loan: the total passes them by
        at most one picture.  The loan is what the stream is over its line at the first frame
        asked about after the keyframe, repaid linearly from the keyframe over KEYFRAME_LOAN_S,
        or, after a later keyframe than the first, longer (up to MAX_KEYFRAME_LOAN_S) where that
        would take more than LOAN_REPAID_SHARE of the base layer's rate."""
        if self._decoder is None or number - self._last < self.plan.interval:
            return False
        if self._loan is None:
            self._loan = self._loan_at(number, spent_bytes)
        return 8 * spent_bytes <= self._line(number) + self._left(*self._loan, number)

    def _loan_at(self, number: int, spent_bytes: int) -> tuple[float, float]:
        """The keyframe's loan as set at frame ``number``, and the seconds it is repaid over:
        all the stream's ``spent_bytes`` are over its line, the keyframe's bits at least."""
        loan = max(self._key_bits, 8 * spent_bytes - self._line(number))
        later = self._key_number > 0  # the stream's first keyframe is its frame 0
        repaid_s = loan / (LOAN_REPAID_SHARE * self.plan.base_rate) if later else 0.0
        return loan, min(MAX_KEYFRAME_LOAN_S, max(KEYFRAME_LOAN_S, repaid_s))

    def _left(self, loan: float, seconds: float, number: int) -> float:
        """What is left at frame ``number`` of ``loan``, repaid linearly from the keyframe over
        ``seconds``."""
        return loan * max(0.0, 1.0 - (number - self._key_number + 1) / self.fps / seconds)

    def affords_key(self, number: int, spent_bytes: int) -> bool:
        """Whether a re-fit's keyframe may come at frame ``number``: once the last keyframe's
        loan (:meth:`due`) is repaid, or before if the stream's ``spent_bytes`` leave room for
        one more keyframe of the sequence's size within what is left of it.  A keyframe in the
        middle of the last one's loan would hold back the base pictures until both are repaid;
        meanwhile the base pictures go on, and a lost frame keeps the last frame's levels
        (:meth:`codec.encoding.model_stream.ModelStreamEncoder.frame`)."""
        left = self._left(*(self._loan or self._loan_at(number, spent_bytes)), number)
        return left == 0 or 8 * spent_bytes + self._key_bits <= self._line(number) + left

    def picture(self, number: int, frame: Frame) -> tuple[BasePicture, Frame]:
        """Frame ``number`` as the sequence's next picture: the BASE packet and the picture the
        decoder will show.  A recovery point (spec §4.4) when the last one, or the keyframe, is
        ``recovery_s`` or more behind.  The picture goes as a bare frame (spec §4.4) where its
        OBUs are one frame OBU, as SVT-AV1's always have been."""
        recovery = (self.recovery_s is not None and self._sequence > 0
                    and number - self._recovered >= self.recovery_s * self.fps)
        if recovery:
            self._restart()
            self._recovered = number
        data = self._encoder.encode(frame)
        self._sequence, self._last = self._sequence + 1, number
        self.pictures += 1
        bare = bare_frame(data)
        sequence = (self._sequence % SEQUENCE_MODULUS | (RECOVERY_POINT if recovery else 0)
                    | (BARE_FRAME if bare is not None else 0))
        return BasePicture(number, sequence, data if bare is None else bare), self._decoder.decode(data)

    def sent(self, base: BasePicture) -> None:
        """Count a base picture written to the stream in the sequence's cost (called where it is
        written, not where it is coded in the background, so the count is the same every run)."""
        self._measured_bits += 8 * len(base.image)
        self._pictures_measured += 1
        self._sent_last = base.frame_number

    def close(self) -> None:
        if self._encoder is not None:
            self._encoder.close()
