"""Every group a flow reads later is checked before any work: one clear line for a bad value."""
import contextlib
import io
from pathlib import Path

import pytest

from bigrasp.flows.cli import main
from bigrasp.errors import InputError
from bigrasp.flows.config import check_groups


@pytest.mark.parametrize("cfg, key", [
    ({"train": {"bspn": {"batch_size": 0}}}, "train.bspn.batch_size"),
    ({"train": {"sspn": {"epochs": -5}}}, "train.sspn.epochs"),
    ({"train": {"correction": {"lr": float("nan")}}}, "train.correction.lr"),
    ({"train": {"bcpn": {"n_points": 0}, "bspn": {}}}, "train.bcpn.n_points"),
    ({"retrain": {"tolerance": float("nan")}}, "retrain.tolerance"),
    ({"retrain": {"metric": "bcacr"}}, "retrain.metric"),
    ({"grasp": {"mode": "separate", "study": {"lift": {"lift_speed": 0}}}}, "lift.lift_speed"),
    ({"runner": {"kind": "dask", "workers": 0}}, "runner.workers"),
    ({"grasp": {"mode": "separate", "split": "train"}}, "grasp.split"),
    ({"grasp": {"mode": "separate", "study": {"select_by": "luck"}}}, "select_by"),
    ({"data": {"val_per_category": -1}}, "data.val_per_category"),
    ({"inference": {"refine": {"patience": -1}}}, "inference.refine.patience"),
    ({"inference": {"refine": {"objective": "luck"}}}, "inference.refine.objective"),
    ({"inference": {"refine": {"temperature": 0.0}}}, "inference.refine.temperature"),
    ({"crowd": {"n_workers": 0}}, "crowd.n_workers"),
    ({"bimanual": {"vote_threshold": 0.0}}, "bimanual.vote_threshold"),
    ({"train": {"bspn": {"la1_mode": "sideways"}}}, "train.bspn.la1_mode"),
    ({"train": {"bspn": {"K": -5}}}, "train.bspn.K"),
    ({"grasp": {"mode": "separate", "study": {"opt": {"autograsp": {"scan": 1}}}}}, "autograsp.scan"),
])
def test_a_bad_value_in_any_group_is_an_input_error_naming_it(cfg, key):
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        check_groups(cfg)


def test_bigrasp_run_refuses_a_bad_training_value_before_any_work(isolated_home):
    before = sorted(isolated_home.rglob("*"))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", "train.bspn.batch_size=0"])
    lines = err.getvalue().strip().splitlines()
    assert code == 1 and len(lines) == 1 and "train.bspn.batch_size must be > 0" in lines[0]
    assert sorted(isolated_home.rglob("*")) == before      # nothing was built, no run was opened


def test_the_default_groups_pass(isolated_home):
    from bigrasp.flows.config import compose
    check_groups(compose([])[0])
    check_groups(compose(["profile=toy"])[0])


def test_a_missing_mesh_folder_is_refused_before_the_flow_starts(tmp_path):
    with pytest.raises(InputError, match="no such folder"):
        check_groups({"data": {"source": "meshes", "path": str(tmp_path / "nope")}})
    with pytest.raises(InputError, match="data.path"):
        check_groups({"data": {"source": "meshes"}})
    check_groups({"data": {"source": "meshes", "path": str(tmp_path)}})


def test_prefects_failure_records_keep_their_line_but_not_an_input_errors_traceback():
    import logging
    import sys

    from bigrasp.flows.cli import InputErrorsWithoutTraceback

    def record(exc):
        try:
            raise exc
        except Exception:
            return logging.LogRecord("prefect.task_runs", logging.ERROR, __file__, 1, "Task run failed", None,
                                     sys.exc_info())

    bad_input, bug = record(InputError("/nope", "no such folder")), record(KeyError("x"))
    f = InputErrorsWithoutTraceback()
    assert f.filter(bad_input) and bad_input.exc_info is None and bad_input.getMessage() == "Task run failed"
    assert f.filter(bug) and bug.exc_info is not None           # a real bug keeps its traceback


def test_the_temporary_servers_shutdown_cancellations_are_dropped_and_other_pool_errors_kept(tmp_path):
    """The temporary server is a subprocess: the filter must reach it through Prefect's logging
    settings. A fresh process set up as the server is (the command's environment, then Prefect's
    ``setup_logging``) prints a pool error but not a pool record of a cancelled rollback."""
    import os
    import subprocess
    import sys

    server_like = """
import asyncio, logging
from prefect.logging.configuration import setup_logging
setup_logging()
pool = logging.getLogger("sqlalchemy.pool.impl.AsyncAdaptedQueuePool")
for exc in (asyncio.CancelledError("Cancelled via cancel scope"), OSError("disk I/O error")):
    try:
        raise exc
    except BaseException:
        pool.error("Exception during reset or similar", exc_info=True)
"""
    command = f"""
import os, subprocess, sys
from bigrasp.flows.cli import offline_prefect_env
offline_prefect_env()
print(os.environ["PREFECT_LOGGING_SETTINGS_PATH"])
sys.exit(subprocess.run([sys.executable, "-c", {server_like!r}]).returncode)
"""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PREFECT_LOGGING_SETTINGS", "PREFECT_API_URL", "PREFECT_SERVER_DATABASE"))}
    done = subprocess.run([sys.executable, "-c", command], env={**env, "PREFECT_HOME": str(tmp_path)},
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("logging.yml")
    assert "OSError: disk I/O error" in done.stderr            # a real database error is shown
    assert "CancelledError" not in done.stderr and done.stderr.count("Exception during reset") == 1


def test_the_ablation_variants_are_one_list():
    """conf/ablate lists the variants the library's ablation table orders, one per conf/experiment
    file: a variant added in one place and not the others fails here."""
    from bigrasp.flows.ablate import ABLATE_DEFAULTS
    from bigrasp.flows.config import compose, conf_dir
    from bigrasp.reporting.tables import ABLATION_VARIANTS

    cfg, _ = compose([])
    assert tuple(cfg["ablate"]["variants"]) == ABLATION_VARIANTS == tuple(ABLATE_DEFAULTS["variants"])
    assert set(ABLATION_VARIANTS) == {p.stem for p in (conf_dir() / "experiment").glob("*.yaml")}


def _defaults(cls) -> dict:
    import dataclasses
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def _plain(v):
    return list(v) if isinstance(v, tuple) else v


def test_every_default_in_conf_is_its_dataclass_default():
    """Each value in the conf/ group files equals the default of the dataclass that reads it (an
    interpolation such as ``${seed}`` aside), and every key there is a field: a default changed in
    one place and not the other fails here. The grasp group's ``study`` overrides are deliberate
    (the run's lift repeats and MuJoCo lift) and listed in conf/grasp/default.yaml itself."""
    import yaml

    from bigrasp.flows.config import conf_dir
    from bigrasp.annotation.bimanual import BimanualConfig
    from bigrasp.annotation.crowd import CrowdConfig
    from bigrasp.contacts import ContactConfig
    from bigrasp.promotion import RetrainConfig
    from bigrasp.refinement import RefineConfig
    from bigrasp.training.bcpn_trainer import BCPNTrainConfig
    from bigrasp.training.bspn_trainer import BSPNTrainConfig
    from bigrasp.training.correction_trainer import CorrectionConfig
    from bigrasp.training.sspn_trainer import SSPNConfig

    load = lambda name: yaml.safe_load((conf_dir() / name).read_text())  # noqa: E731
    train, inference = load("train/default.yaml"), load("inference/default.yaml")
    groups = [("train.sspn", SSPNConfig, train["sspn"]), ("train.correction", CorrectionConfig, train["correction"]),
              ("train.bspn", BSPNTrainConfig, train["bspn"]), ("train.bcpn", BCPNTrainConfig, train["bcpn"]),
              ("inference.refine", RefineConfig, inference["refine"]),
              ("inference.contacts", ContactConfig, inference["contacts"]),
              ("crowd", CrowdConfig, load("crowd/default.yaml")), ("bimanual", BimanualConfig, load("bimanual/default.yaml")),
              ("retrain", RetrainConfig, load("retrain/default.yaml"))]
    for where, cls, values in groups:
        defaults = _defaults(cls)
        for key, value in values.items():
            assert key in defaults, f"{where}.{key} is not a field of {cls.__name__}"
            if isinstance(value, str) and value.startswith("${"):
                continue
            assert _plain(defaults[key]) == value, f"{where}.{key}: conf says {value!r}, {cls.__name__} {defaults[key]!r}"


# numeric settings for which a huge negative value means something: a retrain candidate that must
# beat the champion by a margin (``retrain.tolerance`` < 0)
MAY_BE_NEGATIVE = {"retrain.tolerance"}


def _numeric_leaves(d, path=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _numeric_leaves(v, path + (k,))
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        yield path


@pytest.mark.parametrize("overrides", [[], ["profile=toy"]])
def test_every_numeric_setting_refuses_an_out_of_range_value(overrides):
    """Walk the whole composed config (its grasp study expanded to every field): each numeric value
    set to -10^9 is one InputError before any work, naming the setting."""
    import copy
    import dataclasses

    from bigrasp.flows.config import compose
    from bigrasp.grasp.study import GraspStudyConfig

    cfg, _ = compose(overrides)

    def expand(obj):            # the study's dataclass defaults as a mapping, every nested field
        return {f.name: expand(getattr(obj, f.name)) if dataclasses.is_dataclass(getattr(obj, f.name))
                else getattr(obj, f.name) for f in dataclasses.fields(obj)}

    study = expand(GraspStudyConfig())
    study.pop("masses")                              # a table of category masses, checked on its own
    cfg["grasp"]["study"] = {**study, **cfg["grasp"].get("study", {})}
    accepted = []
    for path in _numeric_leaves(cfg):
        key = ".".join(path)
        if key in MAY_BE_NEGATIVE:
            continue
        bad = copy.deepcopy(cfg)
        node = bad
        for part in path[:-1]:
            node = node[part]
        node[path[-1]] = -10 ** 9
        try:
            check_groups(bad)
        except InputError:
            continue
        accepted.append(key)
    assert accepted == []


def test_the_config_is_found_through_the_package_not_the_working_folder(tmp_path, monkeypatch):
    """``conf_dir`` is the folder of the ``bigrasp.conf`` package (the checkout's conf/ in an
    editable install, package data in a wheel), whatever the current folder and the project home;
    ``$BIGRASP_CONF`` names another folder."""
    import bigrasp.conf
    from bigrasp.flows.config import conf_dir

    monkeypatch.delenv("BIGRASP_CONF", raising=False)
    monkeypatch.setenv("BIGRASP_HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    packaged = conf_dir()
    assert packaged == Path(bigrasp.conf.__file__).parent.resolve()
    assert (packaged / "config.yaml").is_file() and (packaged / "profile" / "toy.yaml").is_file()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "config.yaml").write_text("seed: 3\n")
    monkeypatch.setenv("BIGRASP_CONF", str(tmp_path / "mine"))
    assert conf_dir() == (tmp_path / "mine").resolve()
    monkeypatch.setenv("BIGRASP_CONF", str(tmp_path))
    with pytest.raises(InputError, match="no config.yaml"):
        conf_dir()


def test_any_grasp_study_key_is_set_as_written_and_a_misspelt_one_is_named(isolated_home):
    from bigrasp.flows.config import compose, open_overrides
    from bigrasp.grasp.study import study_config
    assert open_overrides(["grasp.study.opt.seed=1", "+x=1", "data.n=2"]) == ["++grasp.study.opt.seed=1", "+x=1",
                                                                              "data.n=2"]
    cfg = compose(["grasp.study.opt.seed=1", "grasp.study.opt.langevin.enabled=true", "grasp.study.lift_repeats=0"])[0]
    study = study_config(cfg["grasp"])
    assert study.opt.seed == 1 and study.opt.langevin.enabled and study.lift_repeats == 0
    assert study.opt.autograsp.enabled                       # the study's own optimiser, one key changed
    with pytest.raises(InputError, match=r"grasp\.study\.opt\.langevn.*unknown key"):
        study_config(compose(["grasp.study.opt.langevn.enabled=true"])[0]["grasp"])

