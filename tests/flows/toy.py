"""Toy-size overrides shared by the flow tests: the whole method in seconds."""
import contextlib
import io

from bigrasp.flows.cli import main

# the toy profile (conf/profile/toy.yaml): two categories, tiny networks, the whole method in seconds
TOY = ["profile=toy"]


def run_cli(*argv: str) -> tuple[int, str, str]:
    """The command in-process; what it prints itself (not Prefect's log handler) is captured."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()
