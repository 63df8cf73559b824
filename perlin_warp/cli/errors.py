"""CLI error types and their exit codes (documented in ``perlin-warp --help``)."""

EXIT_OK = 0
EXIT_FAILURE = 1  # the command could not do its work: bad input file, unwritable output, ...
EXIT_USAGE = 2  # the command line itself is wrong: unknown option, bad option value


class CliError(Exception):
    """An expected failure: one line on stderr, exit code ``EXIT_FAILURE``."""

    exit_code = EXIT_FAILURE


class UsageError(CliError):
    """A bad command line: one line on stderr, exit code ``EXIT_USAGE``."""

    exit_code = EXIT_USAGE


class Terminated(KeyboardInterrupt):
    """SIGTERM: unwinds like Ctrl-C (temporary files go), then exit code 143."""

    exit_code = 143


# The signal received, if any: the installed command notes it as well as raising, because trimesh's
# lazy imports catch BaseException and would swallow the KeyboardInterrupt (the command then ran to
# its end and wrote its output).
_signal_received = None
_signal_time = None
# A signal this soon after the one being handled is not raised again: GNU timeout sends SIGTERM to the
# command and then to its process group, and a second raise inside the first one's clean-up printed
# "Exception ignored ... Terminated" with a traceback. Later ones raise (a swallowed first one must not
# leave the command deaf to Ctrl-C).
REPEAT_SECONDS = 2.0


# How soon a signal that landed in a finalizer is delivered again (see _raise_for_signal).
REDELIVER_SECONDS = 0.02


def _raise_for_signal(signum, frame):
    import signal
    import time

    global _signal_received, _signal_time
    now = time.monotonic()
    if _signal_time is not None and now - _signal_time < REPEAT_SECONDS:
        return
    if _in_finalizer(frame):
        # Raised inside a __del__ (a wp.array freeing its memory), the exception would be printed as
        # "Exception ignored in ..." with a traceback and dropped: the signal is sent again in a moment,
        # to land outside it (and remembered meanwhile, for raise_if_signalled).
        import os
        import threading

        _signal_received = signum
        timer = threading.Timer(REDELIVER_SECONDS, os.kill, (os.getpid(), signum))
        timer.daemon = True
        timer.start()
        return
    _signal_received, _signal_time = signum, now
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def remember_signal(signum) -> None:
    """Record ``signum`` as received now, as the command's own handler does before it raises.

    For a signal another handler took on its behalf (the batch's driver notes
    them while it waits on its cluster): a second one within
    :data:`REPEAT_SECONDS` is then not raised again.
    """
    import time

    global _signal_received, _signal_time
    _signal_received, _signal_time = signum, time.monotonic()


def raises_interrupt(handler) -> bool:
    """Whether ``handler`` is a signal handler that raises KeyboardInterrupt: Python's default for SIGINT, or ours.

    (The batch's driver notes such signals instead, while it waits on its
    cluster: :mod:`perlin_warp._batch_signals`.)
    """
    import signal

    return handler is signal.default_int_handler or handler is _raise_for_signal


def _in_finalizer(frame) -> bool:
    """Whether ``frame`` or one of its callers is a ``__del__`` (where a raise is printed and dropped)."""
    while frame is not None:
        if frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


def handle_signals() -> None:
    """Ctrl-C and SIGTERM raise (KeyboardInterrupt, :class:`Terminated`) and are remembered (the installed command)."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _raise_for_signal)
        signal.signal(signal.SIGTERM, _raise_for_signal)


def raise_if_signalled() -> None:
    """Raise again for a Ctrl-C or SIGTERM that arrived and was swallowed (called after third-party reads)."""
    import signal

    global _signal_time
    if _signal_received is not None:
        import time

        _signal_time = time.monotonic()  # (a signal sent again meanwhile lands in this raise's clean-up: ignored)
        raise Terminated() if _signal_received == signal.SIGTERM else KeyboardInterrupt()
