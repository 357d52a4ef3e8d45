"""Composing the Hydra configuration into a plain, resolved dict (the flows and the command are the
only places that touch Hydra).

The configuration is the package ``bigrasp.conf`` (the checkout's ``conf/`` folder, installed as
package data), so an installed ``bigrasp`` runs from any folder; ``$BIGRASP_CONF`` names another
folder instead."""
from __future__ import annotations

import importlib.resources
import os
from pathlib import Path

from bigrasp.errors import InputError


def conf_dir() -> Path:
    """``$BIGRASP_CONF`` when set, else the folder of the ``bigrasp.conf`` package."""
    env = os.environ.get("BIGRASP_CONF")
    d = Path(env) if env else Path(str(importlib.resources.files("bigrasp.conf")))
    if not (d / "config.yaml").is_file():
        raise InputError(d, "no config.yaml: set BIGRASP_CONF to the conf/ folder")
    return d.resolve()


# groups whose keys are overrides of a library dataclass (every key checked by name there, with a
# one-line error naming it): any key of theirs is set as written, without Hydra's "+"
OPEN_PREFIXES = ("grasp.study.",)


def open_overrides(overrides: list[str]) -> list[str]:
    """``overrides`` with every plain ``key=value`` under ``OPEN_PREFIXES`` turned into Hydra's
    add-or-override ``++key=value``: ``grasp.study.opt.seed=1`` sets the optimiser's seed although
    the YAML names no ``opt`` (the grasp study's keys are ``GraspStudyConfig``'s, checked by
    ``study_config``)."""
    return [f"++{o}" if o.startswith(OPEN_PREFIXES) and "=" in o else o for o in overrides]


def compose(overrides: list[str] | None = None, config_name: str = "config") -> tuple[dict, str]:
    """Returns (resolved config dict, its YAML text). Malformed overrides become InputError."""
    from hydra import compose as hydra_compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            cfg = hydra_compose(config_name=config_name, overrides=open_overrides(list(overrides or [])))
        resolved = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
        if str(resolved.get("device", "cpu")) != "cpu":   # fail now, not after the data is built
            from bigrasp.compute_device import resolve_device
            resolve_device(resolved["device"])
        return resolved, OmegaConf.to_yaml(cfg, resolve=True)
    except (HydraException, OmegaConfBaseException) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError("config " + " ".join(overrides or []), first) from exc
    finally:
        GlobalHydra.instance().clear()


def _at_least(cfg: dict, bounds) -> None:
    """Each dotted key of ``bounds`` that the config has is a number >= its bound."""
    for key, low in bounds:
        value, found = cfg, True
        for part in key.split("."):
            if not isinstance(value, dict) or part not in value:
                found = False
                break
            value = value[part]
        if found and value is not None and not (isinstance(value, (int, float)) and value >= low):
            raise InputError(f"config {key}", f"must be a number >= {low}, got {value!r}")


def _annotation_groups():
    from bigrasp.annotation.bimanual import BimanualConfig
    from bigrasp.annotation.crowd import CrowdConfig
    return (("crowd", CrowdConfig), ("bimanual", BimanualConfig))


def check_groups(cfg: dict) -> None:
    """Read every group a flow will read later (data, training, grasp study, retrain rule) through its
    dataclass now, so that a bad value (``train.bspn.batch_size=0``, ``retrain.tolerance=nan``) is
    one clear error before any work, not a traceback after the data is built and SSPN trained."""
    from bigrasp.configs import from_mapping
    from bigrasp.promotion import RetrainConfig
    from bigrasp.training.bcpn_trainer import BCPNTrainConfig
    from bigrasp.training.bspn_trainer import BSPNTrainConfig
    from bigrasp.training.correction_trainer import CorrectionConfig
    from bigrasp.training.sspn_trainer import SSPNConfig

    if "data" in cfg:
        from bigrasp.datasets import DataConfig
        data = from_mapping(DataConfig, cfg["data"], "data")
        if data.source == "meshes":
            data.mesh_folder()
    runner = cfg.get("runner") or {}
    if runner.get("kind") == "dask" and not runner.get("address") and not int(runner.get("workers", 2)) >= 1:
        raise InputError("config runner.workers", f"a local Dask cluster needs >= 1 worker, got {runner['workers']}")
    _at_least(cfg, (("seed", 0), ("runner.workers", 1), ("grasp.objects_per_category", 1), ("grasp.workers", 1),
                    ("ablate.gallery_objects", 0)))
    tau_c = (cfg.get("inference") or {}).get("tau_c")
    if tau_c is not None and not 0.0 <= float(tau_c) <= 1.0:
        raise InputError("config inference.tau_c", f"must be in [0, 1], got {tau_c}")
    if "bench" in cfg:
        from bigrasp.bench import BenchConfig
        from_mapping(BenchConfig, cfg["bench"], "bench")
    train = cfg.get("train") or {}
    for key, cls in (("sspn", SSPNConfig), ("correction", CorrectionConfig), ("bspn", BSPNTrainConfig)):
        if key in train:
            from_mapping(cls, train[key], f"train.{key}")
    if "bcpn" in train:
        from_mapping(BCPNTrainConfig, {**train["bcpn"], "aux": train.get("bspn", {})}, "train.bcpn")
    if "retrain" in cfg:
        from_mapping(RetrainConfig, cfg["retrain"], "retrain")
    inference = cfg.get("inference") or {}
    if "contacts" in inference:
        from bigrasp.contacts import ContactConfig
        from_mapping(ContactConfig, inference["contacts"], "inference.contacts")
    if "refine" in inference:
        from bigrasp.refinement import RefineConfig
        from_mapping(RefineConfig, inference["refine"], "inference.refine")
    for group, cls in _annotation_groups():
        if group in cfg:
            from_mapping(cls, cfg[group], group)
    if cfg.get("grasp"):
        from bigrasp.grasp.study import study_config
        study_config(cfg["grasp"])
        split = cfg["grasp"].get("split", "test")
        if split not in ("test", "val"):
            raise InputError("config grasp.split", f"expected 'test' or 'val', got {split!r}")
