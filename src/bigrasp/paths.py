"""Where the project keeps its data and its MLflow store, independent of the working directory.

The home is ``$BIGRASP_HOME`` when set, else the checkout that holds this package (an editable
install), else the current directory (an installed wheel: ``bigrasp prepare``/``run`` generate the
default dataset under ``./data`` there, and the store is ``./mlruns``).
"""
from __future__ import annotations

import functools
import os
from pathlib import Path


@functools.cache
def checkout_dir() -> Path | None:
    """The source checkout that holds this package (an editable install: ``<checkout>/src/bigrasp``),
    or None when the package is installed elsewhere, even in a virtual environment inside a checkout.
    The one place that decides what "the checkout" is: the project home, the git commit logged with
    runs and the shared/ folder beside it all use it. Cached: the package does not move while the
    process runs, and the home is resolved per path."""
    package = Path(__file__).resolve().parent
    root = package.parents[1]
    if package.parent.name == "src" and (root / "pyproject.toml").is_file() and (root / "conf").is_dir():
        return root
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
