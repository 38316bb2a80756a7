"""Inputs by path, ``-`` or stream; output files that appear only when complete, all together.

:class:`OutputFiles` opens a command's outputs: each regular file is written to a temporary
file beside it (``.NAME.XXXXXXXX.tmp``), and only when the block completes are they all
closed and renamed into place; on any exception — a full disk, a bad input, a stopping signal
(:mod:`codec.files.interrupts`) — the temporary files are removed and the outputs are left as
they were.  What :func:`codec.files.targets.output_target` says cannot be renamed over (``-``, a
FIFO, a device) is written straight through.  An operating-system error on an output becomes a
:class:`CodecError` naming it; a closed pipe stays a :class:`BrokenPipeError`, for the caller to
end quietly as other tools do.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from dataclasses import dataclass
from typing import BinaryIO, Iterator

from codec.errors import CodecError
from codec.files.interrupts import stop_signals_held
from codec.files.targets import OutputTarget, output_target

#: The name standard output goes by in messages.
STDOUT_NAME = "<stdout>"


def open_input(source: str | os.PathLike | BinaryIO, error: type[CodecError]) -> tuple[str, BinaryIO, bool]:
    """(name, binary stream, whether the caller must close it) for a path, ``-`` (stdin) or an
    open binary stream; a path that cannot be opened, or a closed stdin, raises ``error``."""
    if not isinstance(source, (str, os.PathLike)):
        return getattr(source, "name", "<stream>"), source, False
    if str(source) == "-":
        if sys.stdin is None:
            raise error("<stdin>: cannot read: standard input is closed")
        return "<stdin>", sys.stdin.buffer, False
    try:
        return str(source), open(source, "rb"), True
    except OSError as exc:
        raise error(f"{source}: cannot open: {exc.strerror}") from None


class InputFile:
    """Base of the readers: ``name`` and the binary ``stream`` of a path, ``-`` or an open stream
    (see :func:`open_input`), closed on :meth:`close` or at the end of a ``with`` block only when
    the reader opened it itself."""

    def __init__(self, source: str | os.PathLike | BinaryIO, error: type[CodecError]):
        self.name, self._stream, self._owns = open_input(source, error)

    def close(self) -> None:
        if self._owns:
            self._stream.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_stdout() -> None:
    """Raise :class:`CodecError` when standard output is closed (``>&-``).

    Python then sets ``sys.stdout`` to None, and ``print`` writes nowhere without a word.
    """
    if sys.stdout is None:
        raise CodecError(f"{STDOUT_NAME}: cannot write: standard output is closed")


@contextlib.contextmanager
def write_errors_named(name: str) -> Iterator[None]:
    """Turn an operating-system error (other than a closed pipe) into a CodecError naming ``name``."""
    try:
        yield
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise CodecError(f"{name}: cannot write: {exc.strerror or exc}") from None


class _NamedSink(io.RawIOBase):
    """A binary output whose operating-system errors name it; closes ``target`` if ``owned``."""

    def __init__(self, name: str, target: BinaryIO, owned: bool):
        super().__init__()
        self.name, self._target, self._owned = name, target, owned

    def writable(self) -> bool:
        return True

    def write(self, data) -> int:
        with write_errors_named(self.name):
            return self._target.write(data)

    def close(self) -> None:
        if self.closed:
            return
        try:
            with write_errors_named(self.name):
                self._target.flush()
                if self._owned:
                    self._target.close()
        finally:
            super().close()


@dataclass
class _Output:
    name: str
    stream: io.IOBase  # what the caller writes to, over ``sink``; closing it flushes and closes both
    sink: _NamedSink
    temporary: str | None  # renamed over ``final`` when all is done
    final: str | None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _permissions(path: str) -> int:
    """Those ``open()`` would leave: a replaced file's own, else 0666 less the umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except FileNotFoundError:
        return 0o666 & ~_umask()


class OutputFiles:
    """A command's output files, which appear together and only if the block completes.

    >>> with OutputFiles() as outputs:      # doctest: +SKIP
    ...     stream = outputs.open("out.fcb")
    ...     trace = outputs.open("out.jsonl", encoding="utf-8")

    Naming one file twice (``--trace`` equal to the output, say) raises :class:`CodecError`.
    """

    def __init__(self) -> None:
        self._outputs: list[_Output] = []
        self._claimed: dict[str, str] = {}  # resolved path (or "-") -> the name it was given as

    def open(self, path: str | os.PathLike, encoding: str | None = None) -> io.IOBase:
        """A buffered binary stream for ``path`` (``-``: standard output), or text with ``encoding``."""
        target = output_target(path)
        self._claim(target)
        # A temporary file is recorded as soon as it exists, so that a signal cannot orphan it; a
        # FIFO's open waits for its reader, and a signal must be able to end that wait.
        with stop_signals_held() if target.replace is not None else contextlib.nullcontext():
            sink, temporary = self._sink(target)
            stream = io.BufferedWriter(sink)
            if encoding is not None:
                stream = io.TextIOWrapper(stream, encoding=encoding)
            self._outputs.append(_Output(target.name, stream, sink, temporary, target.replace))
        return stream

    def _claim(self, target: OutputTarget) -> None:
        key = target.replace or (target.name if target.name == "-" else None)
        if key is None:
            return  # a FIFO or device may well take several outputs (/dev/null)
        if key in self._claimed:
            other = self._claimed[key]
            also = "" if other == target.name else f" (also as {other})"
            raise CodecError(f"{target.name}: given for two outputs{also}; give each its own file")
        self._claimed[key] = target.name

    @staticmethod
    def _sink(target: OutputTarget) -> tuple[_NamedSink, str | None]:
        if target.name == "-":
            check_stdout()
            return _NamedSink(STDOUT_NAME, sys.stdout.buffer, owned=False), None
        with write_errors_named(target.name):
            if target.replace is None:
                return _NamedSink(target.name, open(target.name, "wb", buffering=0), owned=True), None
            folder, base = os.path.split(target.replace)
            fd, temporary = tempfile.mkstemp(dir=folder, prefix=f".{base}.", suffix=".tmp")
        return _NamedSink(target.name, os.fdopen(fd, "wb", buffering=0), owned=True), temporary

    def __enter__(self) -> "OutputFiles":
        return self

    def __exit__(self, kind, exc, traceback) -> None:
        if kind is None:
            self._commit()
        else:
            self._discard(self._outputs)

    def _commit(self) -> None:
        """Close every output (where a full disk shows), then rename them all into place."""
        try:
            for output in self._outputs:
                output.stream.close()
        except BaseException:
            self._discard(self._outputs)
            raise
        with stop_signals_held():
            for done, output in enumerate(self._outputs):
                if output.temporary is None:
                    continue
                try:
                    with write_errors_named(output.name):
                        os.chmod(output.temporary, _permissions(output.final))
                        os.replace(output.temporary, output.final)
                except BaseException:
                    self._discard(self._outputs[done:])
                    raise

    @staticmethod
    def _discard(outputs: list[_Output]) -> None:
        """Close the sinks (what is still buffered is dropped, not written) and remove the temporary files."""
        with stop_signals_held():
            for output in outputs:
                with contextlib.suppress(CodecError, OSError):
                    output.sink.close()
                if output.temporary is not None:
                    with contextlib.suppress(OSError):
                        os.unlink(output.temporary)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """One output file that appears only if the block completes (see :class:`OutputFiles`)."""
    with OutputFiles() as outputs:
        yield outputs.open(path)
