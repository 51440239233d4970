"""Validated dataclass configs.

Every number a user may change lives in a dataclass whose fields are declared with
:func:`param`: a default, a unit, a one-line doc and an allowed range. ``__post_init__``
calls :func:`validate`, so a config can never exist with a value out of range, and
:func:`from_dict` refuses unknown fields. Errors name the field (dotted path), the
offending value and the allowed range.

Files are parsed safely: JSON with :mod:`json`, YAML with ``yaml.safe_load`` only.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

__all__ = [
    "ConfigError",
    "param",
    "validate",
    "from_dict",
    "to_dict",
    "load_mapping",
    "describe",
    "field_info",
]

T = TypeVar("T")


class ConfigError(ValueError):
    """A config value, field name or file is not acceptable. The message names the field."""


def param(
    default: Any,
    *,
    unit: str = "",
    doc: str = "",
    ge: float | None = None,
    le: float | None = None,
    gt: float | None = None,
    lt: float | None = None,
    choices: tuple[Any, ...] | None = None,
) -> Any:
    """Declare a config field with its unit, documentation and allowed range."""
    meta = {"unit": unit, "doc": doc, "ge": ge, "le": le, "gt": gt, "lt": lt, "choices": choices}
    if isinstance(default, (list, dict, set)):
        raise TypeError("mutable defaults: use a tuple")
    if dataclasses.is_dataclass(default):
        return dataclasses.field(default_factory=lambda: default, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _range_text(meta: dict) -> str:
    if meta.get("choices") is not None:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo = "(" if meta.get("gt") is not None else "["
    hi = ")" if meta.get("lt") is not None else "]"
    low = meta.get("gt") if meta.get("gt") is not None else meta.get("ge")
    high = meta.get("lt") if meta.get("lt") is not None else meta.get("le")
    low_s = "-inf" if low is None else f"{low:g}"
    high_s = "inf" if high is None else f"{high:g}"
    unit = f" {meta['unit']}" if meta.get("unit") else ""
    return f"{lo}{low_s}, {high_s}{hi}{unit}"


def _check_number(path: str, value: Any, meta: dict) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{path} = {value!r} must be a number in {_range_text(meta)}")
    if not math.isfinite(value):
        raise ConfigError(f"{path} = {value!r} must be finite, in {_range_text(meta)}")
    bad = (
        (meta.get("ge") is not None and value < meta["ge"])
        or (meta.get("le") is not None and value > meta["le"])
        or (meta.get("gt") is not None and value <= meta["gt"])
        or (meta.get("lt") is not None and value >= meta["lt"])
    )
    if bad:
        raise ConfigError(f"{path} = {value!r} is out of range: allowed {_range_text(meta)}")


def validate(obj: Any, path: str = "") -> None:
    """Check every field of a config dataclass (recursively) against its declared range."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        where = f"{path}.{f.name}" if path else f.name
        meta = dict(f.metadata)
        if dataclasses.is_dataclass(value):
            validate(value, where)
            continue
        if meta.get("choices") is not None:
            if value not in meta["choices"]:
                raise ConfigError(f"{where} = {value!r} is not allowed: {_range_text(meta)}")
            continue
        has_range = any(meta.get(k) is not None for k in ("ge", "le", "gt", "lt"))
        if isinstance(value, tuple):
            if has_range:
                for i, item in enumerate(value):
                    _check_number(f"{where}[{i}]", item, meta)
            continue
        if has_range:
            _check_number(where, value, meta)


def _resolve_hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _coerce(path: str, value: Any, hint: Any) -> Any:
    """Turn a parsed JSON/YAML value into the field's declared type (no code execution)."""
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(f"{path} must be a mapping of fields, got {type(value).__name__}")
        return from_dict(hint, value, path)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _coerce(path, value, args[0])
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path} must be a list, got {type(value).__name__}")
        args = typing.get_args(hint)
        item_hint = args[0] if args else Any
        return tuple(_coerce(f"{path}[{i}]", v, item_hint) for i, v in enumerate(value))
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path} = {value!r} must be a number")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{path} = {value!r} must be an integer")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path} = {value!r} must be true or false")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path} = {value!r} must be a string")
        return value
    return value


def from_dict(cls: type[T], data: dict[str, Any], path: str = "") -> T:
    """Build config ``cls`` from a plain mapping, refusing unknown fields."""
    if not isinstance(data, dict):
        raise ConfigError(f"{path or cls.__name__} must be a mapping, got {type(data).__name__}")
    hints = _resolve_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - names)
    if unknown:
        where = f"{path}." if path else ""
        raise ConfigError(
            f"unknown field {where}{unknown[0]!s}; allowed fields of {cls.__name__}: "
            + ", ".join(sorted(names))
        )
    kwargs = {}
    for key, value in data.items():
        where = f"{path}.{key}" if path else key
        kwargs[key] = _coerce(where, value, hints[key])
    try:
        obj = cls(**kwargs)
    except ConfigError as err:
        if path and not str(err).startswith(path):
            raise ConfigError(f"{path}.{err}") from None
        raise
    return obj


def to_dict(obj: Any) -> dict[str, Any]:
    """Plain, JSON-ready mapping of a config (tuples become lists)."""

    def conv(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (tuple, list)):
            return [conv(x) for x in v]
        return v

    return conv(obj)


def load_mapping(path: str | Path) -> dict[str, Any]:
    """Read a YAML or JSON file into a mapping, safely (no object construction)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"file {str(p)!r} does not exist")
    text = p.read_text(encoding="utf-8")
    suffix = p.suffix.lower()
    try:
        if suffix == ".json":
            data = json.loads(text)
        elif suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            raise ConfigError(f"file {p.name!r}: unsupported extension, use .yaml, .yml or .json")
    except ConfigError:
        raise
    except Exception as err:  # parse errors of either format
        detail = " ".join(str(err).split())  # one line, whatever the parser printed
        raise ConfigError(f"file {p.name!r} could not be parsed: {detail}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"file {p.name!r} must hold a mapping at the top level")
    return data


def describe(cls: type, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """Rows (field, default, allowed range, doc) for documentation and ``slipkit config``."""
    rows = []
    hints = _resolve_hints(cls)
    for f in dataclasses.fields(cls):
        name = f"{prefix}{f.name}"
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            rows.extend(describe(hint, prefix=name + "."))
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        meta = dict(f.metadata)
        has_range = meta.get("choices") is not None or any(
            meta.get(k) is not None for k in ("ge", "le", "gt", "lt")
        )
        rows.append(
            (name, repr(default), _range_text(meta) if has_range else "", meta.get("doc", ""))
        )
    return rows


def field_info(cls: type, dotted: str) -> tuple[Any, dict]:
    """The type hint and the ``param`` metadata of a (dotted) field of config ``cls``."""
    head, _, rest = dotted.partition(".")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if head not in fields:
        raise ConfigError(
            f"unknown field {head!r} of {cls.__name__}; allowed: " + ", ".join(sorted(fields))
        )
    hint = _resolve_hints(cls)[head]
    if rest:
        if not dataclasses.is_dataclass(hint):
            raise ConfigError(f"field {head!r} of {cls.__name__} has no sub-fields")
        return field_info(hint, rest)
    return hint, dict(fields[head].metadata)
