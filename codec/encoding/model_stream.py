"""Writing the packets of a MODEL stream from measured parameters: :class:`ModelStreamEncoder`.

The encoder's loop (:mod:`codec.encoding.loop`) drives it frame by frame, and so do
``fc-synth`` and the conformance generator with known parameters.  It sends the keyframes
(picture and fit), chooses each frame's pose levels by synthesis when asked
(:mod:`codec.encoding.pose_search`), and holds the frames between two that carry levels until the
second is coded (spec §5.1: the decoder interpolates them).  Where the pictures come from is a
strategy: model mode's :class:`KeyframePictures` (one AV1 intra picture a keyframe), or
appearance mode's :class:`codec.encoding.appearance.AppearanceLayer`, whose base pictures the face
model animates between.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor, wait

import numpy as np

from codec.bitstream.packets import Keyframe, StreamHeader
from codec.bitstream.params import INTERPOLATED, Quantiser, encode_fit, interpolated, quantised_fit
from codec.bitstream.picture import decode_keyframe
from codec.bitstream.syntax import ImageCodec, Mode
from codec.bitstream.writer import FcbWriter
from codec.encoding.config import DEFAULT_INTRA_PERIOD
from codec.encoding.param_coding import ParamEncoder
from codec.encoding.pictures import DEFAULT_QUALITY, encode_keyframe
from codec.encoding.pose_search import PoseRefiner
from codec.face.fit import KeyframeFit
from codec.face.model import FaceModel
from codec.frame import Frame, StreamInfo
from codec.synthesis.animator import FaceAnimator

__all__ = ["KeyframePictures", "ModelStreamEncoder", "model_header_fields"]


def model_header_fields(model: FaceModel, quantiser: Quantiser) -> dict:
    """The HEADER fields that name the face model and the quantiser of a MODEL stream."""
    return {
        "model_id": model.model_id,
        "model_hash": bytes.fromhex(model.content_hash)[:8],
        "angle_step_urad": quantiser.angle_step_urad,
        "translation_step_mpx": quantiser.translation_step_mpx,
        "contour_step_mpx": quantiser.contour_step_mpx,
    }


class KeyframePictures:
    """The pictures of model and freeze streams: each keyframe one AV1 intra picture at
    ``quality`` (1-100), and nothing between keyframes.

    The picture strategy's interface, which :class:`codec.encoding.appearance.AppearanceLayer`
    shares: :meth:`key` codes a keyframe's picture; :meth:`due` says whether a frame gets a base
    picture (never here), which ``picture`` then codes and ``sent`` counts once written;
    ``refreshes_scene`` says whether a changed scene needs a new scene keyframe (here it does:
    nothing else brings it), ``follows_mesh`` whether base pictures are texture-mapped from the
    decoder's mesh of their own frame, ``wants_key`` whether the strategy asks for a keyframe of
    its own (here never).
    """

    image_codec = ImageCodec.AV1
    refreshes_scene = True
    follows_mesh = False

    def __init__(self, quality: int = DEFAULT_QUALITY):
        self.quality = quality
        self.pictures = 0  # base pictures sent: none

    def key(self, number: int, frame: Frame, decoded: bool, spent_bytes: int = 0) -> tuple[bytes, Frame | None]:
        """The keyframe picture of ``frame``, and, if ``decoded``, what the decoder will show."""
        picture = encode_keyframe(frame, self.quality)
        return picture, decode_keyframe(picture, frame.y.shape[1], frame.y.shape[0]) if decoded else None

    def wants_key(self, number: int, spent_bytes: int) -> bool:
        return False

    def affords_key(self, number: int, spent_bytes: int) -> bool:
        return True

    def due(self, number: int, spent_bytes: int) -> bool:
        return False

    def close(self) -> None:
        pass


class ModelStreamEncoder:
    """Writes the packets of a MODEL stream from measured parameters.

    The tracker-driven :func:`encode` uses it, and so does ``fc-synth`` to encode a synthetic
    sequence from its ground truth.  ``keyframe`` returns the fit as the decoder will see it,
    which is what the contour coefficients must be measured against.

    With a ``level_interval`` k over 1, only every k-th frame of a group and its last carry
    levels (spec §5.1): the frames between wait until the next of them is coded and are then
    given the levels the decoder will interpolate.  ``on_levels(number, pose, coeffs)`` is
    called for each frame, in order, once its reconstructed pose and coefficients are known;
    with a pose search, :meth:`take_face_errors` gives those frames' synthesis errors (the
    search measures the interpolated ones too, as the decoder will show them).  Call
    :meth:`finish` before the writer's ``end``.  ``pictures`` is the picture strategy (default:
    :class:`KeyframePictures` at ``keyframe_quality``); one that ``follows_mesh`` needs k = 1 (a
    base picture is animated from its own frame's mesh).  The intra period counts frames that carry
    levels: ``intra_period // k`` of them, so that intra frames are at most ``intra_period``
    frames apart.
    """

    def __init__(self, writer: FcbWriter, info: StreamInfo, model: FaceModel, quantiser: Quantiser,
                 keyframe_quality: int = DEFAULT_QUALITY, intra_period: int = DEFAULT_INTRA_PERIOD,
                 hysteresis: float = 0.0, search_rounds: int | None = None,
                 pictures=None, level_interval: int = 1, on_levels=None):
        self.pictures = KeyframePictures(keyframe_quality) if pictures is None else pictures
        if self.pictures.follows_mesh and level_interval != 1:
            raise ValueError("the appearance channel needs levels on every frame (level interval 1)")
        self.writer, self.model = writer, model
        self.chroma, self.search_rounds = info.chroma, search_rounds
        self.level_interval, self.on_levels = level_interval, on_levels
        self._face_errors: list[float | None] = []
        self._pending: list[tuple[int, np.ndarray, np.ndarray, Frame | None, bool]] = []
        self.params = ParamEncoder(quantiser, max(1, intra_period // level_interval), hysteresis)
        self.refiner: PoseRefiner | None = None
        #: The decoder's synthesis, frame by frame (appearance channel): the mesh of each frame
        #: is where a base picture is texture-mapped from.
        self.animator: FaceAnimator | None = None
        #: The base picture being coded on its own thread, and the mesh it is mapped from: taken
        #: in (:meth:`_take_base`) before anything needs the picture or the stream's bytes, so
        #: SVT-AV1 codes it while the tracker measures the next frame.
        self._base_job: tuple[Future, np.ndarray] | None = None
        self._coding: ThreadPoolExecutor | None = None  # the thread that codes them, made on first use
        writer.header(StreamHeader.for_stream(info, Mode.MODEL, level_interval=level_interval,
                                              **model_header_fields(model, quantiser)))

    def _picture(self, number: int, frame: Frame, decoded: bool, fit: bytes = b"") -> Frame | None:
        """Write a KEYFRAME of ``frame`` with ``fit``; returns the picture the decoder will show
        if ``decoded`` (the strategy may return it anyway)."""
        picture, shown = self.pictures.key(number, frame, decoded, self.writer.total_bytes)
        self.writer.keyframe(Keyframe(number, picture, fit, self.pictures.image_codec))
        return shown

    def take_face_errors(self) -> list[float | None]:
        """The face-region synthesis errors (:meth:`PoseRefiner.choose`) of the frames given
        levels since the last call, in frame order; none without a pose search."""
        errors, self._face_errors = self._face_errors, []
        return errors

    def _take_base(self) -> None:
        """Write the base picture coded in the background, and texture the mesh with it."""
        if self._base_job is None:
            return
        job, vertices = self._base_job
        self._base_job = None
        base, shown = job.result()
        self.writer.base(base)
        self.pictures.sent(base)
        self.animator.retexture(shown, vertices)
        if self.refiner is not None:
            self.refiner.retexture()

    def close(self) -> None:
        """Close the picture strategy, once a base picture still being coded is done (an encode
        stopped by an error or a signal must not free SVT-AV1 under it)."""
        if self._base_job is not None:
            wait([self._base_job[0]])
            self._base_job = None
        if self._coding is not None:
            self._coding.shutdown()
        self.pictures.close()

    def keyframe(self, number: int, frame: Frame, fit: KeyframeFit) -> KeyframeFit:
        self.finish()
        self._face_errors = []  # measured against the keyframe before
        fit = quantised_fit(fit)
        texture = self._picture(number, frame, self.search_rounds is not None, encode_fit(fit))
        self.params.force_intra()
        self.animator = self.refiner = None
        if texture is not None:  # the decoder's texture and mesh, from what it receives
            self.animator = FaceAnimator(texture, self.model, fit, self.chroma)
        if self.search_rounds is not None:
            # the search runs on the frames that carry levels: the moves of the frames between are theirs
            self.refiner = PoseRefiner(self.animator, self.params.quantiser.pose_steps,
                                       self.search_rounds * self.level_interval)
        return fit

    def scene_keyframe(self, number: int, frame: Frame) -> Frame:
        """Send ``frame`` as a scene keyframe (an empty fit, spec §4.3); returns the picture as
        the decoder will show it."""
        self.finish()
        shown = self._picture(number, frame, True)
        self.animator = self.refiner = None
        return shown

    def affords_keyframe(self, number: int) -> bool:
        """Whether the picture strategy lets a re-fit's keyframe come at frame ``number``."""
        return self.pictures.affords_key(number, self.writer.total_bytes)

    def wants_keyframe(self, number: int) -> bool:
        """Whether the picture strategy asks for frame ``number`` to be a keyframe (to begin its
        base layer again at another quality)."""
        return self.pictures.wants_key(number, self.writer.total_bytes)

    @property
    def refreshes_scene(self) -> bool:
        """Whether a changed scene needs a new scene keyframe: no base pictures keep it up to
        date, so scene keyframes are needed beyond where a face comes or goes."""
        return self.pictures.refreshes_scene

    def scene_frame(self, number: int, frame: Frame) -> None:
        """Code a frame after a scene keyframe: no parameters, the decoder shows the scene (the
        latest base picture, where the strategy sends them)."""
        self._take_base()
        if self.pictures.due(number, self.writer.total_bytes):
            base = self.pictures.picture(number, frame)[0]
            self.writer.base(base)
            self.pictures.sent(base)
        self.writer.frame(number)

    def frame(self, number: int, pose: np.ndarray, coeffs: np.ndarray, source: Frame | None = None,
              held: bool = False) -> None:
        """Code one frame, or hold it until the next frame that carries levels.

        With a pose search (``search_rounds``) and the ``source`` frame, the pose levels are
        chosen by rendering (:class:`codec.encoding.pose_search.PoseRefiner`), starting from ``pose``.
        ``held``: the tracker has lost the face, and ``pose`` and ``coeffs`` are its last good
        measurement: the last frame's levels are coded again, not searched for, so the mesh
        stays where it was (a search would move it after whatever fills the face's box, and
        warp the base pictures with it).
        """
        position = self.writer.group_length + len(self._pending)
        self._pending.append((number, pose, coeffs, source, held))
        if (position % self.level_interval == self.level_interval - 1
                or position == self.writer.frames_per_packet - 1):
            self.finish()

    def finish(self) -> None:
        """Code the held frames, the last of them with levels (before a keyframe and at the end:
        the writer then closes the group there)."""
        self._take_base()
        if not self._pending:
            return
        *between, (number, pose, coeffs, source, held) = self._pending
        self._pending = []
        refiner = self.refiner if source is not None else None
        coded_error = None
        if held:
            q_pose, q_coef = self.params.previous_levels
        else:
            q_coef = self.params.coeff_levels(coeffs)
            q_pose = self.params.pose_levels(pose)
            if refiner is not None:
                _, coeffs_hat = self.params.quantiser.dequantise(q_pose, q_coef)
                q_pose, coded_error = refiner.choose(source, refiner.animator.targets(coeffs_hat), q_pose,
                                                     self.params.previous_levels[0])
        before = self.params.previous_levels
        data, pose_hat, coeffs_hat = self.params.encode_levels(q_pose, q_coef)
        steps = len(between) + 1
        for (waiting, _, _, seen, _), p, c in zip(between, interpolated(before[0], q_pose, steps),
                                                 interpolated(before[1], q_coef, steps)):
            waiting_pose, waiting_coeffs = self.params.quantiser.dequantise(p, c)
            if refiner is not None and seen is not None:
                self._face_errors.append(refiner.measure(seen, refiner.animator.targets(waiting_coeffs), p))
            self._write(waiting, INTERPOLATED, waiting_pose, waiting_coeffs, None)
        if refiner is not None:
            self._face_errors.append(coded_error)
        self._write(number, data, pose_hat, coeffs_hat, source)

    def _write(self, number: int, data, pose_hat: np.ndarray, coeffs_hat: np.ndarray, source: Frame | None) -> None:
        """Hand a frame with its reconstructed parameters to the writer (and its base picture,
        when one is due)."""
        if self.pictures.follows_mesh:
            vertices = self.animator.vertices(pose_hat, coeffs_hat)  # as the decoder moves its mesh
            if source is not None and self.pictures.due(number, self.writer.total_bytes):
                if self._coding is None:
                    self._coding = ThreadPoolExecutor(max_workers=1, thread_name_prefix="base-layer")
                self._base_job = self._coding.submit(self.pictures.picture, number, source), vertices
                if self.writer.closes_group(number):  # its BASE packet goes before this FRAME packet
                    self._take_base()
        self.writer.frame(number, data)
        if self.on_levels is not None:
            self.on_levels(number, pose_hat, coeffs_hat)
