"""Plain-dict helpers for variants of a resolved configuration: flatten/diff, deep merge, seeds."""
from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from typing import Any


def flat(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping) and v:
            out.update(flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def diff_flat(a: Mapping[str, Any], b: Mapping[str, Any]) -> dict[str, tuple[Any, Any]]:
    """``{dotted key: (value in a, value in b)}`` for every leaf that differs (a missing leaf is None)."""
    fa, fb = flat(a), flat(b)
    return {k: (fa.get(k), fb.get(k)) for k in sorted(set(fa) | set(fb)) if fa.get(k) != fb.get(k)}


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``base`` with ``over`` merged in: mappings recursively, any other value replaced."""
    out = copy.deepcopy(dict(base))
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def set_flat(d: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``d`` with dotted keys set (intermediate mappings created as needed)."""
    out = copy.deepcopy(dict(d))
    for key, v in values.items():
        node = out
        *head, last = key.split(".")
        for part in head:
            node = node.setdefault(part, {})
        node[last] = copy.deepcopy(v)
    return out


def with_seed(cfg: Mapping[str, Any], seed: int, seed_keys: Iterable[str]) -> dict[str, Any]:
    """``cfg`` with every seed-derived key (e.g. ``train.sspn.seed``, found by the caller as the keys
    that change with the top-level seed) set to ``seed``."""
    return set_flat(cfg, {k: int(seed) for k in seed_keys})
