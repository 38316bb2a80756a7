"""The encoder's side of the appearance channel: when to send a base picture, and at what rate.

The face model animates one picture well for a fraction of a second: the geometry follows the
head, but the eyes, mouth and shading stay those of the picture (docs/appearance.md).  The
appearance channel refreshes the picture: base pictures, the frames of a
low-delay AV1 sequence (:class:`codec.encoding.pictures.BaseLayerEncoder`), every ``interval`` frames, and the face
model animates the latest one in between.

Rate control (``fc-encode --rate``) splits the target between the parameters (pose and contours
every frame, whose rate barely depends on the target) and the base layer, and chooses the base
frame rate so that each base picture gets at least :data:`MIN_BITS_PER_PIXEL`: below that an AV1
picture is too coarse to be worth its framing, and the face model carries the frames between two
pictures further instead.  The base layer's constant-bit-rate control holds its share, and a
budget line over the whole stream holds the total: a base picture waits while the stream's
bytes are past ``target x elapsed time`` (:meth:`AppearanceLayer.due`), so keyframes, which
the base layer's control does not see in full, are paid for by later pictures, over
KEYFRAME_LOAN_S.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from codec.bitstream.packets import BasePicture
from codec.bitstream.picture import PictureDecoder, half_size
from codec.bitstream.syntax import RECOVERY_POINT, SEQUENCE_MODULUS, ImageCodec
from codec.encoding.pictures import MAX_BASE_BIT_RATE, MIN_RATE_CONTROLLED_SIDE, BaseLayerEncoder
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
#: Fewest bits per second the base layer is given (SVT-AV1 needs a positive rate).
MIN_BASE_RATE = 1000
#: The base layer's rate control is asked for this much more than its share: the budget line
#: of :meth:`AppearanceLayer.due` caps the total, so the layer should aim a little high rather
#: than leave the budget unspent (SVT-AV1's control lands 2-9 % under its rate).
BASE_RATE_HEADROOM = 1.1
#: Seconds over which the budget line lends a keyframe's bits: the stream may run that far
#: ahead of ``target x time`` after a keyframe and must be back on the line by then, so the
#: keyframe does not hold back the next base pictures for a second or more.  Every keyframe's
#: bits are lent, a face's or a scene's.
KEYFRAME_LOAN_S = 2.0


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


def plan_rate(target: float, width: int, height: int, fps: float) -> RatePlan:
    """The interval, base-layer rate and picture size for a total of ``target`` bits per second.

    The parameters take PARAM_BITS_PER_FRAME a frame; the rest goes to base pictures, as many a
    second as give each MIN_PICTURE_BITS (at least one every
    MAX_BASE_INTERVAL_S, at most one every MIN_BASE_INTERVAL_S), at half size below
    HALF_SIZE_BELOW_BITS_PER_FRAME (the frame allowing it, and the half-size picture still large
    enough for the base layer's rate control).
    """
    base = max(MIN_BASE_RATE, target - PARAM_BITS_PER_FRAME * fps)
    longest = max(1, round(MAX_BASE_INTERVAL_S * fps))
    shortest = max(1, round(MIN_BASE_INTERVAL_S * fps))
    interval = min(longest, max(shortest, math.ceil(fps * (MIN_PICTURE_BITS + BASE_FRAMING_BITS) / base)))
    half = (target < HALF_SIZE_BELOW_BITS_PER_FRAME * fps and half_size(width, height) is not None
            and min(half_size(width, height)) >= MIN_RATE_CONTROLLED_SIDE)
    pictures = base - BASE_FRAMING_BITS * fps / interval
    return RatePlan(interval, int(min(MAX_BASE_BIT_RATE, max(MIN_BASE_RATE, BASE_RATE_HEADROOM * pictures))), half)


class AppearanceLayer:
    """Codes the base pictures of one stream and knows what the decoder makes of them: the
    picture strategy of appearance mode (:class:`codec.encoding.model_stream.KeyframePictures`
    has the interface).

    Every KEYFRAME picture starts a sequence (:meth:`key`); :meth:`due` says whether a frame
    gets a base picture; :meth:`picture` codes it as the sequence's next frame and returns the
    BASE packet with the decoded picture the decoder will show.  ``target`` is the stream's
    total in bits per second.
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
        self._encoder: BaseLayerEncoder | None = None  # one for each keyframe's sequence
        self.image_codec = ImageCodec.AV1_HALF if plan.half else ImageCodec.AV1
        self._decoder: PictureDecoder | None = None
        self._key: tuple[Frame, bytes] | None = None  # the keyframe's source and picture
        self._sequence = 0
        self._last = -plan.interval
        self._recovered = 0  # the frame of the last recovery point or keyframe
        self.pictures = 0  # base pictures sent
        self._loan, self._loan_from = 0.0, 0  # bits of the last keyframe lent by the budget line, its frame

    def _new_encoder(self) -> BaseLayerEncoder:
        return BaseLayerEncoder(self.width, self.height, self.plan.base_frame_rate(self.fps), self.plan.base_rate,
                                self.plan.half)

    def key(self, number: int, frame: Frame, decoded: bool = True) -> tuple[bytes, Frame]:
        """A KEYFRAME picture for frame ``number``: an AV1 key frame that starts a new sequence;
        returns its bytes and the decoded picture (always: the sequence's decoder needs it).
        With recovery points every sequence has an encoder of its own, so that a recovery point
        can code the keyframe again to the same bytes; without, the rate control goes on across
        keyframes."""
        if self._encoder is None or self.recovery_s is not None:
            self.close()
            self._encoder = self._new_encoder()
        data = self._encoder.encode(frame, key=True)
        self._key = frame, data
        self._sequence, self._last, self._recovered = 0, number, number
        self._loan, self._loan_from = 8 * len(data), number
        return data, self._begin_decoding(data)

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
        the end of this frame): the total passes the line by at most one picture."""
        if self._decoder is None or number - self._last < self.plan.interval:
            return False
        elapsed = (number + 1) / self.fps
        loan = self._loan * max(0.0, 1.0 - (number - self._loan_from + 1) / self.fps / KEYFRAME_LOAN_S)
        return 8 * spent_bytes <= self.target * elapsed + loan

    def picture(self, number: int, frame: Frame) -> tuple[BasePicture, Frame]:
        """Frame ``number`` as the sequence's next picture: the BASE packet and the picture the
        decoder will show.  A recovery point (spec §4.4) when the last one, or the keyframe, is
        ``recovery_s`` or more behind."""
        recovery = (self.recovery_s is not None and self._sequence > 0
                    and number - self._recovered >= self.recovery_s * self.fps)
        if recovery:
            self._restart()
            self._recovered = number
        data = self._encoder.encode(frame)
        self._sequence, self._last = self._sequence + 1, number
        self.pictures += 1
        sequence = self._sequence % SEQUENCE_MODULUS | (RECOVERY_POINT if recovery else 0)
        return BasePicture(number, sequence, data), self._decoder.decode(data)

    def close(self) -> None:
        if self._encoder is not None:
            self._encoder.close()
