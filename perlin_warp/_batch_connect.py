"""A batch's connection to a Dask scheduler given by address, with a deadline that also covers the handshake.

Dask's ``Client(address, timeout=t)`` bounds the TCP connection, not what
follows it: distributed 2026.11 then reads the peer's handshake with no
timeout (``distributed.comm.core.connect``). An address that accepts
connections and never answers (another program's port, a process stopped
with ``kill -STOP``) made the client, and so the batch, wait for ever; the
CLI could only be killed. So the client is made on a thread of its own and
waited for here, a few seconds beyond Dask's own timeout at most. A client
that arrives after the wait was given up is closed.
"""

from __future__ import annotations

import concurrent.futures
import threading
import time

from .cli.errors import CliError

# Beyond Dask's own timeout: its connection retries end after ``timeout``, and a live scheduler
# answers the handshake in milliseconds.
_GRACE_SECONDS = 5.0


def connect(make_client, scheduler: str, timeout: float, poll=None):
    """``make_client()``, a Dask client of the scheduler at ``scheduler``; CliError if it cannot be reached.

    ``make_client`` builds it with Dask's connection timeout ``timeout``
    (seconds; :mod:`perlin_warp.batching` passes it in, the one module that
    imports Dask); the whole connection is given up ``_GRACE_SECONDS`` after
    it. ``poll``: called every few tens of milliseconds while waiting (the
    fan-out's noted signals, which may raise); without it, one wait (Ctrl-C
    still interrupts it).
    """
    made: concurrent.futures.Future = concurrent.futures.Future()

    def make() -> None:
        try:
            made.set_result(make_client())
        except BaseException as exc:  # (handed to the waiting thread, which raises it)
            made.set_exception(exc)

    threading.Thread(target=make, name="perlin-warp connect", daemon=True).start()
    deadline = time.monotonic() + timeout + _GRACE_SECONDS
    try:
        while not made.done():
            left = deadline - time.monotonic()
            if left <= 0:
                raise CliError(f"cannot reach the Dask scheduler at {scheduler!r}: it took the connection but did not "
                               f"answer in {timeout + _GRACE_SECONDS:g} s (is that a Dask scheduler's address?)")
            concurrent.futures.wait([made], timeout=min(left, 0.02) if poll is not None else left)
            if poll is not None:
                poll()
        try:
            return made.result()
        except (OSError, TimeoutError, ValueError) as exc:
            raise CliError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
    except BaseException:
        made.add_done_callback(_close_client)  # given up: a client that comes after all is closed
        raise


def _close_client(made: concurrent.futures.Future) -> None:
    if not made.cancelled() and made.exception() is None:
        made.result().close()
