"""Ctrl-C and SIGTERM in the batch driver: noted while it calls into Dask, raised between those calls.

A KeyboardInterrupt raised inside Dask's ``sync()`` or ``threading`` can
leave a lock taken, and the driver hung (perlin_warp/_batch_signals.py).
"""

import os
import signal
import time

import pytest
import trimesh

pytest.importorskip("distributed")

from perlin_warp import __version__  # noqa: E402
from perlin_warp._batch_plan import plan_job  # noqa: E402
from perlin_warp._batch_signals import signals_noted  # noqa: E402
from perlin_warp.batching import _api_settings, run_job  # noqa: E402
from perlin_warp.cli import errors  # noqa: E402
from perlin_warp.cli.errors import Terminated, handle_signals  # noqa: E402


@pytest.fixture
def handlers_restored():
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    record = errors._signal_received, errors._signal_time
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)
    errors._signal_received, errors._signal_time = record


def test_a_noted_signal_raises_only_when_polled(handlers_restored):
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with signals_noted() as signals:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)  # (the handler has run: nothing raised, the process alive)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)
        assert signals.noted == [signal.SIGTERM, signal.SIGINT]
        with pytest.raises(Terminated):  # the first one noted
            signals.poll()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def test_the_commands_handler_is_noted_too_and_a_callers_own_is_left_alone(handlers_restored):
    handle_signals()  # what `perlin-warp batch` runs under
    seen = []
    signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    with signals_noted() as signals:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
        assert signals.noted == [signal.SIGINT] and seen == [signal.SIGTERM]
        # Recorded as the command's handler records it: a quick second one will not be raised again.
        assert errors._signal_received == signal.SIGINT and time.monotonic() - errors._signal_time < 1
        with pytest.raises(KeyboardInterrupt):
            signals.poll()


class _SignalledClient:
    """A stand-in for a ``distributed.Client`` whose first call gets ``sig`` while it runs (as a
    terminal's Ctrl-C can land inside Dask's own waiting), and records any exception raised inside it."""

    def __init__(self, sig, warm_up_fails=False):
        self.sig = sig
        self.warm_up_fails = warm_up_fails
        self.raised_inside = []
        self.cancelled = False

    def scheduler_info(self, n_workers=-1):
        try:
            os.kill(os.getpid(), self.sig)
            time.sleep(0.05)  # Dask waiting on its IO loop: where the old handlers raised
        except BaseException as exc:
            self.raised_inside.append(type(exc).__name__)
            raise
        return {"workers": {"tcp://127.0.0.1:1": {"host": "127.0.0.1"}}}

    def submit(self, *args, **kwargs):
        return _Done() if self.warm_up_fails else _Pending()

    def gather(self, futures):
        if self.warm_up_fails:  # (a worker killed by the same Ctrl-C)
            raise OSError("the worker died")
        return [{"perlin_warp": __version__} for _ in futures]

    def cancel(self, futures):
        self.cancelled = True


class _Pending:
    def done(self):
        return False  # a warm-up still compiling


class _Done:
    def done(self):
        return True


@pytest.mark.parametrize("sig, terminated", [(signal.SIGINT, False), (signal.SIGTERM, True)])
def test_a_signal_inside_a_call_into_the_cluster_stops_the_run_after_that_call(tmp_path, handlers_restored, sig,
                                                                               terminated):
    # Under the default handlers (a script calling perlin_warp.batch) and the command's own.
    def python_defaults():
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)

    for install in (python_defaults, handle_signals):
        install()
        source = tmp_path / "in" / "box.ply"
        source.parent.mkdir(exist_ok=True)
        trimesh.creation.box().export(source)
        out = tmp_path / f"out-{install.__name__}"
        job = plan_job([str(source)], str(out), _api_settings(None, None, {"device": "cpu"}))
        client = _SignalledClient(sig)
        outcome = run_job(job, client=client, quiet=True)
        assert client.raised_inside == []  # the call into Dask ran to its end
        assert outcome.interrupted and outcome.terminated == terminated
        assert client.cancelled  # the warm-up was cancelled, as after any interruption
        assert outcome.ok == 0 and outcome.left == 1
        assert not [p for p in out.rglob("*") if p.name.startswith(".") or p.suffix == ".tmp"]


def test_a_signal_noted_as_the_run_fails_stops_it_as_interrupted(tmp_path, handlers_restored):
    # The warm-up fails (its worker died of the same Ctrl-C): the interruption is the cause, exit 130 not 1.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    source = tmp_path / "box.ply"
    trimesh.creation.box().export(source)
    job = plan_job([str(source)], str(tmp_path / "out"), _api_settings(None, None, {"device": "cpu"}))
    client = _SignalledClient(signal.SIGINT, warm_up_fails=True)
    outcome = run_job(job, client=client, quiet=True)
    assert client.raised_inside == [] and outcome.interrupted and not outcome.terminated
