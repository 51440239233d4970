"""The ``slipkit`` command: the only reader of argparse.

Every runnable command (``demo``, ``slip``, ``collect``, ``train``, ``search``, ``evaluate``,
``calibrate-rigidity``) is built from the task registry (:mod:`slipkit.registry`): its
``--task`` choices, and its options, whose types and help come from the task config's
fields. A run writes ``config.json`` (command, task, full config); ``--config`` reads it
back and repeats the run. ``check-objects`` and ``config`` are the two helper commands.

Errors in the user's input (a config field out of range, a malformed file) print one line
naming the field and exit with code 2; Ctrl-C keeps what finished and exits with 130.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import sys
import types
import typing
from pathlib import Path
from typing import Any

from slipkit import registry
from slipkit.core.config import ConfigError, describe, field_info, to_dict
from slipkit.core.executor import ExecutorConfig
from slipkit.core.objects import load_spec_set
from slipkit.core.registry import TaskSpec, build_config, config_document
from slipkit.core.runs import make_run_dir, write_json
from slipkit.hand.objects import HandObjectSpec
from slipkit.hand.world import HandWorldConfig
from slipkit.pivot.objects import ObjectSpec
from slipkit.pivot.world import PivotWorldConfig

__all__ = ["main", "executor_config"]

_COMMAND_HELP = {
    "demo": "the main job: collect, train, evaluate, transport, report",
    "slip": "hold, open slightly, re-close at a chosen angle (one scripted slip)",
    "collect": "record demonstrations into a LeRobot v3 dataset (resumable)",
    "train": "train the deep predictive model, export it, evaluate it",
    "search": "grid search over the network structure",
    "evaluate": "run an evaluation task",
    "calibrate-rigidity": "choose the rigidity thresholds and grip loads from labelled grasps",
}


def executor_config(args: argparse.Namespace) -> ExecutorConfig:
    """The executor of ``--executor / --workers / --ray-address`` (the one place)."""
    return ExecutorConfig(kind=args.executor, workers=args.workers, ray_address=args.ray_address)


# ----------------------------------------------------------------------------- options
def _unwrap_optional(hint: Any) -> Any:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return args[0] if len(args) == 1 else hint
    return hint


def _option_kwargs(spec: TaskSpec, flag: str) -> dict[str, Any]:
    """argparse keywords of one flag, from the config field it targets."""
    target = spec.flags[flag]
    if callable(target):  # (cfg, value) -> cfg: the value's annotation and the docstring
        hints = typing.get_type_hints(target)
        value_name = list(inspect.signature(target).parameters)[1]
        hint, meta = hints.get(value_name, str), {"doc": (target.__doc__ or "").strip()}
    else:
        hint, meta = field_info(spec.config, target)
    hint = _unwrap_optional(hint)
    unit = f" ({meta['unit']})" if meta.get("unit") else ""
    kwargs: dict[str, Any] = {"help": (meta.get("doc") or flag).splitlines()[0] + unit}
    if hint is bool:
        kwargs["action"] = argparse.BooleanOptionalAction
    elif dataclasses.is_dataclass(hint):
        kwargs.update(type=str, metavar="FILE")
    elif typing.get_origin(hint) is tuple:
        item = (typing.get_args(hint) or (str,))[0]
        if dataclasses.is_dataclass(item):
            kwargs.update(type=str, metavar="FILE")
        else:
            kwargs.update(type=item, nargs="+")
    elif hint in (int, float, str):
        kwargs["type"] = hint
    if meta.get("choices") is not None and "type" in kwargs and "nargs" not in kwargs:
        kwargs["choices"] = list(meta["choices"])
    return kwargs


def _add_task_options(sp: argparse.ArgumentParser, specs: dict[str, TaskSpec]) -> None:
    seen: dict[str, list[str]] = {}
    for name, spec in specs.items():
        for flag in spec.flags:
            seen.setdefault(flag, []).append(name)
    for flag, owners in seen.items():
        kwargs = _option_kwargs(specs[owners[0]], flag)
        if len(specs) > 1:
            kwargs["help"] = f"{kwargs['help']} [tasks: {', '.join(owners)}]"
        sp.add_argument("--" + flag.replace("_", "-"), dest=flag, default=None, **kwargs)


def _add_command(sub, command: str, specs: dict[str, TaskSpec]) -> None:
    sp = sub.add_parser(command, help=_COMMAND_HELP.get(command, command))
    names = list(specs)
    if len(names) > 1:
        listing = "; ".join(f"{n}: {s.help}" for n, s in specs.items())
        sp.add_argument("--task", required=True, choices=names, help=listing)
    else:
        sp.set_defaults(task=names[0])
    sp.add_argument("--config", help="a run's config.json (or a mapping of the task config)")
    if any(hasattr(s.config, "quick") for s in specs.values()):
        sp.add_argument("--quick", action="store_true", help="a small, fast version")
    outs = {s.default_out for s in specs.values()}
    sp.add_argument(
        "--out",
        default=outs.pop() if len(outs) == 1 else "runs",
        help="folder for run folders (collect: the dataset folder)",
    )
    sp.add_argument("--executor", default="local", help="local (process pool), serial or ray")
    sp.add_argument("--workers", type=int, default=0, help="worker processes (0 = CPU cores)")
    sp.add_argument("--ray-address", default="", help="Ray cluster address (with --executor ray)")
    _add_task_options(sp, specs)
    sp.set_defaults(func=_run_task, command=command)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="slipkit", description="Controlling slip with touch.")
    sub = p.add_subparsers(dest="command", required=True)
    for command, specs in registry.commands().items():
        _add_command(sub, command, specs)
    c = sub.add_parser("check-objects", help="validate an object (set) file of either robot")
    c.add_argument("file")
    c.add_argument("--robot", choices=("pivot", "hand"), help="the schema (default: detect)")
    c.set_defaults(func=_cmd_check_objects)
    k = sub.add_parser("config", help="list config fields with default, range and doc")
    k.add_argument("--command", dest="of_command", help="a command (with --task): its config")
    k.add_argument("--task", help="a task of --command")
    k.set_defaults(func=_cmd_config)
    return p


# ----------------------------------------------------------------------------- running
def _run_name(spec: TaskSpec, quick: bool) -> str:
    single = len(registry.tasks(spec.command)) == 1
    return (spec.command if single else spec.name) + ("-quick" if quick else "")


def _run_task(args: argparse.Namespace) -> int:
    spec = registry.get(args.command, args.task)
    overrides = {flag: getattr(args, flag, None) for flag in spec.flags}
    others = {
        flag
        for other in registry.tasks(args.command).values()
        for flag in other.flags
        if flag not in spec.flags and getattr(args, flag, None) is not None
    }
    if others:
        flag = sorted(others)[0].replace("_", "-")
        raise ConfigError(f"--{flag} does not apply to task {spec.name!r}")
    quick = bool(getattr(args, "quick", False))
    cfg = build_config(spec, args.config, quick, overrides)
    executor = executor_config(args)
    if spec.run_folder:
        run = make_run_dir(args.out, _run_name(spec, quick))
    else:
        run = Path(args.out)
        run.mkdir(parents=True, exist_ok=True)
    document = config_document(spec, cfg)
    write_json(run / "config.json", {**document, "executor": to_dict(executor)})
    spec.run(cfg, run, executor)
    print(f"run folder: {run}")
    return 0


#: The object schema of each robot (``slipkit check-objects``).
OBJECT_SCHEMAS: dict[str, type] = {"pivot": ObjectSpec, "hand": HandObjectSpec}


def _cmd_check_objects(args: argparse.Namespace) -> int:
    """Validate against one robot's schema (``--robot``) or every schema: OK if one fits."""
    robots = [args.robot] if args.robot else list(OBJECT_SCHEMAS)
    errors, fits = {}, []
    for robot in robots:
        cls = OBJECT_SCHEMAS[robot]
        try:
            specs = load_spec_set(cls, args.file)
        except ConfigError as err:
            errors[robot] = str(err)
            continue
        fits.append(robot)
        for s in specs:
            fields = ", ".join(f"{k}={v}" for k, v in to_dict(s).items() if k != "name")
            print(f"{s.name}: {fields}")
        print(f"{len(specs)} object(s) OK as {robot} objects ({cls.__module__}.{cls.__name__})")
    if not fits:
        raise ConfigError("; ".join(f"as {r} objects: {e}" for r, e in errors.items()))
    return 0


def _cmd_config(args: argparse.Namespace) -> int:
    if args.of_command:
        specs = registry.tasks(args.of_command)
        if not specs:
            raise ConfigError(
                f"--command {args.of_command!r}: allowed {sorted(registry.commands())}"
            )
        name = args.task or (next(iter(specs)) if len(specs) == 1 else None)
        if name is None:
            raise ConfigError(f"--task: choose one of {', '.join(specs)}")
        sections = {f"{args.of_command} --task {name}": registry.get(args.of_command, name).config}
    else:
        sections = {"pivot world": PivotWorldConfig, "hand world": HandWorldConfig}
    for title, cls in sections.items():
        print(f"# {title} ({cls.__name__})")
        for field, default, allowed, doc in describe(cls):
            print(f"{field:42s} {default:>12s}  {allowed:28s} {doc}")
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        return int(args.func(args) or 0)
    except ConfigError as err:
        print(f"slipkit: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("slipkit: interrupted; finished results are kept in the run folder", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
