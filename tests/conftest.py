"""Test-wide setup: an isolated project home (data, MLflow store) per session and one
session-wide Prefect test harness for the flow tests."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from bigrasp.flows.cli import offline_prefect_env

offline_prefect_env()
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def isolated_home(tmp_path_factory) -> Path:
    """A throwaway project home: datasets and the MLflow store go there; the config is the package's
    (``bigrasp.conf``, the checkout's conf/ in an editable install)."""
    home = tmp_path_factory.mktemp("bigrasp-home")
    os.environ["BIGRASP_HOME"] = str(home)
    os.environ.pop("BIGRASP_CONF", None)
    os.environ.pop("MLFLOW_TRACKING_URI", None)
    return home


@pytest.fixture(scope="session")
def prefect_harness(isolated_home):
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness(server_startup_timeout=90):
        yield


def write_ycb_objs(folder: Path) -> list[Path]:
    """The vendored YCB scans written back as OBJ files (``scripts/ycb_meshes.py``)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("ycb_meshes", REPO / "scripts" / "ycb_meshes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.write_ycb_objs(folder)


@pytest.fixture(scope="session")
def ycb_dir(tmp_path_factory) -> Path:
    """A folder of the 11 vendored YCB scans as OBJ files (``ycb_<number>_<name>.obj``)."""
    folder = tmp_path_factory.mktemp("ycb")
    write_ycb_objs(folder)
    return folder
