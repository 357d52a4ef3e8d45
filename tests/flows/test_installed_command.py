"""The project as a wheel, installed without the checkout: the wheel holds the library, the tasks,
the flows and the configuration (``bigrasp.conf``), and the `bigrasp` command it installs runs from
another folder, reading the packaged config and writing its data under that folder (the project
home of an installed wheel).

The fresh virtual environment gets this environment's third-party packages through a ``.pth``
file listing its site-packages (plain paths: the editable install's own ``.pth`` finder there is
not processed), and the wheel itself with ``pip install --no-deps``: nothing is downloaded."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
# what goes into the wheel, by package: source folder in the checkout -> folder inside the wheel
SOURCES = {"src/bigrasp": "bigrasp", "tasks": "bigrasp/tasks", "flows": "bigrasp/flows", "conf": "bigrasp/conf"}
TINY = ["data.categories=[mug]", "data.objects_per_category=2", "data.train_per_category=1",
        "data.val_per_category=0", "data.n_points=256", "data.workers=1", "crowd.n_workers=8", "data.name=tiny"]


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=300, **kw)


def _build_wheel(tmp: Path) -> Path:
    """The wheel of a copy of the sources (the build writes build/ and egg-info beside them)."""
    copy = tmp / "source"
    for name in ("pyproject.toml", "README.md", *SOURCES):
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, copy / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, copy / name)
    try:   # the running environment's setuptools when it can build this project, else pip's isolated build
        import setuptools
        isolation = [] if int(setuptools.__version__.split(".")[0]) < 68 else ["--no-build-isolation"]
    except ImportError:
        isolation = []
    built = _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", *isolation, "-w", tmp / "dist", copy])
    assert built.returncode == 0, built.stderr[-3000:]
    (wheel,) = (tmp / "dist").glob("bigrasp-*.whl")
    return wheel


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the wheel, the fresh environment's bin/ folder, an environment for its commands, a folder
    outside the checkout to run them in)."""
    tmp = tmp_path_factory.mktemp("installed")
    wheel = _build_wheel(tmp)
    venv = tmp / "venv"
    made = _run([sys.executable, "-m", "venv", "--without-pip", venv])
    assert made.returncode == 0, made.stderr
    python = venv / "bin" / "python"
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"]).stdout.strip())
    ours = dict.fromkeys(sysconfig.get_path(k) for k in ("purelib", "platlib"))
    (site / "project-dependencies.pth").write_text("".join(f"{p}\n" for p in ours))
    env = {k: v for k, v in os.environ.items()
           if k not in ("BIGRASP_HOME", "BIGRASP_CONF", "PYTHONPATH", "MLFLOW_TRACKING_URI", "PREFECT_API_URL")}
    env.update(PREFECT_HOME=str(tmp / "prefect"), PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1",
               PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS="90")
    pip = _run([python, "-m", "pip", "install", "-q", "--no-deps", "--no-index", "--ignore-installed", wheel], env=env)
    assert pip.returncode == 0, pip.stderr[-3000:]
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return wheel, venv / "bin", env, elsewhere


def test_the_wheel_holds_every_source_file_and_the_config(installed):
    wheel = installed[0]
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    expected = {f"{dest}/{f.relative_to(REPO / src).as_posix()}" for src, dest in SOURCES.items()
                for f in (REPO / src).rglob("*") if f.suffix in (".py", ".yaml", ".md") and "__pycache__" not in f.parts}
    assert expected - names == set()
    assert "bigrasp/conf/config.yaml" in names and "bigrasp/conf/profile/toy.yaml" in names
    assert not {n for n in names if n.split("/")[0] in ("flows", "tasks", "conf")}   # nothing at the top level


def test_the_installed_code_and_config_are_the_wheels(installed):
    _, bin_dir, env, elsewhere = installed
    probe = ("import bigrasp, bigrasp.flows.cli, bigrasp.tasks.grasping\n"
             "from bigrasp.flows.config import conf_dir\nfrom bigrasp.paths import checkout_dir, project_home\n"
             "print(bigrasp.__file__, bigrasp.flows.cli.__file__, bigrasp.tasks.grasping.__file__, conf_dir(),"
             " checkout_dir(), project_home(), sep='\\n')")
    done = _run([bin_dir / "python", "-c", probe], cwd=elsewhere, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    *files, checkout, home = done.stdout.strip().splitlines()
    site = str(bin_dir.parent.resolve())
    assert all(f.startswith(site) for f in files), files
    assert checkout == "None" and home == str(elsewhere.resolve())


def test_the_installed_command_runs_from_another_folder(installed):
    _, bin_dir, env, elsewhere = installed
    helped = _run([bin_dir / "bigrasp", "--help"], cwd=elsewhere, env=env)
    assert helped.returncode == 0 and "predict" in helped.stdout and "study" in helped.stdout
    # the packaged config is composed (the toy profile is one of its files) and checked before any work
    bad = _run([bin_dir / "bigrasp", "run", "profile=toy", "train.bspn.batch_size=0"], cwd=elsewhere, env=env)
    assert bad.returncode == 1
    assert "error: config train.bspn: train.bspn.batch_size must be > 0, got 0" in bad.stderr
    missing = _run([bin_dir / "bigrasp", "run", "profile=nosuch"], cwd=elsewhere, env=env)
    assert missing.returncode == 1 and "Could not find 'profile/nosuch'" in missing.stderr
    assert not (elsewhere / "data").exists()      # a bad config costs nothing


def test_the_installed_command_prepares_data_under_the_folder_it_runs_in(installed):
    """The default data is generated (``data.source: generated``), not shipped: `bigrasp prepare` (a
    flow and its tasks, from the wheel) writes it under the project home, here the current folder."""
    _, bin_dir, env, elsewhere = installed
    done = _run([bin_dir / "bigrasp", "prepare", *TINY], cwd=elsewhere, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"dataset: {elsewhere.resolve() / 'data' / 'tiny'} (2 objects)" in done.stdout
    assert len(list((elsewhere / "data" / "tiny").glob("mug_*.npz"))) == 2


@pytest.mark.slow
def test_the_installed_command_runs_the_main_job_and_predicts(installed, ycb_dir):
    """The wheel alone completes the toy main job from another folder, and `bigrasp predict` then
    uses the model it registered there."""
    _, bin_dir, env, elsewhere = installed
    home = elsewhere / "main-job"
    home.mkdir()
    ran = subprocess.run([str(bin_dir / "bigrasp"), "run", "profile=toy"], cwd=home, env=env, capture_output=True,
                         text=True, timeout=1500)
    assert ran.returncode == 0, ran.stderr[-3000:]
    assert "test/bcacr" in ran.stdout and (home / "mlruns" / "mlflow.db").is_file()
    out = home / "pred"
    done = _run([bin_dir / "bigrasp", "predict", ycb_dir / "ycb_025_mug.obj", "--out", out], cwd=home, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (out / "ycb_025_mug" / "contacts.json").is_file()
