"""Where the project keeps its data and its MLflow store, independent of the working directory.

The home is ``$BIGRASP_HOME`` when set, else the checkout that holds this package (an editable
install), else the current directory.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path


@functools.cache
def checkout_dir() -> Path | None:
    """The source checkout that holds this package (an editable install), or None when the
    package is installed elsewhere. The one place that decides what "the checkout" is: the
    project home, the git commit logged with runs and the shared/ folder beside it all use it.
    Cached: the package does not move while the process runs, and the home is resolved per path."""
    for parent in Path(__file__).resolve().parents:
        if (parent / "pyproject.toml").is_file() and (parent / "conf").is_dir():
            return parent
    return None


def project_home() -> Path:
    env = os.environ.get("BIGRASP_HOME")
    if env:
        return Path(env).expanduser().resolve()
    return checkout_dir() or Path.cwd().resolve()


def resolve_under_home(path: str | os.PathLike) -> Path:
    """An absolute path as given; a relative one is taken under the project home."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else (project_home() / p).resolve()


def dataset_dir(root: str | os.PathLike, name: str) -> Path:
    return resolve_under_home(root) / name
