"""A stop signal reaches the command even when its handler runs where an exception cannot
propagate: inside a finaliser (``__del__``, a garbage collector's weakref callback)."""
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
