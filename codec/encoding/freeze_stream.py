"""Writing a FREEZE stream: one keyframe picture that every frame repeats (the baseline every
other mode is measured against).

:class:`FreezeStreamEncoder` is the coder of the encoder's loop (:mod:`codec.encoding.loop`)
for a stream that codes only the scene: it never looks for a face and never refreshes the
scene, so its one scene keyframe is the first frame and every FRAME packet carries no
parameters.
"""

from __future__ import annotations

from codec.bitstream.packets import Keyframe, StreamHeader
from codec.bitstream.syntax import Mode
from codec.bitstream.writer import FcbWriter
from codec.encoding.model_stream import KeyframePictures
from codec.frame import Frame, StreamInfo

__all__ = ["FreezeStreamEncoder"]


class FreezeStreamEncoder:
    """The scene-only coder of a FREEZE stream, with keyframe pictures at ``keyframe_quality``."""

    refreshes_scene = False

    def __init__(self, writer: FcbWriter, info: StreamInfo, keyframe_quality: int):
        self.writer, self.pictures = writer, KeyframePictures(keyframe_quality)
        writer.header(StreamHeader.for_stream(info, Mode.FREEZE))

    def scene_keyframe(self, number: int, frame: Frame) -> Frame:
        """Send ``frame`` as the keyframe; returns the picture as the decoder will show it."""
        picture, shown = self.pictures.key(number, frame, True)
        self.writer.keyframe(Keyframe(number, picture))
        return shown

    def scene_frame(self, number: int, frame: Frame) -> None:
        self.writer.frame(number)

    def finish(self) -> None:
        pass
