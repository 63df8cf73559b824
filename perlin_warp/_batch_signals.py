"""Ctrl-C and SIGTERM in a batch's driver: noted while it talks to the cluster, raised where it is safe.

Python runs a signal handler in the main thread between two bytecodes, so
the KeyboardInterrupt of Python's default SIGINT handler (or the command's
own, :mod:`perlin_warp.cli.errors`) can be raised anywhere: also inside
``threading`` or inside Dask's ``sync()``, for example between a ``with``
taking a Condition's lock and the block that releases it. The lock then
stays taken; Dask's IO-loop thread, which must take it to wake the main
thread, waits for ever, and so does the driver (seen once in a fresh-clone
CI run: a Ctrl-C during the kernels' warm-up left the driver hung in
``Client.run``).

So while the fan-out runs (:func:`signals_noted`), such handlers are
replaced by one that only notes the signal, and the driver's own loops
raise it (:meth:`NotedSignals.poll`) between their calls into Dask, every
few tens of milliseconds at most. A handler of the caller's own (anything
but Python's default, the command's, or SIGTERM's default) is left as it
is, and so is an ignored signal. Only in the main thread, where Python runs
signal handlers.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time

from .cli import errors
from .cli.errors import Terminated, raises_interrupt

# How long the driver waits between two looks at the cluster (and at the noted signals).
POLL_SECONDS = 0.02


class NotedSignals:
    """The signals noted so far; :meth:`poll` raises the first one as the exception it stands for."""

    def __init__(self) -> None:
        self.noted: list[int] = []
        self.commands = set()  # the signals whose handler was the command's own (it keeps a record of them)

    def note(self, signum, frame) -> None:
        self.noted.append(signum)
        if signum in self.commands:
            errors.remember_signal(signum)  # (so that the command does not raise a quick second one again)

    def poll(self) -> None:
        """Raise KeyboardInterrupt (SIGINT) or :class:`Terminated` (SIGTERM) once a signal was noted."""
        if self.noted:
            raise Terminated() if self.noted[0] == signal.SIGTERM else KeyboardInterrupt()

    def terminated(self) -> bool:
        """Whether the first signal noted is SIGTERM (what :meth:`poll` raises as :class:`Terminated`)."""
        return bool(self.noted) and self.noted[0] == signal.SIGTERM

    def wait(self, seconds: float = POLL_SECONDS) -> None:
        """Sleep ``seconds`` (a noted signal does not cut it short), then :meth:`poll`."""
        time.sleep(seconds)
        self.poll()


def _replaced(sig, handler) -> bool:
    # SIGTERM's default kills the driver at once, leaving its workers and temporary files: it stops
    # as cleanly as Ctrl-C instead (job schedulers and `kill` send it).
    return raises_interrupt(handler) or (sig == signal.SIGTERM and handler == signal.SIG_DFL)


@contextlib.contextmanager
def signals_noted():
    """Yields a :class:`NotedSignals`: SIGINT and SIGTERM noted in it, not raised, until the block ends.

    The handlers are restored when it ends. A signal noted and not yet
    polled for is then lost to the handlers: callers poll before leaving,
    also when they leave by an exception (the interruption was its cause).
    """
    noted = NotedSignals()
    if threading.current_thread() is not threading.main_thread():
        yield noted
        return
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig, handler in saved.items():
        if _replaced(sig, handler):
            signal.signal(sig, noted.note)
            if handler is errors._raise_for_signal:
                noted.commands.add(sig)
    try:
        yield noted
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def signals_held():
    """SIGINT and SIGTERM held off a block that must not be cut short, and raised once it is done.

    A signal the process ignores already stays ignored. After the block, the
    handlers are restored and the first signal held is sent again, so its
    own handler runs (the caller's, or ours). Only in the main thread, where
    Python runs signal handlers; elsewhere the block runs as it is. Yields
    the list of the signals held so far.
    """
    if threading.current_thread() is not threading.main_thread():
        yield []
        return
    held = []
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig, handler in saved.items():
        if handler != signal.SIG_IGN:
            signal.signal(sig, lambda signum, frame: held.append(signum))
    try:
        yield held
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)
    if held:
        signal.raise_signal(held[0])
