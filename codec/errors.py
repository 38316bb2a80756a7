"""Exception types a user of the codec can cause.

Every error that bad input can trigger (a file that is not Y4M, a damaged .fcb, an unsupported
format, a clip with no face) is raised as a subclass of :class:`CodecError`.  The command-line
tools turn these into one line on stderr and exit status 2; anything else is a bug.
"""


class CodecError(Exception):
    """Base class of every error the codec raises for bad input."""


class Y4MError(CodecError):
    """The input is not a YUV4MPEG2 stream this codec accepts."""


class BitstreamError(CodecError):
    """A .fcb stream is malformed, damaged, truncated or of an unsupported version."""


class AnalysisError(CodecError):
    """The encoder could not analyse the input (no face found, tracking impossible, bad points)."""


class ModelError(CodecError):
    """A face model or weights file is missing or malformed."""


class CodecWarning(UserWarning):
    """Input accepted with a change the user should know of (converted, dropped, concealed)."""


class DecodeWarning(CodecWarning):
    """A damaged, missing or unexpected packet was concealed or skipped while decoding."""
