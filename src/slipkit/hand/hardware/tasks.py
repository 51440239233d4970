"""``slipkit import-bags --task reflex``: Reflex TakkTile bags into the hand's dataset."""

from __future__ import annotations

from pathlib import Path

from slipkit.core.bags import BagImportConfig
from slipkit.core.executor import ExecutorConfig
from slipkit.core.registry import task
from slipkit.hand.hardware.reflex import EXAMPLE_MAPPING, import_reflex_bags

__all__ = ["import_reflex"]


@task(
    "reflex",
    config=BagImportConfig,
    command="import-bags",
    help="import Reflex TakkTile bags (reflex_msgs/Hand) into a hand dataset",
    flags={"bags": "bags", "mapping": "mapping"},
    output_field="out",
)
def import_reflex(cfg: BagImportConfig, out: Path, executor: ExecutorConfig | None = None):
    info = import_reflex_bags(list(cfg.bags), cfg.mapping or EXAMPLE_MAPPING, out)
    print(f"[import] {out}: {info['total_episodes']} episodes, {info['total_frames']} frames")
