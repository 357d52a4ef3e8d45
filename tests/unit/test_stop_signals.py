"""How a command stops on a signal: the stop reaches it even when its handler runs where an
exception cannot propagate (inside a finaliser: ``__del__``, a garbage collector's weakref
callback), the exit code names the signal, and what Prefect can no longer deliver is dropped."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import os, signal, sys, time
    from bigrasp.flows import cli
    from prefect.utilities.engine import _prefect_sigterm_handler
    from prefect.exceptions import TerminationSignal

    handler = {"ours": cli._raise_terminated, "prefect": _prefect_sigterm_handler}[sys.argv[1]]
    signal.signal(signal.SIGTERM, handler)
    if sys.argv[2] == "redeliver":
        cli._install_redelivery()

    class Finaliser:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(200000):        # the handler runs here, inside the finaliser
                pass

    try:
        Finaliser()                        # collected at once: __del__ runs
        end = time.monotonic() + 5
        while time.monotonic() < end:
            time.sleep(0.01)
        print("ran to the end")
    except (cli.Terminated, TerminationSignal) as exc:
        print("stopped by", type(exc).__name__)
""")


def _run(handler: str, mode: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", SCRIPT, handler, mode], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("handler, raised", [("ours", "Terminated"), ("prefect", "TerminationSignal")])
def test_a_sigterm_raised_inside_a_finaliser_is_delivered_again_and_stops_the_command(handler, raised):
    done = _run(handler, "redeliver")
    assert done.stdout.strip() == f"stopped by {raised}", done.stdout + done.stderr
    assert "Exception ignored" not in done.stderr and "Traceback" not in done.stderr, done.stderr


def test_without_the_redelivery_the_same_sigterm_is_swallowed_and_the_work_goes_on():
    """The control: what the command did before, and what the test above would see if the hook
    did nothing."""
    done = _run("ours", "plain")
    assert done.stdout.strip() == "ran to the end", done.stdout + done.stderr
    assert "Exception ignored" in done.stderr


def test_any_other_unraisable_exception_goes_to_the_hook_that_was_there():
    from bigrasp.flows.cli import RedeliverSwallowedStops

    seen = []
    hook = RedeliverSwallowedStops(seen.append)
    unraisable = type("Unraisable", (), {"exc_value": ValueError("x")})()
    hook(unraisable)
    assert seen == [unraisable]


def test_a_stopped_commands_undeliverable_prefect_items_are_dropped_not_retried(monkeypatch):
    """A command stopped by a signal takes its temporary Prefect server down with it; Prefect's
    client services would then try each queued item at exit (about 7 s apiece). The stop drops
    them; with a server of the user's they are left for Prefect to deliver."""
    import asyncio

    from prefect._internal.concurrency.services import QueueService

    from bigrasp.flows.cli import _drop_undeliverable_prefect_items

    handled = []

    class Slow(QueueService[int]):
        async def _handle(self, item):
            await asyncio.sleep(0.2)
            handled.append(item)

    worker = Slow.instance()
    try:
        monkeypatch.setenv("PREFECT_API_URL", "http://127.0.0.1:4200/api")
        for i in range(5):
            worker.send(i)
        assert _drop_undeliverable_prefect_items() == 0              # the user's server: kept
        monkeypatch.delenv("PREFECT_API_URL")
        for i in range(5, 20):
            worker.send(i)
        dropped = _drop_undeliverable_prefect_items()
    finally:
        Slow.drain_all()
    assert len(handled) <= 2 and dropped + len(handled) == 20       # at most the one in hand is handled


def test_the_exit_code_names_the_signal_found_behind_the_errors_raised_while_it_was_handled():
    from prefect.exceptions import TerminationSignal

    from bigrasp.flows.cli import Terminated, _stopped_by_signal

    def raised_while_handling(stop: BaseException) -> BaseException:
        try:
            try:
                raise stop
            except BaseException:
                raise RuntimeError("the crash could not be recorded")
        except RuntimeError as exc:
            return exc

    assert _stopped_by_signal(Terminated()) == 143
    assert _stopped_by_signal(KeyboardInterrupt()) == 130
    assert _stopped_by_signal(raised_while_handling(TerminationSignal(signal=15))) == 143
    assert _stopped_by_signal(raised_while_handling(KeyboardInterrupt())) == 130
    assert _stopped_by_signal(ValueError("any other failure")) is None
