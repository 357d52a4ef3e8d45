"""Where the project keeps its data and its MLflow store, independent of the working directory.

The home is ``$BIGRASP_HOME`` when set, else the checkout that holds this package (an editable
install), else the current directory.
"""
from __future__ import annotations

import os
from pathlib import Path


def project_home() -> Path:
    env = os.environ.get("BIGRASP_HOME")
    if env:
        return Path(env).expanduser().resolve()
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").is_file() and (parent / "conf").is_dir():
            return parent
    return Path.cwd().resolve()


def resolve_under_home(path: str | os.PathLike) -> Path:
    """An absolute path as given; a relative one is taken under the project home."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else (project_home() / p).resolve()


def dataset_dir(root: str | os.PathLike, name: str) -> Path:
    return resolve_under_home(root) / name
