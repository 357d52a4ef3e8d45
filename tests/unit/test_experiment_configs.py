"""The ablation variants of conf/experiment/ compose with Hydra and differ from `full` exactly where
the paper's Sec. 4.2 says."""
from __future__ import annotations

import pytest
import torch

from bigrasp.experiments import deep_merge, diff_flat, set_flat, with_seed
from bigrasp.flows.config import compose

PAPER = {
    "baseline1": {"train.bspn.variant_vectors_only": True},     # only E1-D3 with L_c
    "baseline2": {"train.bspn.gt_vectors": "right_only"},       # right-hand vectors only as GT
    "baseline3": {"train.bspn.use_la2": False},                  # no L_a2
    "baseline4": {"train.bspn.la2_psi": False},                  # L_a2 without psi
    "baseline5": {"train.bspn.iterative": False},                # no iterative learning
    "baseline6": {"train.bspn.use_lp": False},                   # no L_p
    "baseline7": {"inference.use_refinement": False},            # no refinement at test time
}


@pytest.fixture(scope="module")
def full() -> dict:
    return compose(["+experiment=full"])[0]


def test_full_is_the_default_configuration(full):
    plain = compose([])[0]
    assert full["variant"] == "full"
    assert diff_flat(full, plain) == {"variant": ("full", None)}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_variant_differs_from_full_exactly_in_the_paper_switch(name, full):
    cfg = compose([f"+experiment={name}"])[0]
    assert cfg["variant"] == name
    diff = {k: v for k, v in diff_flat(cfg, full).items() if k != "variant"}
    assert {k: a for k, (a, _) in diff.items()} == PAPER[name]
    assert all(b is not None and b != a for a, b in diff.values())  # the full model has the switch on


def test_variants_compose_with_other_overrides():
    cfg = compose(["+experiment=baseline6", "seed=3", "train.bspn.epochs=5"])[0]
    assert cfg["train"]["bspn"]["use_lp"] is False and cfg["train"]["bspn"]["seed"] == 3
    assert cfg["train"]["bspn"]["epochs"] == 5


def test_overlay_helpers():
    base = {"a": {"b": 1, "c": [1, 2]}, "seed": 0, "t": {"seed": 0}}
    assert deep_merge(base, {"a": {"b": 2}}) == {"a": {"b": 2, "c": [1, 2]}, "seed": 0, "t": {"seed": 0}}
    assert set_flat(base, {"a.d.e": 5})["a"]["d"] == {"e": 5}
    assert with_seed(base, 7, ["seed", "t.seed"])["t"]["seed"] == 7 and base["t"]["seed"] == 0
    assert diff_flat(base, deep_merge(base, {"a": {"c": [3]}})) == {"a.c": ([1, 2], [3])}


def test_the_device_setting_is_checked_when_the_config_is_composed():
    from bigrasp.errors import InputError

    assert compose([])[0]["device"] == "cpu"
    assert compose(["device=auto"])[0]["device"] == "auto"
    with pytest.raises(InputError, match="config device"):
        compose(["device=tpu"])
    if not torch.cuda.is_available():
        with pytest.raises(InputError, match="no CUDA device"):
            compose(["device=cuda"])
