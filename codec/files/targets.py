"""Where an output path leads, and whether an output would overwrite an input.

A regular file (or a name not yet taken) is written as a temporary file beside it and renamed
over it when complete; a symbolic link is followed, so its target is the file replaced and the
link stays.  Anything else is written straight through, since renaming over it would replace
it: a FIFO (its reader gets the data), a device such as ``/dev/null``, and a path reached
through a process's descriptors (``/dev/stdout``, ``/dev/fd/N``, ``/proc/self/fd/N``).  A
directory, or a name ending in ``/``, is refused.
"""

from __future__ import annotations

import errno
import os
import stat
from dataclasses import dataclass
from typing import Iterable

from codec.errors import CodecError

#: How many symbolic links a path may pass through, as Linux's own limit (MAXSYMLINKS, 40).
MAX_LINKS = 40
#: Where the kernel shows open descriptors as links (``/dev/fd`` and ``/dev/stdout`` lead here).
DESCRIPTOR_ROOT = "/proc/"


@dataclass(frozen=True)
class OutputTarget:
    """An output path and how to write it.

    ``replace`` is the regular file to write atomically (symbolic links followed), or None for
    a target written straight through (``-``, a FIFO, a device, a descriptor path).
    """

    name: str
    replace: str | None


def _cannot_write(name: str, code: int) -> CodecError:
    return CodecError(f"{name}: cannot write: {os.strerror(code)}")


def _through_descriptor(path: str) -> bool:
    """Whether ``path``, or a link on its way, lies in the kernel's folder of descriptors."""
    current = os.path.abspath(path)
    for _ in range(MAX_LINKS):
        if os.path.realpath(os.path.dirname(current)).startswith(DESCRIPTOR_ROOT):
            return True
        if not os.path.islink(current):
            return False
        current = os.path.join(os.path.dirname(current), os.readlink(current))
    return False  # a loop: opening the path will say so


def output_target(path: str | os.PathLike) -> OutputTarget:
    """How to write ``path`` (``-`` is standard output); a directory raises :class:`CodecError`."""
    name = os.fspath(path)
    if name == "-":
        return OutputTarget(name, None)
    if name.endswith(os.sep):
        raise _cannot_write(name, errno.EISDIR)
    try:
        mode = os.stat(name).st_mode
    except FileNotFoundError:
        mode = None  # a new file, perhaps behind a dangling link: created where the link points
    except OSError as exc:
        raise _cannot_write(name, exc.errno) from None
    if mode is not None and stat.S_ISDIR(mode):
        raise _cannot_write(name, errno.EISDIR)
    if (mode is not None and not stat.S_ISREG(mode)) or _through_descriptor(name):
        return OutputTarget(name, None)
    return OutputTarget(name, os.path.realpath(name))


def _regular_file_id(path: str | os.PathLike, descriptor: int) -> tuple[int, int] | None:
    """(device, inode) of the regular file ``path`` names (``-``: the given descriptor), else None."""
    try:
        info = os.fstat(descriptor) if os.fspath(path) == "-" else os.stat(path)
    except OSError:
        return None
    return (info.st_dev, info.st_ino) if stat.S_ISREG(info.st_mode) else None


def refuse_input_as_output(inputs: Iterable[str | os.PathLike | None],
                           outputs: Iterable[str | os.PathLike | None]) -> None:
    """Raise :class:`CodecError` when an output is one of the inputs (the same file, by inode).

    ``-`` stands for standard input among the inputs and standard output among the outputs, so
    ``fc-encode - x.fcb < x.fcb`` is caught too.  Only regular files count: a FIFO or device
    cannot be overwritten.  None entries (options not given) are skipped.
    """
    seen = {}
    for source in inputs:
        if source is not None:
            seen.setdefault(_regular_file_id(source, 0), os.fspath(source))
    seen.pop(None, None)
    for output in outputs:
        if output is None:
            continue
        source, name = seen.get(_regular_file_id(output, 1)), os.fspath(output)
        if source is not None:
            also = "" if source == name else f" {source}"
            raise CodecError(f"{name}: is the input{also} (the same file); refusing to overwrite it")
