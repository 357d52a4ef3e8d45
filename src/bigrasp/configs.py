"""Plain mappings (the resolved Hydra config) to the library's typed dataclasses, strictly:
an unknown key or a wrongly typed value is an ``InputError`` naming the config key."""
from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from .errors import InputError

T = TypeVar("T")


def _field_default(f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None if f.default is dataclasses.MISSING else f.default


def from_mapping(cls: type[T], mapping: Mapping[str, Any] | None, where: str, base: T | None = None) -> T:
    """Build ``cls`` from ``mapping``; missing keys take the dataclass defaults (or ``base``'s values).

    A nested mapping updates the field's *default* instance, not a fresh one of its type: a
    ``default_factory`` that tunes a component (the grasp study's lift test, say) keeps its
    settings when one key of it is overridden."""
    mapping = dict(mapping or {})
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise InputError(f"config {where}.{unknown[0]}",
                         f"unknown key; known keys: {', '.join(sorted(fields))}")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, value in mapping.items():
        hint = hints.get(name, Any)
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            default = getattr(base, name) if base is not None else _field_default(fields[name])
            kwargs[name] = from_mapping(hint, value, f"{where}.{name}",
                                        default if isinstance(default, hint) else None)
        else:
            kwargs[name] = _check(value, hint, f"{where}.{name}")
    obj = dataclasses.replace(base, **kwargs) if base is not None else cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if callable(validate):
        try:
            validate()
        except ValueError as exc:
            raise InputError(f"config {where}", str(exc)) from exc
    return obj


def _check(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any or hint is object:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _check(value, a, where)
            except InputError as exc:
                errors.append(exc)
        raise errors[0] if errors else InputError(f"config {where}", "bad value")
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise InputError(f"config {where}", f"expected a list, got {value!r}")
        inner = args[0] if args else Any
        items = [_check(v, inner, where) for v in value]
        return tuple(items) if origin is tuple else items
    if origin is dict or hint is dict:
        if not isinstance(value, Mapping):
            raise InputError(f"config {where}", f"expected a mapping, got {value!r}")
        return dict(value)
    if hint is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if hint is int and isinstance(value, bool):
        raise InputError(f"config {where}", f"expected an integer, got {value!r}")
    if isinstance(hint, type) and not isinstance(value, hint):
        raise InputError(f"config {where}", f"expected {hint.__name__}, got {value!r}")
    return value


def to_mapping(obj: Any) -> dict:
    return dataclasses.asdict(obj)


def require_unit(obj: Any, where: str, names: tuple[str, ...]) -> None:
    """``ValueError`` naming ``where.<name>`` unless each of ``names`` lies in [0, 1] (NaN fails)."""
    for name in names:
        value = getattr(obj, name)
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{where}.{name} must be in [0, 1], got {value}")


def require_positive(obj: Any, where: str, names: tuple[str, ...], optional: tuple[str, ...] = (), *,
                     allow_zero: bool = False) -> None:
    """``ValueError`` naming ``where.<name>`` unless each of ``names`` (and each of ``optional`` that is
    not None) is > 0, or >= 0 with ``allow_zero`` (NaN fails either): for a config's ``validate``
    (epochs, batch sizes, rates, times)."""
    for name in names + tuple(n for n in optional if getattr(obj, n) is not None):
        value = getattr(obj, name)
        if not (value >= 0 if allow_zero else value > 0):
            raise ValueError(f"{where}.{name} must be {'>=' if allow_zero else '>'} 0, got {value}")
