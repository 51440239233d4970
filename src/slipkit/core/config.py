"""Validated dataclass configs.

Every number a user may change lives in a dataclass whose fields are declared with
:func:`param`: a default, a unit, a one-line doc and an allowed range. ``__post_init__``
calls :func:`validate`, so a config can never exist with a value out of range, and
:func:`from_dict` refuses unknown fields. Errors name the field (dotted path), the
offending value and the allowed range.

Files are parsed safely and in linear time (:func:`load_mapping`): at most
:data:`MAX_FILE_BYTES`, UTF-8, JSON with :mod:`json`, YAML with a safe loader that refuses
aliases (no alias bombs), duplicate keys and non-string keys, and reads YAML 1.2 numbers
such as ``4e-3`` as numbers. Every error names the file (and line) or the field, and is
bounded in length.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

__all__ = [
    "MAX_FILE_BYTES",
    "ConfigError",
    "param",
    "validate",
    "from_dict",
    "to_dict",
    "load_mapping",
    "parse_yaml",
    "short_repr",
    "describe",
    "field_info",
]

T = TypeVar("T")

#: Config, object and calibration files larger than this are refused.
MAX_FILE_BYTES = 2 * 1024 * 1024
#: Integers in configs are at most this large in magnitude (seeds, counts).
_MAX_INT = 2**63 - 1


class ConfigError(ValueError):
    """A config value, field name or file is not acceptable. The message names the field."""


def short_repr(value: Any, limit: int = 80) -> str:
    """``repr(value)``, cut to ``limit`` characters (error messages stay short)."""
    try:
        text = repr(value)
    except Exception:  # a value whose repr fails
        text = f"<{type(value).__name__}>"
    if len(text) > limit:
        return text[: limit - 3] + "..."
    return text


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
        raise ConfigError(f"{path} = {short_repr(value)} must be a number in {_range_text(meta)}")
    if isinstance(value, int) and abs(value) > _MAX_INT:
        raise ConfigError(
            f"{path} = {short_repr(value)} is out of range: allowed {_range_text(meta)}, at most 2^63 - 1"
        )
    if not math.isfinite(value):
        raise ConfigError(f"{path} = {value!r} must be finite, in {_range_text(meta)}")
    bad = (
        (meta.get("ge") is not None and value < meta["ge"])
        or (meta.get("le") is not None and value > meta["le"])
        or (meta.get("gt") is not None and value <= meta["gt"])
        or (meta.get("lt") is not None and value >= meta["lt"])
    )
    if bad:
        raise ConfigError(
            f"{path} = {short_repr(value)} is out of range: allowed {_range_text(meta)}"
        )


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
            if not _hashable(value) or value not in meta["choices"]:
                raise ConfigError(
                    f"{where} = {short_repr(value)} is not allowed: {_range_text(meta)}"
                )
            continue
        has_range = any(meta.get(k) is not None for k in ("ge", "le", "gt", "lt"))
        if isinstance(value, tuple):
            if has_range:
                for i, item in enumerate(value):
                    _check_number(f"{where}[{i}]", item, meta)
            continue
        if has_range:
            _check_number(where, value, meta)


def _hashable(value: Any) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


@functools.cache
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
            raise ConfigError(f"{path} = {short_repr(value)} must be a number")
        if isinstance(value, int) and abs(value) > _MAX_INT:
            raise ConfigError(f"{path} = {short_repr(value)} is too large a number")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer() and abs(value) <= _MAX_INT:
                return int(value)
            raise ConfigError(f"{path} = {short_repr(value)} must be an integer")
        if abs(value) > _MAX_INT:
            raise ConfigError(f"{path} = {short_repr(value)} is too large: at most 2^63 - 1")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path} = {short_repr(value)} must be true or false")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path} = {short_repr(value)} must be a string")
        if len(value) > 4096:
            raise ConfigError(f"{path}: a string of {len(value)} characters; at most 4096")
        return value
    return value


def from_dict(cls: type[T], data: dict[str, Any], path: str = "") -> T:
    """Build config ``cls`` from a plain mapping, refusing unknown fields."""
    if not isinstance(data, dict):
        raise ConfigError(f"{path or cls.__name__} must be a mapping, got {type(data).__name__}")
    hints = _resolve_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    where = f"{path}." if path else ""
    bad_key = next((k for k in data if not isinstance(k, str)), None)
    if bad_key is not None:
        raise ConfigError(f"{where}{short_repr(bad_key)}: field names must be strings")
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"unknown field {where}{short_repr(unknown[0])[1:-1]}; allowed fields of "
            f"{cls.__name__}: " + ", ".join(sorted(names))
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


def _yaml_loader():
    """A safe YAML loader: no aliases, no duplicate or non-string keys, YAML 1.2 floats."""
    import re

    import yaml

    base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

    class Loader(base):  # type: ignore[misc, valid-type]
        def construct_object(self, node, deep=False):
            # a node met twice is an alias (*name): refused, so no alias bomb expands
            if node in self.constructed_objects or node in self.recursive_objects:
                line = node.start_mark.line + 1
                raise ConfigError(f"line {line}: YAML aliases (*name) are not allowed")
            return super().construct_object(node, deep=deep)

        def construct_mapping(self, node, deep=False):
            seen: set[str] = set()
            for key_node, _ in node.value:
                line = key_node.start_mark.line + 1
                if not (
                    isinstance(key_node, yaml.ScalarNode)
                    and key_node.tag == "tag:yaml.org,2002:str"
                ):
                    value = getattr(key_node, "value", "?")
                    raise ConfigError(f"line {line}: key {short_repr(value)} must be a string")
                if key_node.value in seen:
                    raise ConfigError(f"line {line}: duplicate key {short_repr(key_node.value)}")
                seen.add(key_node.value)
            return super().construct_mapping(node, deep=deep)

    # YAML 1.2 floats: 4e-3, 1E5, .5 (YAML 1.1 needs a dot and a signed exponent)
    float_re = re.compile(
        r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?|\.[0-9_]+(?:[eE][-+]?[0-9]+)?"
        r"|\.(?:inf|Inf|INF)|[-+]\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
    )
    Loader.yaml_implicit_resolvers = {
        k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:float"]
        for k, v in base.yaml_implicit_resolvers.items()
    }
    Loader.add_implicit_resolver("tag:yaml.org,2002:float", float_re, list("-+0123456789."))
    # integers must still resolve as int: the int resolver is checked first
    for resolvers in Loader.yaml_implicit_resolvers.values():
        resolvers.sort(key=lambda r: r[0] != "tag:yaml.org,2002:int")
    return Loader


_LOADER = None


def parse_yaml(text: str) -> Any:
    """YAML text to plain data with the safe loader of :func:`load_mapping`."""
    import yaml

    global _LOADER
    if _LOADER is None:
        _LOADER = _yaml_loader()
    return yaml.load(text, Loader=_LOADER)  # noqa: S506 - a SafeLoader subclass


def _decoded(raw: bytes, name: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise ConfigError(
            f"file {name!r} is not UTF-8 text (byte {err.start}, line {line})"
        ) from None


def load_mapping(path: str | Path, max_bytes: int = MAX_FILE_BYTES) -> dict[str, Any]:
    """Read a YAML or JSON file into a mapping, safely (no object construction, no
    aliases, no duplicate keys), at most ``max_bytes``; errors name the file and line."""
    p = Path(path)
    name = short_repr(p.name, 60)[1:-1]
    suffix = p.suffix.lower()
    if suffix not in (".json", ".yaml", ".yml"):
        raise ConfigError(f"file {name!r}: unsupported extension, use .yaml, .yml or .json")
    try:
        if not p.is_file():
            raise ConfigError(f"file {short_repr(str(p), 120)} does not exist or is not a file")
        size = p.stat().st_size
        if size > max_bytes:
            raise ConfigError(
                f"file {name!r} is {size / 2**20:.1f} MB: at most {max_bytes / 2**20:.0f} MB"
            )
        raw = p.read_bytes()[: max_bytes + 1]
    except OSError as err:
        raise ConfigError(f"file {name!r} cannot be read ({err.strerror or err})") from None
    text = _decoded(raw, name)
    try:
        data = (
            json.loads(text, object_pairs_hook=_json_pairs)
            if suffix == ".json"
            else parse_yaml(text)
        )
    except ConfigError as err:
        raise ConfigError(f"file {name!r}: {err}") from None
    except Exception as err:  # parse errors of either format
        detail = short_repr(" ".join(str(err).split()), 300)[1:-1]  # one line, bounded
        raise ConfigError(f"file {name!r} could not be parsed: {detail}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"file {name!r} must hold a mapping at the top level")
    return data


def _json_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ConfigError(f"duplicate key {short_repr(key)}")
        out[key] = value
    return out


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
