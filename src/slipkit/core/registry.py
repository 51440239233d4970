"""The task registry: one decorator ties a task name, its config class and its runner.

A robot package declares its runnable tasks (evaluations, the main job, data collection,
training) in its ``experiments/tasks.py``::

    @task("pivot", config=PivotTaskConfig, help="stop the bar at target angles",
          flags={"seed": "evaluation.seed", "trials": "evaluation.trials_per_target"})
    def run_pivot(cfg: PivotTaskConfig, run_dir: Path, executor: ExecutorConfig) -> None: ...

The config class is a validated dataclass (:mod:`slipkit.core.config`) holding everything
the run depends on, so the ``config.json`` a run writes (:func:`config_document`) fed back
with ``--config`` repeats the run. Its ``quick()`` method, if it has one, returns the small
preset of ``--quick`` (the one quick mechanism). ``flags`` maps command-line options to
dotted config fields (or to a function ``(cfg, value) -> cfg``); :func:`build_config` applies
them. :mod:`slipkit.registry` imports the robots' task modules; ``slipkit.cli`` reads it.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slipkit.core.config import ConfigError, from_dict, load_mapping, to_dict
from slipkit.core.objects import load_spec, load_spec_set

__all__ = [
    "TaskSpec",
    "Robot",
    "declare_robot",
    "robots",
    "task",
    "tasks_of",
    "command_names",
    "get_task",
    "build_config",
    "set_field",
    "config_document",
    "config_from_document",
]

Override = str | Callable[[Any, Any], Any]


@dataclass(frozen=True)
class TaskSpec:
    """One runnable task: ``slipkit <command> --task <name>`` (or the command itself)."""

    name: str
    command: str
    config: type
    run: Callable[..., Any]
    help: str = ""
    flags: Mapping[str, Override] = field(default_factory=dict)
    #: "" : the CLI makes a new time-stamped run folder under ``--out`` (default ``runs``).
    #: A field name: the run's folder is that (string) field of the config, which ``--out``
    #: sets (a resumable dataset of ``collect``), so ``config.json`` records it.
    output_field: str = ""
    #: the runner continues an interrupted run in the same folder (``--resume RUN_DIR``):
    #: it reads back what the folder holds and runs only what is missing
    resumable: bool = False
    #: ``viewer(run_dir, trial, show=True)``: replays trial ``trial`` of a run of this task
    #: (``slipkit view``); None: the task has no viewer.
    viewer: Callable[..., Any] | None = None
    #: a flag that selects this task when ``--task`` is not given (``slipkit collect
    #: --hardware hw.yaml``); a command's one task without it is its default task
    selected_by: str = ""


@dataclass(frozen=True)
class Robot:
    """A robot package's declarations that the CLI reads besides its tasks."""

    name: str
    object_spec: type
    world_config: type
    #: ``sample_objects(n, seed) -> specs``: draws ``n`` objects from the robot's documented
    #: object distribution (``slipkit objects sample``); None: the robot has none
    sample_objects: Callable[[int, int], Sequence[Any]] | None = None


_TASKS: dict[tuple[str, str], TaskSpec] = {}
_ROBOTS: dict[str, Robot] = {}


def task(
    name: str,
    *,
    config: type,
    command: str = "evaluate",
    help: str = "",
    flags: Mapping[str, Override] | None = None,
    output_field: str = "",
    resumable: bool = False,
    viewer: Callable[..., Any] | None = None,
    selected_by: str = "",
) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Register ``fn(cfg, run_dir, executor_config)`` as task ``name`` of ``command``."""
    if not dataclasses.is_dataclass(config):
        raise TypeError(f"task {name!r}: config must be a dataclass")
    if output_field and output_field not in {f.name for f in dataclasses.fields(config)}:
        raise TypeError(f"task {name!r}: output_field {output_field!r} is not a config field")
    if selected_by and selected_by not in (flags or {}):
        raise TypeError(f"task {name!r}: selected_by {selected_by!r} is not one of its flags")

    def deco(fn: Callable[..., Any]) -> Callable[..., Any]:
        key = (command, name)
        if key in _TASKS and _TASKS[key].run is not fn:
            raise ValueError(f"task {command} {name!r} is registered twice")
        _TASKS[key] = TaskSpec(
            name,
            command,
            config,
            fn,
            help,
            dict(flags or {}),
            output_field,
            resumable,
            viewer,
            selected_by,
        )
        return fn

    return deco


def declare_robot(
    name: str,
    *,
    object_spec: type,
    world_config: type,
    sample_objects: Callable[[int, int], Sequence[Any]] | None = None,
) -> Robot:
    """Declare a robot: its object schema (``check-objects``), world config (``config``)
    and object distribution (``objects sample``)."""
    robot = Robot(name, object_spec, world_config, sample_objects)
    _ROBOTS[name] = robot
    return robot


def robots() -> dict[str, Robot]:
    """The declared robots, by name (sorted)."""
    return dict(sorted(_ROBOTS.items()))


def tasks_of(command: str) -> dict[str, TaskSpec]:
    """The registered tasks of one command, by name (sorted)."""
    return {n: s for (c, n), s in sorted(_TASKS.items()) if c == command}


def command_names() -> list[str]:
    """Every command that has at least one registered task (sorted)."""
    return sorted({c for c, _ in _TASKS})


def get_task(command: str, name: str) -> TaskSpec:
    known = tasks_of(command)
    if name not in known:
        allowed = ", ".join(known) or "(none)"
        raise ConfigError(f"--task {name!r} is not known for {command}; allowed: {allowed}")
    return known[name]


def _field_hint(cls: type, name: str) -> Any:
    hints = typing.get_type_hints(cls)
    if name not in hints:
        names = ", ".join(f.name for f in dataclasses.fields(cls))
        raise ConfigError(f"unknown field {name!r} of {cls.__name__}; allowed: {names}")
    return hints[name]


def _convert(where: str, value: Any, hint: Any) -> Any:
    """A command-line value for a field: object files load into tuples of spec dataclasses."""
    if typing.get_origin(hint) is tuple and isinstance(value, (str, Path)):
        args = typing.get_args(hint)
        if args and dataclasses.is_dataclass(args[0]):
            return tuple(load_spec_set(args[0], value))
    if dataclasses.is_dataclass(hint) and isinstance(value, (str, Path)):
        return load_spec(hint, value)
    if typing.get_origin(hint) is tuple and isinstance(value, list):
        return tuple(value)
    return value


def set_field(cfg: Any, dotted: str, value: Any) -> Any:
    """A copy of config ``cfg`` with the dotted field set (validated on construction)."""
    head, _, rest = dotted.partition(".")
    hint = _field_hint(type(cfg), head)
    if rest:
        try:
            inner = set_field(getattr(cfg, head), rest, value)
        except ConfigError as err:  # a field's own message: name it by its full path
            if not str(err).startswith(rest.partition(".")[0]):
                raise
            raise ConfigError(f"{head}.{err}") from None
        return dataclasses.replace(cfg, **{head: inner})
    return dataclasses.replace(cfg, **{head: _convert(dotted, value, hint)})


def build_config(
    spec: TaskSpec,
    config_file: str | Path | None = None,
    quick: bool = False,
    overrides: Mapping[str, Any] | None = None,
) -> Any:
    """The task's config: the file (or the defaults), then ``--quick``, then the flags.

    ``overrides`` maps flag names of ``spec.flags`` to values; None means "not given".
    """
    cfg = config_from_document(spec, load_mapping(config_file)) if config_file else spec.config()
    if quick:
        if not hasattr(cfg, "quick"):
            raise ConfigError(f"--quick: task {spec.name!r} has no quick preset")
        cfg = cfg.quick()
    for flag, value in (overrides or {}).items():
        if value is None:
            continue
        option = "--" + flag.replace("_", "-")
        target = spec.flags.get(flag)
        if target is None:
            raise ConfigError(f"{option} does not apply to task {spec.name!r}")
        try:
            cfg = target(cfg, value) if callable(target) else set_field(cfg, target, value)
        except ConfigError as err:
            raise ConfigError(f"{option}: {err}") from None
    return cfg


def config_document(spec: TaskSpec, cfg: Any) -> dict[str, Any]:
    """The ``config.json`` of a run: the command, the task and the full config."""
    return {"command": spec.command, "task": spec.name, "config": to_dict(cfg)}


def config_from_document(spec: TaskSpec, doc: Mapping[str, Any]) -> Any:
    """The config of a ``config.json`` written by :func:`config_document` (command and task
    checked), or a bare mapping of the task config's fields."""
    if not isinstance(doc, Mapping):
        raise ConfigError("--config: expected a mapping (a run's config.json)")
    if "config" not in doc:
        return from_dict(spec.config, dict(doc), "config")
    for key, want in (("command", spec.command), ("task", spec.name)):
        if doc.get(key, want) != want:
            raise ConfigError(
                f"--config: {key} = {doc.get(key)!r} does not match this run ({want!r})"
            )
    return from_dict(spec.config, doc["config"], "config")
