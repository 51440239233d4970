"""Write and read pivot demonstrations in the LeRobot dataset v3.0 layout, with pyarrow only.

Layout (what LeRobot's ``LeRobotDataset(root=...)`` expects)::

    meta/info.json                              fps, features (dtype/shape/names), totals, paths
    meta/stats.json                             min/max/mean/std/count/q01/q10/q50/q90/q99
    meta/tasks.parquet                          task (index) -> task_index
    meta/episodes/chunk-000/file-000.parquet    per episode: length, tasks, offsets, stats/...
    data/chunk-000/file-000.parquet             every frame, episodes concatenated

Collection is resumable: each finished episode is first written atomically to
``staging/episode-NNNNNN.parquet``; :func:`finalize` builds the v3 files from whatever is
staged (marking ``info.json`` ``slipkit.complete``), so an interrupted collection leaves a
readable (partial) dataset and re-running ``collect`` records only the missing episodes.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from slipkit.core.config import ConfigError

__all__ = ["FEATURES", "Stager", "finalize", "read_dataset", "STAT_NAMES", "DatasetEpisode"]

CODEBASE_VERSION = "v3.0"
STAT_NAMES = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")
_QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
_CHUNKS_SIZE = 1000
_MAX_ROWS_PER_FILE = 500_000

_TAXEL_NAMES = [f"{pad}_r{r}c{c}" for pad in ("left", "right") for r in range(7) for c in range(4)]

#: feature name -> (source key in a recorded episode, dtype, shape, names, unit)
FEATURES: dict[str, tuple[str, str, tuple[int, ...], list[str] | None, str]] = {
    "observation.tactile.static": ("static", "float32", (56,), _TAXEL_NAMES, "kPa"),
    "observation.tactile.dynamic": ("dynamic", "float32", (2,), ["left", "right"], "a.u."),
    "observation.ee_angle": ("ee_angle", "float32", (1,), ["ee_angle_deg"], "deg"),
    "observation.gripper_closing": ("grip_closing", "float32", (1,), ["closing_0_255"], "counts"),
    "observation.accelerometer": ("accelerometer", "float32", (3,), ["x", "y", "z"], "m/s^2"),
    "action": ("command", "float32", (1,), ["grip_position_0_255"], "counts"),
    "label.accel_angle": ("accel_angle", "float32", (1,), ["angle_deg"], "deg"),
    "label.true_angle": ("true_angle", "float32", (1,), ["angle_deg"], "deg"),
}
_IMPLICIT = {
    "timestamp": ("float32", pa.float32()),
    "frame_index": ("int64", pa.int64()),
    "episode_index": ("int64", pa.int64()),
    "index": ("int64", pa.int64()),
    "task_index": ("int64", pa.int64()),
}


def _atomic_write_table(table: pa.Table, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def _atomic_write_json(obj: Any, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def _column(values: np.ndarray, shape: tuple[int, ...]) -> pa.Array:
    flat = np.asarray(values, dtype=np.float32).reshape(len(values), -1)
    return pa.FixedSizeListArray.from_arrays(
        pa.array(flat.ravel(), pa.float32()), int(np.prod(shape))
    )


class Stager:
    """Per-episode staging files of an in-progress collection under ``root/staging``."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.dir = self.root / "staging"

    def path(self, episode: int) -> Path:
        return self.dir / f"episode-{episode:06d}.parquet"

    def done(self) -> set[int]:
        if not self.dir.is_dir():
            return set()
        return {int(p.stem.split("-")[1]) for p in self.dir.glob("episode-*.parquet")}

    def write(self, episode: dict) -> None:
        meta = episode["meta"]
        n = len(episode["timestamp"])
        cols = {
            name: _column(episode[src], shape) for name, (src, _, shape, _, _) in FEATURES.items()
        }
        cols["timestamp"] = pa.array(np.asarray(episode["timestamp"], np.float32))
        cols["frame_index"] = pa.array(np.arange(n, dtype=np.int64))
        table = pa.table(cols).replace_schema_metadata({"slipkit.meta": json.dumps(meta)})
        _atomic_write_table(table, self.path(meta["episode_index"]))

    def read(self, episode: int) -> tuple[pa.Table, dict]:
        table = pq.read_table(self.path(episode))
        meta = json.loads(table.schema.metadata[b"slipkit.meta"])
        return table, meta


def _stats(values: np.ndarray) -> dict[str, list]:
    v = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    out = {
        "min": v.min(0).tolist(),
        "max": v.max(0).tolist(),
        "mean": v.mean(0).tolist(),
        "std": v.std(0).tolist(),
        "count": [len(v)],
    }
    for name, q in _QUANTILES.items():
        out[name] = np.quantile(v, q, axis=0).tolist()
    return out


def _episode_row(new_index, ep, table, meta, task, file_index, offset) -> dict[str, Any]:
    """One row of meta/episodes: where the episode lies, its metadata and its stats."""
    n = table.num_rows
    row: dict[str, Any] = {
        "episode_index": new_index,
        "tasks": [task],
        "length": n,
        "data/chunk_index": file_index // _CHUNKS_SIZE,
        "data/file_index": file_index % _CHUNKS_SIZE,
        "dataset_from_index": offset,
        "dataset_to_index": offset + n,
        "meta/episodes/chunk_index": 0,
        "meta/episodes/file_index": 0,
        "slipkit/recorded_index": ep,
        "slipkit/meta": json.dumps(meta),
    }
    for name, (_, _, shape, _, _) in FEATURES.items():
        values = np.asarray(table.column(name).combine_chunks().flatten()).reshape(n, *shape)
        for stat, value in _stats(values).items():
            row[f"stats/{name}/{stat}"] = value
    return row


def _write_stats(root: Path, tables: list[pa.Table]) -> None:
    everything = pa.concat_tables(tables)
    stats = {}
    for name, (_, _, shape, _, _) in FEATURES.items():
        col = np.asarray(everything.column(name).combine_chunks().flatten()).reshape(-1, *shape)
        stats[name] = _stats(col)
    for name in _IMPLICIT:
        stats[name] = _stats(np.asarray(everything.column(name)))
    _atomic_write_json(stats, root / "meta/stats.json")


def _info(n_episodes, n_frames, fps, extra_info, expected_episodes) -> dict[str, Any]:
    features = {
        name: {"dtype": dtype, "shape": list(shape), "names": names, "unit": unit}
        for name, (_, dtype, shape, names, unit) in FEATURES.items()
    }
    for name, (dtype, _) in _IMPLICIT.items():
        features[name] = {"dtype": dtype, "shape": [1], "names": None}
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "robotiq_2f85_tactile_pivot_sim",
        "total_episodes": n_episodes,
        "total_frames": n_frames,
        "total_tasks": 1,
        "chunks_size": _CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 500,
        "fps": fps,
        "splits": {"train": f"0:{n_episodes}"},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": None,
        "features": features,
        "slipkit": {
            **extra_info,
            "complete": n_episodes >= expected_episodes,
            "expected_episodes": expected_episodes,
        },
    }


def finalize(
    root: str | Path, task: str, fps: int, extra_info: dict, expected_episodes: int
) -> dict:
    """Build the v3 dataset files from every staged episode (in episode order)."""
    root = Path(root)
    stager = Stager(root)
    episodes = sorted(stager.done())
    if not episodes:
        raise ConfigError(f"no episodes staged under {stager.dir}")
    tables, rows = [], []
    offset = 0
    file_index, rows_in_file = 0, 0
    data_files: dict[int, list[pa.Table]] = {}
    for new_index, ep in enumerate(episodes):
        table, meta = stager.read(ep)
        n = table.num_rows
        if rows_in_file and rows_in_file + n > _MAX_ROWS_PER_FILE:
            file_index, rows_in_file = file_index + 1, 0
        table = table.replace_schema_metadata(None)
        table = (
            table.append_column("episode_index", pa.array(np.full(n, new_index, np.int64)))
            .append_column("index", pa.array(np.arange(offset, offset + n, dtype=np.int64)))
            .append_column("task_index", pa.array(np.zeros(n, np.int64)))
        )
        data_files.setdefault(file_index, []).append(table)
        rows.append(_episode_row(new_index, ep, table, meta, task, file_index, offset))
        tables.append(table)
        offset += n
        rows_in_file += n
    for file_index, parts in data_files.items():
        chunk, fidx = divmod(file_index, _CHUNKS_SIZE)
        _atomic_write_table(
            pa.concat_tables(parts), root / f"data/chunk-{chunk:03d}/file-{fidx:03d}.parquet"
        )
    _atomic_write_table(
        pa.Table.from_pylist(rows), root / "meta/episodes/chunk-000/file-000.parquet"
    )
    tasks = pa.table({"task_index": pa.array([0], pa.int64())}).append_column(
        "task", pa.array([task])
    )
    _atomic_write_table(tasks, root / "meta/tasks.parquet")
    _write_stats(root, tables)
    info = _info(len(episodes), offset, fps, extra_info, expected_episodes)
    _atomic_write_json(info, root / "meta/info.json")
    if info["slipkit"]["complete"]:
        shutil.rmtree(stager.dir, ignore_errors=True)
    return info


@dataclass
class DatasetEpisode:
    """One demonstration read back: per-frame arrays and its recording metadata."""

    index: int
    arrays: dict[str, np.ndarray]
    meta: dict

    def __len__(self) -> int:
        return len(self.arrays["timestamp"])


def read_dataset(root: str | Path) -> tuple[dict, list[DatasetEpisode]]:
    """Read ``info.json`` and every episode (split at the episode boundaries of meta/episodes)."""
    root = Path(root)
    info_path = root / "meta/info.json"
    if not info_path.is_file():
        raise ConfigError(
            f"{root} is not a dataset: meta/info.json is missing (run slipkit collect)"
        )
    info = json.loads(info_path.read_text())
    if info.get("codebase_version") != CODEBASE_VERSION:
        raise ConfigError(
            f"{root}: dataset version {info.get('codebase_version')!r}, expected v3.0"
        )
    eps = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    cache: dict[tuple[int, int], pa.Table] = {}
    out = []
    for ep in eps:
        key = (ep["data/chunk_index"], ep["data/file_index"])
        if key not in cache:
            cache[key] = pq.read_table(
                root / info["data_path"].format(chunk_index=key[0], file_index=key[1])
            )
        table = cache[key]
        start = int(np.searchsorted(np.asarray(table.column("index")), ep["dataset_from_index"]))
        part = table.slice(start, ep["length"])
        arrays = {}
        for name, spec in info["features"].items():
            col = part.column(name)
            if spec["names"] is None:  # implicit scalar columns
                arrays[name] = np.asarray(col)
            else:
                arrays[name] = np.asarray(col.combine_chunks().flatten(), np.float32).reshape(
                    ep["length"], *spec["shape"]
                )
        out.append(DatasetEpisode(ep["episode_index"], arrays, json.loads(ep["slipkit/meta"])))
    return info, out
