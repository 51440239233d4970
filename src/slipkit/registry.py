"""The catalogue of runnable tasks: the robots' task modules, imported on demand.

Each robot package registers its tasks with :func:`slipkit.core.registry.task` in its
``experiments/tasks.py``; this module imports those modules and answers which commands and
tasks exist. A new robot adds its task module to :data:`TASK_MODULES`.
"""

from __future__ import annotations

import importlib

from slipkit.core.registry import Robot, TaskSpec, command_names, get_task, tasks_of
from slipkit.core.registry import robots as declared_robots

__all__ = ["TASK_MODULES", "commands", "tasks", "get", "robots"]

#: One task module per robot package, then the tasks across robots (the faults
#: evaluation, the physics validation).
TASK_MODULES: tuple[str, ...] = (
    "slipkit.pivot.experiments.tasks",
    "slipkit.hand.experiments.tasks",
    "slipkit.pivot.hardware.tasks",
    "slipkit.hand.hardware.tasks",
    "slipkit.suites",
    "slipkit.physics",
)

_loaded = False


def _load() -> None:
    global _loaded
    if not _loaded:
        for module in TASK_MODULES:
            importlib.import_module(module)
        _loaded = True


def tasks(command: str) -> dict[str, TaskSpec]:
    """The tasks of one command, by name."""
    _load()
    return tasks_of(command)


def commands() -> dict[str, dict[str, TaskSpec]]:
    """Every command with its tasks, in a stable order."""
    _load()
    return {c: tasks_of(c) for c in command_names()}


def get(command: str, name: str) -> TaskSpec:
    _load()
    return get_task(command, name)


def robots() -> dict[str, Robot]:
    """The robots their task modules declared (object schema, world config)."""
    _load()
    return declared_robots()
