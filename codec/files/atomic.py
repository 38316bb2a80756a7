"""Inputs by path, ``-`` or stream; output files that appear only when complete."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from typing import BinaryIO, Iterator

from codec.errors import CodecError


def open_input(source: str | os.PathLike | BinaryIO, error: type[CodecError]) -> tuple[str, BinaryIO, bool]:
    """(name, binary stream, whether the caller must close it) for a path, ``-`` (stdin) or an
    open binary stream; a path that cannot be opened raises ``error``."""
    if not isinstance(source, (str, os.PathLike)):
        return getattr(source, "name", "<stream>"), source, False
    if str(source) == "-":
        return "<stdin>", sys.stdin.buffer, False
    try:
        return str(source), open(source, "rb"), True
    except OSError as exc:
        raise error(f"{source}: cannot open: {exc.strerror}") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Open ``path`` for writing so that it appears only if the block completes.

    Data goes to a temporary file in the same folder, renamed over ``path`` at the end; on any
    exception the temporary file is removed and ``path`` is left as it was.  ``-`` yields
    standard output (which cannot be taken back).
    """
    if str(path) == "-":
        yield sys.stdout.buffer
        sys.stdout.buffer.flush()
        return
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix="." + os.path.basename(path) + ".", suffix=".tmp")
    except OSError as exc:
        raise CodecError(f"{path}: cannot write: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as stream:
            yield stream
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the permissions open() would
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
