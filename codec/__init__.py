"""facecodec: a model-based face video codec after Akyuz (1995).

Conventions held everywhere in the package:

* Points are float64 arrays shaped (M, 2) holding (x, y) in pixels of the frame.
* Image planes are (H, W) uint8 arrays; a frame is a :class:`codec.frame.Frame` of Y, U, V planes
  in 4:2:0.
* Angles are in radians.
* Equation numbers in comments and docstrings are those of the thesis ("eq. 2.14").
"""

__version__ = "0.1.0"

from codec.decoder import Decoder, decode  # noqa: E402
from codec.encoder import encode  # noqa: E402
from codec.errors import BitstreamError, CodecError, Y4MError  # noqa: E402
from codec.files.y4m import Y4MReader, Y4MWriter  # noqa: E402
from codec.frame import Frame, StreamInfo  # noqa: E402

__all__ = [
    "encode",
    "decode",
    "Decoder",
    "Frame",
    "StreamInfo",
    "Y4MReader",
    "Y4MWriter",
    "CodecError",
    "Y4MError",
    "BitstreamError",
]
