"""Object files: one mapping of a spec dataclass's fields, or a set ``objects: [...]``.

Each robot declares its own spec dataclass (:class:`slipkit.pivot.objects.ObjectSpec`,
:class:`slipkit.hand.objects.HandObjectSpec`); the file rules are the same for both and live
here. Unknown fields and values out of range are refused with the field's name and range.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypeVar

from slipkit.core.config import ConfigError, from_dict, load_mapping, short_repr, to_dict

__all__ = ["load_spec", "load_spec_set", "spec_set_yaml", "MAX_OBJECTS"]

#: Object sets with more objects than this are refused.
MAX_OBJECTS = 10000

T = TypeVar("T")


def load_spec(cls: type[T], path: str | Path, set_loader: str = "load_object_set") -> T:
    """Load one spec of dataclass ``cls`` from a YAML/JSON file (a mapping of its fields)."""
    data = load_mapping(path)
    if "objects" in data:
        raise ConfigError(f"file {Path(path).name!r} holds an object set: use {set_loader}")
    return _spec_from(cls, data, Path(path).name)


def load_spec_set(cls: type[T], path: str | Path) -> list[T]:
    """Load a set (``objects: [...]``) or a single spec of dataclass ``cls`` from a file."""
    data = load_mapping(path)
    name = Path(path).name
    if "objects" not in data:
        return [_spec_from(cls, data, name)]
    extra = sorted(set(data) - {"objects"})
    if extra:
        raise ConfigError(f"file {name!r}: unknown top-level field {extra[0]!r}; allowed: objects")
    items = data["objects"]
    if not isinstance(items, list) or not items:
        raise ConfigError(f"file {name!r}: objects must be a non-empty list")
    bad = next((i for i, item in enumerate(items) if not isinstance(item, dict)), None)
    if bad is not None:
        raise ConfigError(f"file {name!r}: objects[{bad}] must be a mapping of fields")
    if len(items) > MAX_OBJECTS:
        raise ConfigError(f"file {name!r}: {len(items)} objects; at most {MAX_OBJECTS}")
    specs = [_spec_from(cls, item, name, f"objects[{i}]") for i, item in enumerate(items)]
    seen: dict[str, int] = {}
    for i, s in enumerate(specs):  # linear: one pass over a dict
        if s.name in seen:
            raise ConfigError(
                f"file {name!r}: object name {short_repr(s.name)} appears more than once "
                f"(objects[{seen[s.name]}] and objects[{i}])"
            )
        seen[s.name] = i
    return specs


def _spec_from(cls: type[T], data: dict, file_name: str, where: str = "") -> T:
    try:
        return from_dict(cls, data, where)
    except ConfigError as err:
        raise ConfigError(f"file {file_name!r}: {err}") from None


def spec_set_yaml(specs: Sequence[Any], comment: str = "") -> str:
    """An object set file (``objects: [...]``) of ``specs``, as YAML text that
    :func:`load_spec_set` reads back to equal specs; ``comment`` heads it (``# ...`` lines)."""
    import yaml  # loaded with the config module's loader; the dumper only here

    class _Dumper(yaml.SafeDumper):
        def ignore_aliases(self, data: Any) -> bool:  # our loader refuses aliases
            return True

    doc = {"objects": [to_dict(s) for s in specs]}
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + yaml.dump(doc, Dumper=_Dumper, sort_keys=False, default_flow_style=False)
