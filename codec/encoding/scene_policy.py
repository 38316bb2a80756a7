"""The encoder's scene coding policy: when a MODEL stream codes the scene instead of a face.

Without a face to animate, the encoder sends *scene keyframes* (a KEYFRAME with an empty fit,
spec §4.3): the decoder shows the picture as it is, and the FRAME packets after it carry no
parameters.  :class:`ScenePolicy` decides three things, each from the frame rate so that the
rules hold in seconds, not frames:

* when to look for a face again (the face initialisation is slow: about 240 ms a CIF frame);
* when the scene has changed enough to send a new scene keyframe: the decoded keyframe's luma
  PSNR against the current frame has fallen REFRESH_DB below its PSNR against the first frame
  after it (the picture's own noise: its coding error plus the frame-to-frame noise of a still
  scene), with hysteresis in time (no refresh sooner than MIN_REFRESH_SECONDS after the last
  keyframe), so a person walking through the room refreshes it about once a second and a
  still room never;
* when a lost face is gone: the tracker has stayed lost, and the face initialisation found
  nothing, for LOST_SECONDS; or at once where the last render was already off the face
  (:attr:`codec.encoding.refit.SynthesisErrorWatch.off`: a person who bows or turns away).
"""

from __future__ import annotations

from codec.frame import Frame
from codec.metrics import psnr

#: How far (dB) the decoded scene keyframe's luma PSNR against the current frame may fall below
#: its PSNR against the first frame after it before the scene is re-sent: 6 dB is four times the
#: power of the picture's own noise, which that first frame measures (coding error and sensor
#: noise together, so a still room is not refreshed at any keyframe quality).
REFRESH_DB = 6.0
#: Least time between a scene keyframe and the next, seconds: the hysteresis that keeps a moving
#: scene from making every frame a keyframe (a CIF scene keyframe is about 1.3 kB at the
#: default quality, so this bounds scene coding to about 10 kbit/s while the scene moves).
MIN_REFRESH_SECONDS = 1.0
#: How often scene coding looks for a face, seconds: with the initialisation's 240 ms a CIF
#: frame, every 0.25 s costs 32 ms a frame at 30 fps while the scene is coded (the CIF speed
#: target leaves 40), and a face that appears is coded within a quarter of a second.
FACE_CHECK_SECONDS = 0.25
#: How long a lost face, not found again, is tracked on before the encoder switches to scene
#: coding, seconds: long enough that a blink or one bad frame does not send a keyframe.
LOST_SECONDS = 0.3


def seconds_to_frames(seconds: float, fps: float) -> int:
    """``seconds`` at ``fps`` as a whole number of frames, at least 1."""
    return max(1, round(seconds * fps))


class ScenePolicy:
    """The scene coding decisions of one encode at ``fps`` frames per second (module docstring)."""

    def __init__(self, fps: float):
        self.refresh_frames = seconds_to_frames(MIN_REFRESH_SECONDS, fps)
        self.check_frames = seconds_to_frames(FACE_CHECK_SECONDS, fps)
        self.lost_frames = seconds_to_frames(LOST_SECONDS, fps)
        self._picture: Frame | None = None
        self._own_psnr: float | None = None
        self._since = 0

    def keyframe(self, number: int, decoded: Frame) -> None:
        """A scene keyframe was sent at frame ``number``: ``decoded`` is what the decoder shows."""
        self._picture, self._since, self._own_psnr = decoded, number, None

    def face_check_due(self, number: int) -> bool:
        """Whether to run the face initialisation on frame ``number`` of scene coding."""
        return (number - self._since) % self.check_frames == 0

    def stale(self, number: int, frame: Frame) -> bool:
        """Whether frame ``number`` needs a new scene keyframe (REFRESH_DB, MIN_REFRESH_SECONDS).
        Call it for every frame after the keyframe: the first one measures the picture's noise."""
        if self._picture is None:
            return False
        error = psnr(self._picture.y, frame.y)
        if self._own_psnr is None:
            self._own_psnr = error
            return False
        return number - self._since >= self.refresh_frames and error < self._own_psnr - REFRESH_DB
