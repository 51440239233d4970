"""The ``slipkit`` command: the only reader of argparse.

Every runnable command (``demo``, ``slip``, ``collect``, ``train``, ``search``, ``evaluate``,
``calibrate-rigidity``) is built from the task registry (:mod:`slipkit.registry`): its
``--task`` choices, and its options, whose types and help come from the task config's
fields. A run writes ``config.json`` (command, task, full config); ``--config`` reads it
back and repeats the run. ``check-objects``, ``objects sample``, ``view`` and ``config`` are the helper commands.

Errors in the user's input (a config field out of range, a malformed file, a folder that
cannot be written) print one bounded line naming the field and exit with code 2; Ctrl-C
keeps what finished and exits with 130. ``--resume RUN_DIR`` continues an interrupted run
of a resumable task in its folder, from its ``config.json``.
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
from slipkit.core.config import ConfigError, describe, field_info, load_mapping, short_repr, to_dict
from slipkit.core.executor import ExecutorConfig
from slipkit.core.objects import MAX_OBJECTS, load_spec_set, spec_set_yaml
from slipkit.core.registry import TaskSpec, build_config, config_document, config_from_document
from slipkit.core.runs import has_results, make_run_dir, write_json, write_text

__all__ = ["main", "executor_config"]

_EXECUTOR_OPTIONS = {"kind": "--executor", "workers": "--workers", "ray_address": "--ray-address"}
#: error messages are cut to this many characters
_MAX_ERROR_CHARS = 1000
#: the run folder of the task running now (for the message on Ctrl-C)
_CURRENT: dict[str, Any] = {}


def executor_config(args: argparse.Namespace) -> ExecutorConfig:
    """The executor of ``--executor / --workers / --ray-address`` (the one place)."""
    try:
        return ExecutorConfig(
            kind=args.executor, workers=args.workers, ray_address=args.ray_address
        )
    except ConfigError as err:
        field = str(err).split(" ", 1)[0]
        raise ConfigError(f"{_EXECUTOR_OPTIONS.get(field, '--executor')}: {err}") from None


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
            helps = {name: _option_kwargs(specs[name], flag)["help"] for name in owners}
            if len(set(helps.values())) == 1:
                kwargs["help"] = f"{kwargs['help']} [tasks: {', '.join(owners)}]"
            else:
                kwargs["help"] = "; ".join(f"{name}: {h}" for name, h in helps.items())
        sp.add_argument("--" + flag.replace("_", "-"), dest=flag, default=None, **kwargs)


def _add_command(sub, command: str, specs: dict[str, TaskSpec]) -> None:
    names = list(specs)
    single = len(names) == 1
    sp = sub.add_parser(
        command, help=specs[names[0]].help if single else "run a task: " + ", ".join(names)
    )
    if single:
        sp.set_defaults(task=names[0])
    else:
        listing = "; ".join(f"{n}: {s.help}" for n, s in specs.items())
        default = _default_task(specs)
        note = " (required)" if default is None else f" (default: {default}"
        if default is not None:
            chosen = [
                f"--{s.selected_by.replace('_', '-')} picks {n}"
                for n, s in specs.items()
                if s.selected_by
            ]
            note += "; " + ", ".join(chosen) + ")"
        sp.add_argument("--task", choices=names, help=listing + note)
    if any(s.resumable for s in specs.values()):
        names_r = ", ".join(n for n, s in specs.items() if s.resumable)
        sp.add_argument(
            "--resume",
            metavar="RUN_DIR",
            help=f"continue an interrupted run in its folder (tasks: {names_r})",
        )
    sp.add_argument("--config", help="a run's config.json (or a mapping of the task config)")
    if any(hasattr(s.config, "quick") for s in specs.values()):
        sp.add_argument("--quick", action="store_true", help="a small, fast version")
    if all(s.output_field for s in specs.values()):
        sp.add_argument("--out", default=None, help="the output folder (default: the config's)")
    else:
        sp.add_argument("--out", default="runs", help="folder for run folders")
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
    c = sub.add_parser("check-objects", help="validate an object (set) file of any robot")
    c.add_argument("file")
    c.add_argument("--robot", choices=list(registry.robots()), help="the schema (default: detect)")
    c.set_defaults(func=_cmd_check_objects)
    o = sub.add_parser("objects", help="object sets: draw from a robot's object distribution")
    osub = o.add_subparsers(dest="objects_command", required=True)
    s = osub.add_parser("sample", help="draw N objects from a robot's documented distribution")
    s.add_argument("--robot", choices=list(registry.robots()), default="pivot")
    s.add_argument("--n", type=int, required=True, help="number of objects (1..10000)")
    s.add_argument("--seed", type=int, required=True, help="the draw's seed (>= 0)")
    s.add_argument("--out", help="the object set file to write (default: print it)")
    s.set_defaults(func=_cmd_objects_sample)
    v = sub.add_parser("view", help="replay a trial of an evaluation run in MuJoCo's viewer")
    v.add_argument("run", help="the run folder (with config.json and trials.jsonl)")
    v.add_argument("--trial", type=int, default=0, help="the trial: row of trials.jsonl (from 0)")
    v.set_defaults(func=_cmd_view)
    k = sub.add_parser("config", help="list config fields with default, range and doc")
    k.add_argument("--command", dest="of_command", help="a command (with --task): its config")
    k.add_argument("--task", help="a task of --command")
    k.set_defaults(func=_cmd_config)
    return p


# ----------------------------------------------------------------------------- running
def _run_name(spec: TaskSpec, quick: bool) -> str:
    single = len(registry.tasks(spec.command)) == 1
    return (spec.command if single else spec.name) + ("-quick" if quick else "")


def _resume(args: argparse.Namespace) -> int:
    """``--resume RUN_DIR``: the run's own config.json, the same folder, no other option."""
    run = Path(args.resume)
    given: list[str] = []
    for name in ("config", "task", "quick"):
        if getattr(args, name, None) and not (
            name == "task" and len(registry.tasks(args.command)) == 1
        ):
            given.append("--" + name)
    for other in registry.tasks(args.command).values():
        given += [
            "--" + f.replace("_", "-") for f in other.flags if getattr(args, f, None) is not None
        ]
    if given:
        raise ConfigError(
            f"--resume takes the run's own config: {sorted(set(given))[0]} is not allowed with it"
        )
    if not (run / "config.json").is_file():
        raise ConfigError(
            f"--resume {short_repr(str(run), 120)}: not a run folder (no config.json)"
        )
    doc = load_mapping(run / "config.json")
    if doc.get("command") != args.command or not isinstance(doc.get("task"), str):
        raise ConfigError(
            f"--resume: {run / 'config.json'} is a run of {short_repr(doc.get('command'))}, not {args.command}"
        )
    spec = registry.get(args.command, doc["task"])
    if not spec.resumable:
        raise ConfigError(f"--resume: task {spec.name!r} cannot resume; run it again")
    cfg = config_from_document(spec, doc)
    if hasattr(cfg, "check"):
        cfg.check()
    executor = executor_config(args)
    _CURRENT.update(run=run, spec=spec)
    print(f"[slipkit] resuming {spec.command} --task {spec.name} in {run}", flush=True)
    spec.run(cfg, run, executor)
    print(f"run folder: {run}")
    return 0


def _new_run_dir(out: str, name: str) -> Path:
    try:
        return make_run_dir(out, name)
    except OSError as err:
        raise ConfigError(
            f"--out {short_repr(str(out), 120)}: cannot make a run folder there ({err.strerror or err})"
        ) from None


def _default_task(specs: dict[str, TaskSpec]) -> str | None:
    """A command's task when ``--task`` is not given and no selecting flag is: its one task
    without ``selected_by``, when the others have one."""
    plain = [n for n, s in specs.items() if not s.selected_by]
    return plain[0] if len(plain) == 1 and len(specs) > 1 else None


def _implied_task(args: argparse.Namespace) -> str | None:
    specs = registry.tasks(args.command)
    chosen = [n for n, s in specs.items() if s.selected_by and getattr(args, s.selected_by, None)]
    return chosen[0] if len(chosen) == 1 else _default_task(specs)


def _run_task(args: argparse.Namespace) -> int:
    if getattr(args, "resume", None):
        return _resume(args)
    if getattr(args, "task", None) is None:
        args.task = _implied_task(args)
    if getattr(args, "task", None) is None:
        names = ", ".join(registry.tasks(args.command))
        raise ConfigError(f"--task is required for {args.command}: one of {names}")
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
    executor = executor_config(args)
    cfg = build_config(spec, args.config, quick, overrides)
    if spec.output_field and args.out is not None:
        cfg = dataclasses.replace(cfg, **{spec.output_field: str(args.out)})
    if hasattr(cfg, "check"):
        cfg.check()  # refuse before any folder is made
    document = {**config_document(spec, cfg), "executor": to_dict(executor)}
    if spec.output_field:  # an existing folder (a dataset): config.json once the run is done
        run = Path(getattr(cfg, spec.output_field))
        _CURRENT.update(run=run, spec=spec)
        spec.run(cfg, run, executor)
        write_json(run / "config.json", document)
    else:
        run = _new_run_dir(args.out, _run_name(spec, quick))
        write_json(run / "config.json", document)
        _CURRENT.update(run=run, spec=spec)
        spec.run(cfg, run, executor)
    print(f"run folder: {run}")
    return 0


def _object_items(path: str) -> list[dict]:
    data = load_mapping(path)
    items = data.get("objects", [data]) if isinstance(data, dict) else []
    if not isinstance(items, list) or not items:
        raise ConfigError(f"file {Path(path).name!r}: objects must be a non-empty list")
    for i, item in enumerate(items):
        if not isinstance(item, dict) or not (set(item) - {"name"}):
            raise ConfigError(f"file {Path(path).name!r}: object {i} has no fields to check")
    return items


def _fits(cls: type, items: list[dict]) -> bool:
    """Whether every field and shape the file uses exists in schema ``cls``."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for item in items:
        if set(item) - set(fields):
            return False
        shapes = fields["shape"].metadata.get("choices") if "shape" in fields else None
        if "shape" in item and shapes and item["shape"] not in shapes:
            return False
    return True


def _cmd_objects_sample(args: argparse.Namespace) -> int:
    """Write ``--n`` objects drawn with ``--seed`` from the robot's object distribution."""
    robot = registry.robots()[args.robot]
    if robot.sample_objects is None:
        raise ConfigError(f"--robot {args.robot}: this robot declares no object distribution")
    if not 1 <= args.n <= MAX_OBJECTS:
        raise ConfigError(f"--n = {args.n} is out of range: allowed [1, {MAX_OBJECTS}]")
    if args.seed < 0:
        raise ConfigError(f"--seed = {args.seed} is out of range: allowed >= 0")
    specs = robot.sample_objects(args.n, args.seed)
    text = spec_set_yaml(
        specs,
        f"{args.n} {args.robot} objects: slipkit objects sample --n {args.n} --seed {args.seed}",
    )
    if args.out is None:
        sys.stdout.write(text)
        return 0
    write_text(Path(args.out), text)
    print(f"{len(specs)} {args.robot} objects written to {args.out}")
    return 0


def _cmd_check_objects(args: argparse.Namespace) -> int:
    """Validate against one robot's schema (``--robot``) or the one the file's fields fit."""
    schemas = {name: r.object_spec for name, r in registry.robots().items()}
    if args.robot:
        robot = args.robot
    else:
        items = _object_items(args.file)
        fits = [name for name, cls in schemas.items() if _fits(cls, items)]
        if not fits:
            raise ConfigError(
                f"file {Path(args.file).name!r}: its fields fit no robot's object schema "
                f"({', '.join(schemas)}); pass --robot to see which fields are wrong"
            )
        if len(fits) > 1:
            raise ConfigError(
                f"file {Path(args.file).name!r}: its fields fit the object schemas of "
                f"{' and '.join(fits)}; pass --robot {fits[0]} (or another) to check it"
            )
        robot = fits[0]
    cls = schemas[robot]
    specs = load_spec_set(cls, args.file)
    for s in specs:
        fields = ", ".join(f"{k}={v}" for k, v in to_dict(s).items() if k != "name")
        print(f"{s.name}: {fields}")
    print(f"{len(specs)} object(s) OK as {robot} objects ({cls.__module__}.{cls.__name__})")
    return 0


def _config_sections(of_command: str | None, name: str | None) -> dict[str, type]:
    if not of_command and not name:
        return {f"{r} world": robot.world_config for r, robot in registry.robots().items()}
    if not of_command:  # the command of a task name, if only one command has it
        owners = [c for c, specs in registry.commands().items() if name in specs]
        if len(owners) != 1:
            raise ConfigError(
                f"--task {name!r} needs --command (one of: {', '.join(owners or registry.commands())})"
            )
        of_command = owners[0]
    specs = registry.tasks(of_command)
    if not specs:
        raise ConfigError(f"--command {of_command!r}: allowed {', '.join(registry.commands())}")
    if name is None:
        if len(specs) != 1:
            raise ConfigError(f"--task: choose one of {', '.join(specs)}")
        name = next(iter(specs))
    return {f"{of_command} --task {name}": registry.get(of_command, name).config}


def _cmd_view(args: argparse.Namespace) -> int:
    """Replay a trial of a run folder with the viewer its task registered."""
    doc = load_mapping(Path(args.run) / "config.json")
    spec = registry.get(str(doc.get("command")), str(doc.get("task")))
    if spec.viewer is None:
        raise ConfigError(f"{args.run}: runs of {spec.command} --task {spec.name} have no viewer")
    replay = spec.viewer(args.run, args.trial)
    print(f"trial {args.trial}: final angle {replay.result.final_deg:.1f} deg")
    return 0


def _cmd_config(args: argparse.Namespace) -> int:
    for title, cls in _config_sections(args.of_command, args.task).items():
        print(f"# {title} ({cls.__name__})")
        for field, default, allowed, doc in describe(cls):
            print(f"{field:42s} {default:>12s}  {allowed:28s} {doc}")
    return 0


def _interrupted() -> str:
    run, spec = _CURRENT.get("run"), _CURRENT.get("spec")
    if run is None or not has_results(run):
        return "slipkit: interrupted before any result was finished"
    text = f"slipkit: interrupted; finished results are kept in {run}"
    if spec is not None and spec.resumable:
        text += f" (continue with: slipkit {spec.command} --resume {run})"
    return text


def main(argv: list[str] | None = None) -> int:
    _CURRENT.clear()
    try:
        args = _parser().parse_args(argv)
        return int(args.func(args) or 0)
    except ConfigError as err:
        text = " ".join(str(err).split())
        if len(text) > _MAX_ERROR_CHARS:
            text = text[: _MAX_ERROR_CHARS - 3] + "..."
        print(f"slipkit: error: {text}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(_interrupted(), file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
