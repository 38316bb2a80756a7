"""Stopping signals as exceptions, so that a stopped command removes its unfinished outputs.

SIGINT, SIGTERM and SIGHUP all ask a command to stop.  Under :func:`stop_signals_raise` each
raises :class:`Interrupted` in the main thread, which unwinds through
:class:`codec.files.atomic.OutputFiles` (removing its temporary files) like any other error;
the command then exits with 128 + the signal's number, the status a shell shows for a command
the signal ended.  :func:`stop_signals_held` keeps them back while temporary files are created,
renamed into place or removed, so that a signal cannot land between two of those steps.

Python runs signal handlers in the main thread only, so both are for the main thread; in
another thread nothing can interrupt the block and they do nothing.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Callable, Iterator

#: The signals that ask a command to stop: Ctrl-C, kill's default, and a closed terminal.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """A stopping signal arrived; ``signum`` says which.

    A subclass of :class:`KeyboardInterrupt`, so code that lets Ctrl-C through lets every
    stopping signal through the same way.
    """

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def _handlers(handler: Callable) -> Iterator[dict]:
    """Put ``handler`` on the stopping signals for the block; yields the handlers it replaced.

    A signal the parent set to be ignored stays ignored (``nohup``, background jobs of a
    script), and so does one whose handler was not set from Python (it could not be restored).
    """
    if threading.current_thread() is not threading.main_thread():
        yield {}
        return
    previous = {number: signal.getsignal(number) for number in STOP_SIGNALS}
    previous = {number: old for number, old in previous.items() if old not in (signal.SIG_IGN, None)}
    for number in previous:
        signal.signal(number, handler)
    try:
        yield previous
    finally:
        for number, old in previous.items():
            signal.signal(number, old)


@contextlib.contextmanager
def stop_signals_raise() -> Iterator[None]:
    """Within the block, a stopping signal raises :class:`Interrupted`.

    After the first signal the others are ignored, so that a second one (a terminal hang-up
    followed by a TERM, say) cannot interrupt the clean-up of the first.  The previous handlers
    are back when the block ends.
    """

    def stop(signum, frame):
        for number in replaced:
            signal.signal(number, signal.SIG_IGN)
        raise Interrupted(signum)

    with _handlers(stop) as replaced:
        yield


@contextlib.contextmanager
def stop_signals_held() -> Iterator[None]:
    """Hold stopping signals back during the block; one that arrived is raised again at its end,
    to whatever handler was in place before."""
    arrived: list[int] = []
    try:
        with _handlers(lambda signum, frame: arrived.append(signum)):
            yield
    finally:
        if arrived:
            signal.raise_signal(arrived[0])
