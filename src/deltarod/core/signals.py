"""Stop signals (SIGINT, SIGTERM, SIGHUP): turned into an exception so that clean-up runs (:func:`raising`), or
held back for the few renames of a commit (:func:`deferred`)."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator

_STOP_SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)


class Interrupted(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP arrived (raised in the main thread by :func:`raising`, so clean-up runs);
    ``exit_code`` is the shell's 128 + signal number."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)
        self.exit_code = 128 + int(signum)


last_signal: int | None = None  # the last stop signal :func:`raising` turned into :class:`Interrupted`


@contextlib.contextmanager
def raising() -> Iterator[None]:
    """In the block, SIGINT and SIGTERM (and SIGHUP unless ignored, e.g. under nohup) raise
    :class:`Interrupted`, so every ``finally`` runs and temporaries are removed. Main thread only (elsewhere a
    no-op); SIGINT explicitly too, since a process started in the background by a shell inherits it ignored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        global last_signal
        last_signal = signum
        raise Interrupted(signum)

    old = {}
    for sig in _STOP_SIGNALS:
        current = signal.getsignal(sig)
        if sig == getattr(signal, "SIGHUP", None) and current == signal.SIG_IGN:
            continue
        old[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold back SIGINT, SIGTERM and SIGHUP in the block, then act on the first that came as it would have
    (raise, or end the process): for the few renames of a commit, which must not be cut in two. Python runs
    signal handlers in the main thread whichever thread the signal reached, so the handlers are swapped here
    rather than the signals masked. Main thread only (elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []

    def hold(signum, frame):
        got.append(signum)

    old = {}
    for sig in _STOP_SIGNALS:
        current = signal.getsignal(sig)
        if current is not None and current != signal.SIG_IGN:
            old[sig] = signal.signal(sig, hold)
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        if got:
            h = old[got[0]]
            if callable(h):
                h(got[0], None)
            else:  # the default action: end the process now, as the signal would have
                os.kill(os.getpid(), got[0])
