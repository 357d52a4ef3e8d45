from dataclasses import dataclass, field

import pytest

from bigrasp.configs import from_mapping
from bigrasp.datasets import DataConfig
from bigrasp.errors import InputError


@dataclass
class Inner:
    a: int = 1
    b: float = 0.5


@dataclass
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)
    tags: list[str] = field(default_factory=list)
    opt: int | None = None


def test_defaults_and_nested_values():
    o = from_mapping(Outer, {"inner": {"b": 2}, "tags": ["p"], "opt": 3}, "cfg")
    assert o.inner.a == 1 and o.inner.b == 2.0 and isinstance(o.inner.b, float)
    assert o.tags == ["p"] and o.opt == 3


def test_unknown_key_names_the_key():
    with pytest.raises(InputError, match=r"config cfg.inner.zzz: unknown key"):
        from_mapping(Outer, {"inner": {"zzz": 1}}, "cfg")


def test_wrong_type_names_the_key():
    with pytest.raises(InputError, match=r"config cfg.inner.a: expected int"):
        from_mapping(Outer, {"inner": {"a": "three"}}, "cfg")
    with pytest.raises(InputError, match=r"expected an integer"):
        from_mapping(Inner, {"a": True}, "cfg")


def test_validate_is_called():
    with pytest.raises(InputError, match="unknown"):
        from_mapping(DataConfig, {"categories": ["mug", "spaceship"]}, "data")
    with pytest.raises(InputError, match="data.path"):
        from_mapping(DataConfig, {"source": "meshes"}, "data")


def test_train_split_leaves_a_test_object():
    cfg = DataConfig(objects_per_category=3, train_per_category=3)
    assert cfg.n_train("mug") == 2
    cfg = DataConfig(train_categories=["mug"])
    assert cfg.n_train("pan") == 0 and cfg.n_train("mug") == cfg.train_per_category == 6


def _tuned() -> Inner:
    return Inner(a=7, b=8.0)


@dataclass
class Tuned:
    inner: Inner = field(default_factory=_tuned)


def test_a_nested_override_updates_the_tuned_default_not_a_fresh_instance():
    # the grasp study's lift test and optimiser are tuned default factories: overriding one key
    # (study.lift.solver_iterations) must keep the others (they silently reset before)
    assert from_mapping(Tuned, {"inner": {"b": 2.0}}, "cfg").inner == Inner(a=7, b=2.0)
    assert from_mapping(Tuned, {}, "cfg").inner == Inner(a=7, b=8.0)
    assert from_mapping(Outer, {"inner": {"b": 2}}, "cfg").inner == Inner(a=1, b=2.0)
