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


class DoubtfulFitError(AnalysisError):
    """A face was found, but its fit is doubtful (a blurred or moving face); a later frame may
    give a better one."""


class FewerFacesError(AnalysisError):
    """Faces were found, but fewer than the index asked for (``--face N``)."""


class ModelError(CodecError):
    """A face model or weights file is missing or malformed."""


class CodecWarning(UserWarning):
    """Input accepted with a change the user should know of (converted, dropped, concealed)."""


class DecodeWarning(CodecWarning):
    """A damaged, missing or unexpected packet was concealed or skipped while decoding."""


#: Longest header value quoted whole in an error: any valid one fits ("4294967295:4294967295").
MAX_QUOTED = 24


def quoted(value: str) -> str:
    """``value`` for an error message, cut after :data:`MAX_QUOTED` characters (a header line
    may hold 4,096)."""
    if len(value) <= MAX_QUOTED:
        return value
    return f"{value[:MAX_QUOTED]}... ({len(value)} characters)"
