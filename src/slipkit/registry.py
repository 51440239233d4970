"""The evaluation tasks behind ``slipkit evaluate --task NAME``.

Each entry names ``module:function``; the function takes the parsed argparse namespace
and returns an exit code. Imported lazily so ``slipkit --help`` stays fast. A new task
adds one line here and its own module.
"""

from __future__ import annotations

import importlib

TASKS: dict[str, str] = {
    "pivot": "slipkit.pivot.experiments.evaluation:run_pivot_cli",
    "transport": "slipkit.pivot.experiments.evaluation:run_transport_cli",
    "hold": "slipkit.hand.experiments.hold:run_cli",
    "rigidity": "slipkit.hand.experiments.rigidity:run_cli",
}


def run_task(name: str, args) -> int:
    from slipkit.core.config import ConfigError

    if name not in TASKS:
        allowed = ", ".join(sorted(TASKS)) or "(none yet)"
        raise ConfigError(f"--task {name!r} is not known; allowed: {allowed}")
    module, func = TASKS[name].split(":")
    return int(getattr(importlib.import_module(module), func)(args) or 0)
