"""Robot-free LeRobot v3.0 datasets with pyarrow only: write, finalise atomically, validate.

Layout (what LeRobot 0.4's ``LeRobotDataset(repo_id, root=...)`` reads)::

    meta/info.json                              fps, features (dtype/shape/names), totals, paths
    meta/stats.json                             min/max/mean/std/count/q01/q10/q50/q90/q99
    meta/tasks.parquet                          task_index, indexed by the task string
    meta/episodes/chunk-000/file-000.parquet    per episode: length, tasks, offsets, stats/...
    data/chunk-000/file-000.parquet             every frame, episodes concatenated
    meta/slipkit_manifest.json                  sha256 and size of every file slipkit wrote

As LeRobot keeps them: features of shape ``[1]`` are scalar columns, every other vector a
fixed-size list; the task string is the index of ``tasks.parquet``; the episodes file
carries per-episode stats of every feature, the implicit ones (``timestamp``,
``frame_index``, ``episode_index``, ``index``, ``task_index``) included.

**Collection** is resumable: each finished episode is first written atomically (temporary
file, fsync, rename) to ``staging/episode-NNNNNN.parquet``. :func:`finalize` builds the v3
files from whatever is staged, as a two-phase commit: every new file is written beside its
destination as ``<name>.new`` and fsynced, then renamed into place with the manifest last.
A crash before the first rename leaves the previous dataset as it was; a crash after it
leaves files the old manifest does not match, which :func:`read_dataset` refuses ("run the
collection again to resume"), and the staged episodes it is rebuilt from are removed only
once a complete dataset is committed.

**Reading** validates before it returns anything (:class:`DatasetError`, a
:class:`~slipkit.core.config.ConfigError`, naming the file and what is wrong): the manifest's
checksums, the feature schema (names, dtypes, shapes), the column types, episode boundaries
against ``info.json``'s totals, finite values, completeness. Episodes appended later by
LeRobot's own writer (files the manifest does not list) pass the same structural checks.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from slipkit.core.config import ConfigError

__all__ = [
    "CODEBASE_VERSION",
    "STAT_NAMES",
    "IMPLICIT",
    "DatasetError",
    "DatasetEpisode",
    "Feature",
    "Schema",
    "Stager",
    "finalize",
    "read_dataset",
    "read_info",
    "atomic_write",
]

CODEBASE_VERSION = "v3.0"
STAT_NAMES = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")
_QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
_CHUNKS_SIZE = 1000
_MAX_ROWS_PER_FILE = 500_000
MANIFEST = "meta/slipkit_manifest.json"
EPISODES_FILE = "meta/episodes/chunk-{chunk:03d}/file-{file:03d}.parquet"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
#: the columns LeRobot adds to every frame: name -> arrow type
IMPLICIT: dict[str, pa.DataType] = {
    "timestamp": pa.float32(),
    "frame_index": pa.int64(),
    "episode_index": pa.int64(),
    "index": pa.int64(),
    "task_index": pa.int64(),
}
_EPISODE_COLUMNS = ("episode_index", "tasks", "length", "dataset_from_index", "dataset_to_index")
#: files LeRobot's writer rewrites when it appends an episode (or a new task)
_REWRITTEN_BY_LEROBOT = ("meta/info.json", "meta/stats.json", "meta/tasks.parquet")


class DatasetError(ConfigError):
    """A dataset on disk is missing, damaged, incomplete or not the one asked for."""


@dataclass(frozen=True)
class Feature:
    """One recorded channel: ``source`` is its key in a recorded episode's arrays."""

    name: str
    source: str
    dtype: str
    shape: tuple[int, ...]
    names: list[str] | None
    unit: str

    @property
    def scalar(self) -> bool:
        return self.shape == (1,)

    def arrow_type(self) -> pa.DataType:
        value = pa.from_numpy_dtype(np.dtype(self.dtype))
        return value if self.scalar else pa.list_(value, int(np.prod(self.shape)))

    def info(self) -> dict[str, Any]:
        return {
            "dtype": self.dtype,
            "shape": list(self.shape),
            "names": self.names,
            "unit": self.unit,
        }


@dataclass(frozen=True)
class Schema:
    """What one robot records: its features (in column order), robot type and rate."""

    robot_type: str
    fps: int
    features: tuple[Feature, ...]

    def feature(self, name: str) -> Feature:
        return {f.name: f for f in self.features}[name]


@dataclass
class DatasetEpisode:
    """One episode read back: per-frame arrays (``(T, *shape)``; implicit columns ``(T,)``),
    its task and the recording metadata (empty for episodes slipkit did not record)."""

    index: int
    arrays: dict[str, np.ndarray]
    meta: dict
    task: str = ""

    def __len__(self) -> int:
        return len(self.arrays["timestamp"])


# ------------------------------------------------------------------------------ files
def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_durable(path: Path, write) -> None:
    """``write(tmp)`` then fsync ``tmp``: the caller renames it into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write(path)
    with open(path, "rb+") as fh:
        os.fsync(fh.fileno())


def _table_writer(table: pa.Table):
    return lambda p: pq.write_table(table, p)


def _json_writer(obj: Any):
    return lambda p: p.write_text(json.dumps(obj, indent=2) + "\n", encoding="utf-8")


def atomic_write(path: Path, write) -> None:
    """Write through a temporary file, fsync, rename, fsync the folder."""
    tmp = path.with_name(path.name + ".tmp")
    _write_durable(tmp, write)
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ---------------------------------------------------------------------------- staging
def _column(values: np.ndarray, feature: Feature, n: int) -> pa.Array:
    arr = np.asarray(values, dtype=np.dtype(feature.dtype)).reshape(n, -1)
    size = int(np.prod(feature.shape))
    if arr.shape[1] != size:
        raise DatasetError(
            f"feature {feature.name!r}: {arr.shape[1]} values per frame, the schema says {size}"
        )
    if feature.scalar:
        return pa.array(arr[:, 0])
    return pa.FixedSizeListArray.from_arrays(pa.array(arr.ravel()), size)


class Stager:
    """Per-episode staging files of an in-progress collection under ``root/staging``."""

    def __init__(self, root: str | Path, schema: Schema) -> None:
        self.root = Path(root)
        self.dir = self.root / "staging"
        self.schema = schema

    def path(self, episode: int) -> Path:
        return self.dir / f"episode-{episode:06d}.parquet"

    def done(self) -> set[int]:
        if not self.dir.is_dir():
            return set()
        return {int(p.stem.split("-")[1]) for p in self.dir.glob("episode-*.parquet")}

    def write(self, episode: Mapping[str, Any]) -> None:
        """Stage one recorded episode (``episode["meta"]["episode_index"]`` names it)."""
        meta = episode["meta"]
        n = len(episode["timestamp"])
        cols = {f.name: _column(episode[f.source], f, n) for f in self.schema.features}
        cols["timestamp"] = pa.array(np.asarray(episode["timestamp"], np.float32))
        cols["frame_index"] = pa.array(np.arange(n, dtype=np.int64))
        table = pa.table(cols).replace_schema_metadata({"slipkit.meta": json.dumps(meta)})
        self.dir.mkdir(parents=True, exist_ok=True)
        atomic_write(self.path(meta["episode_index"]), _table_writer(table))

    def read(self, episode: int) -> tuple[pa.Table, dict]:
        path = self.path(episode)
        try:
            table = pq.read_table(path)
            meta = json.loads(table.schema.metadata[b"slipkit.meta"])
        except Exception as err:  # a staged file is written atomically; this is damage
            raise DatasetError(
                f"staged episode {path}: unreadable ({' '.join(str(err).split())[:200]}); "
                "delete it and run the collection again to record it anew"
            ) from None
        return table, meta

    def clear(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


# ------------------------------------------------------------------------------ stats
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


def _column_values(table: pa.Table, name: str) -> np.ndarray:
    col = table.column(name).combine_chunks()
    if pa.types.is_fixed_size_list(col.type):
        return np.asarray(col.flatten()).reshape(len(col), col.type.list_size)
    return np.asarray(col)


def _all_stats(table: pa.Table, schema: Schema) -> dict[str, dict[str, list]]:
    names = [f.name for f in schema.features] + list(IMPLICIT)
    return {name: _stats(_column_values(table, name)) for name in names}


# --------------------------------------------------------------------------- finalise
def _tasks_table(tasks: Sequence[str]) -> pa.Table:
    """``tasks.parquet`` as pandas writes LeRobot's ``DataFrame({"task_index"}, index=tasks)``."""
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }  # fmt: skip
    table = pa.table(
        {
            "task_index": pa.array(range(len(tasks)), pa.int64()),
            "__index_level_0__": pa.array(list(tasks), pa.string()),
        }
    )
    return table.replace_schema_metadata({"pandas": json.dumps(pandas_meta)})


def _episode_row(new_index, ep, table, meta, task, file_index, offset, schema) -> dict:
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
    for name, stats in _all_stats(table, schema).items():
        for stat, value in stats.items():
            row[f"stats/{name}/{stat}"] = value
    return row


def _info(schema: Schema, n_episodes, n_frames, extra, expected) -> dict[str, Any]:
    features = {f.name: f.info() for f in schema.features}
    for name, typ in IMPLICIT.items():
        features[name] = {
            "dtype": str(np.dtype(typ.to_pandas_dtype())),
            "shape": [1],
            "names": None,
        }
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": schema.robot_type,
        "total_episodes": n_episodes,
        "total_frames": n_frames,
        "total_tasks": 1,
        "chunks_size": _CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 500,
        "fps": schema.fps,
        "splits": {"train": f"0:{n_episodes}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features,
        "slipkit": {**extra, "complete": n_episodes >= expected, "expected_episodes": expected},
    }


def _build(root: Path, schema: Schema, task: str) -> tuple[dict[str, Any], list, int]:
    """Every new file's content (relative path -> table or JSON object), from the stage.
    An episode's task is its metadata's ``"task"``, else ``task``."""
    stager = Stager(root, schema)
    episodes = sorted(stager.done())
    if not episodes:
        raise DatasetError(f"no episodes staged under {stager.dir}")
    rows, tables, data_files, tasks = [], [], {}, {}
    offset, file_index, rows_in_file = 0, 0, 0
    for new_index, ep in enumerate(episodes):
        table, meta = stager.read(ep)
        n = table.num_rows
        ep_task = str(meta.get("task", task))
        task_index = tasks.setdefault(ep_task, len(tasks))
        if rows_in_file and rows_in_file + n > _MAX_ROWS_PER_FILE:
            file_index, rows_in_file = file_index + 1, 0
        table = (
            table.replace_schema_metadata(None)
            .append_column("episode_index", pa.array(np.full(n, new_index, np.int64)))
            .append_column("index", pa.array(np.arange(offset, offset + n, dtype=np.int64)))
            .append_column("task_index", pa.array(np.full(n, task_index, np.int64)))
        )
        data_files.setdefault(file_index, []).append(table)
        rows.append(_episode_row(new_index, ep, table, meta, ep_task, file_index, offset, schema))
        tables.append(table)
        offset += n
        rows_in_file += n
    files: dict[str, Any] = {}
    for k, parts in data_files.items():
        chunk, fidx = divmod(k, _CHUNKS_SIZE)
        files[DATA_PATH.format(chunk_index=chunk, file_index=fidx)] = pa.concat_tables(parts)
    files[EPISODES_FILE.format(chunk=0, file=0)] = pa.Table.from_pylist(rows)
    files["meta/tasks.parquet"] = _tasks_table(list(tasks))
    files["meta/stats.json"] = _all_stats(pa.concat_tables(tables), schema)
    return files, rows, offset


def finalize(
    root: str | Path, schema: Schema, task: str, extra_info: dict, expected_episodes: int
) -> dict:
    """Build the v3 dataset from every staged episode (in episode order) and commit it.

    Returns ``info.json``'s content. The staged episodes are removed once the dataset is
    complete (``expected_episodes`` reached) and committed.
    """
    root = Path(root)
    files, rows, n_frames = _build(root, schema, task)
    info = _info(schema, len(rows), n_frames, extra_info, expected_episodes)
    info["total_tasks"] = files["meta/tasks.parquet"].num_rows
    files["meta/info.json"] = info
    manifest: dict[str, Any] = {"format": 1, "files": {}}
    for rel, content in files.items():  # phase 1: every new file beside its destination
        new = root / (rel + ".new")
        writer = _table_writer(content) if isinstance(content, pa.Table) else _json_writer(content)
        _write_durable(new, writer)
        manifest["files"][rel] = {"sha256": _sha256(new), "bytes": new.stat().st_size}
    _write_durable(root / (MANIFEST + ".new"), _json_writer(manifest))
    for rel in [*files, MANIFEST]:  # phase 2: renames, the manifest last
        os.replace(root / (rel + ".new"), root / rel)
    for folder in {(root / rel).parent for rel in [*files, MANIFEST]}:
        _fsync_dir(folder)
    _remove_stale_files(root, set(files))
    if info["slipkit"]["complete"]:
        Stager(root, schema).clear()
    return info


def _remove_stale_files(root: Path, keep: set[str]) -> None:
    """Data and episodes files of an earlier, larger layout that the new one no longer uses."""
    for pattern in ("data/*/*.parquet", "meta/episodes/*/*.parquet"):
        for path in root.glob(pattern):
            if path.relative_to(root).as_posix() not in keep:
                path.unlink()


# ---------------------------------------------------------------------------- reading
def _load_json(path: Path, what: str) -> Any:
    if not path.is_file():
        raise DatasetError(f"{path}: missing ({what})")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DatasetError(f"{path}: not valid JSON ({' '.join(str(err).split())[:200]})") from None


def _read_parquet(path: Path) -> pa.Table:
    try:
        return pq.read_table(path)
    except Exception as err:  # truncated, empty, not parquet
        raise DatasetError(
            f"{path}: not a readable parquet file ({' '.join(str(err).split())[:200]})"
        ) from None


def _verify_manifest(root: Path) -> None:
    manifest = _load_json(
        root / MANIFEST, "no commit record: the collection was interrupted before its first "
        "finalisation; run it again to resume"
    )  # fmt: skip
    entries = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(entries, dict):
        raise DatasetError(f"{root / MANIFEST}: no 'files' mapping")
    for rel, entry in entries.items():
        if rel in _REWRITTEN_BY_LEROBOT:
            continue  # checked against the episodes instead
        path = root / rel
        if (
            not path.is_file()
            or path.stat().st_size != entry.get("bytes")
            or _sha256(path) != entry.get("sha256")
        ):
            raise DatasetError(
                f"{path}: does not match the dataset's manifest (changed or damaged, or a "
                "finalisation was interrupted); run the collection again to resume it, or "
                "record the dataset anew"
            )


def read_info(root: str | Path) -> dict:
    """``meta/info.json`` of a v3.0 dataset (refused with a clear error otherwise)."""
    root = Path(root)
    if not (root / "meta/info.json").is_file():
        raise DatasetError(f"{root} is not a dataset: meta/info.json is missing")
    info = _load_json(root / "meta/info.json", "dataset info")
    if not isinstance(info, dict) or info.get("codebase_version") != CODEBASE_VERSION:
        got = info.get("codebase_version") if isinstance(info, dict) else None
        raise DatasetError(f"{root}: dataset version {got!r}, expected {CODEBASE_VERSION!r}")
    return info


def _check_features(root: Path, info: dict, schema: Schema) -> None:
    feats = info.get("features")
    if not isinstance(feats, dict):
        raise DatasetError(f"{root}/meta/info.json: no 'features' mapping")
    for f in schema.features:
        got = feats.get(f.name)
        if not isinstance(got, dict):
            raise DatasetError(f"{root}/meta/info.json: feature {f.name!r} is missing")
        if got.get("dtype") != f.dtype or list(got.get("shape") or []) != list(f.shape):
            raise DatasetError(
                f"{root}/meta/info.json: feature {f.name!r} is {got.get('dtype')} "
                f"{got.get('shape')}, expected {f.dtype} {list(f.shape)}"
            )
    for key in ("total_episodes", "total_frames", "data_path"):
        if key not in info:
            raise DatasetError(f"{root}/meta/info.json: {key!r} is missing")


def _episodes_table(root: Path) -> list[dict]:
    paths = sorted((root / "meta/episodes").glob("*/*.parquet"))
    if not paths:
        raise DatasetError(f"{root}/meta/episodes: no episodes file")
    rows = []
    for path in paths:
        table = _read_parquet(path)
        missing = [c for c in (*_EPISODE_COLUMNS, "data/chunk_index", "data/file_index")
                   if c not in table.column_names]  # fmt: skip
        if missing:
            raise DatasetError(f"{path}: columns {missing} are missing")
        rows += table.to_pylist()
    return rows


def _check_boundaries(root: Path, info: dict, rows: list[dict]) -> None:
    end = 0
    for k, ep in enumerate(rows):
        if ep["episode_index"] != k or ep["dataset_from_index"] != end or ep["length"] < 1:
            raise DatasetError(
                f"{root}/meta/episodes: episode row {k} is inconsistent (episode_index "
                f"{ep['episode_index']}, from {ep['dataset_from_index']}, length {ep['length']})"
            )
        if ep["dataset_to_index"] - ep["dataset_from_index"] != ep["length"]:
            raise DatasetError(f"{root}/meta/episodes: episode {k} length != to - from")
        end = ep["dataset_to_index"]
    if len(rows) != info["total_episodes"] or end != info["total_frames"]:
        raise DatasetError(
            f"{root}: meta/info.json says {info['total_episodes']} episodes, "
            f"{info['total_frames']} frames; meta/episodes holds {len(rows)}, {end} "
            "(an interrupted finalisation? run the collection again to resume)"
        )


def _check_column(path: Path, table: pa.Table, name: str, want: pa.DataType) -> None:
    if name not in table.column_names:
        raise DatasetError(f"{path}: column {name!r} is missing")
    got = table.schema.field(name).type
    same_list = (
        pa.types.is_fixed_size_list(want)
        and (pa.types.is_fixed_size_list(got) or pa.types.is_list(got))
        and got.value_type == want.value_type
    )
    if got != want and not same_list:
        raise DatasetError(f"{path}: column {name!r} is {got}, expected {want}")


def _episode_arrays(path, part: pa.Table, ep: dict, schema: Schema) -> dict[str, np.ndarray]:
    n = ep["length"]
    arrays: dict[str, np.ndarray] = {}
    for f in schema.features:
        col = part.column(f.name).combine_chunks()
        flat = np.asarray(col.flatten() if not f.scalar else col, np.dtype(f.dtype))
        if flat.size != n * int(np.prod(f.shape)):
            raise DatasetError(
                f"{path}: {f.name!r} of episode {ep['episode_index']} has the wrong size"
            )
        values = flat.reshape(n, *f.shape)
        if values.dtype.kind == "f" and not np.isfinite(values).all():
            bad = int(np.argwhere(~np.isfinite(values.reshape(n, -1)))[0, 0])
            raise DatasetError(
                f"{path}: {f.name!r} is not finite in episode {ep['episode_index']}, frame {bad}"
            )
        arrays[f.name] = values
    for name in IMPLICIT:
        arrays[name] = np.asarray(part.column(name))
    if not np.array_equal(arrays["episode_index"], np.full(n, ep["episode_index"])) or not (
        np.array_equal(arrays["frame_index"], np.arange(n))
    ):
        raise DatasetError(
            f"{path}: the frames of episode {ep['episode_index']} are not its own "
            "(episode_index or frame_index disagree with meta/episodes)"
        )
    return arrays


def _load_data(
    root: Path, info: dict, key: tuple[int, int], schema: Schema
) -> tuple[Path, pa.Table]:
    try:
        rel = info["data_path"].format(chunk_index=key[0], file_index=key[1])
    except (KeyError, IndexError, ValueError, AttributeError):
        raise DatasetError(f"{root}/meta/info.json: data_path is not a valid template") from None
    path = root / rel
    if not path.is_file():
        raise DatasetError(f"{path}: missing (listed in meta/episodes)")
    table = _read_parquet(path)
    for f in schema.features:
        _check_column(path, table, f.name, f.arrow_type())
    for name, typ in IMPLICIT.items():
        _check_column(path, table, name, typ)
    return path, table


@dataclass
class _Expect:
    complete: bool = True
    configs: dict = field(default_factory=dict)


def _check_recorded_with(root: Path, info: dict, expect: _Expect) -> None:
    sk = info.get("slipkit")
    if not isinstance(sk, dict):
        raise DatasetError(f"{root}/meta/info.json: no 'slipkit' record (not recorded by slipkit)")
    if expect.complete and not sk.get("complete"):
        raise DatasetError(
            f"{root}: incomplete dataset ({info['total_episodes']} of "
            f"{sk.get('expected_episodes')} episodes); run the collection again to finish it"
        )
    recorded = sk.get("configs") or {}
    for key, want in expect.configs.items():
        got = recorded.get(key)
        if got != want:
            diff = _first_difference(got, want, key)
            raise DatasetError(f"{root}: recorded with another {key} config ({diff})")


def _first_difference(got: Any, want: Any, path: str) -> str:
    if isinstance(got, dict) and isinstance(want, dict):
        for k in sorted(set(got) | set(want), key=str):
            if got.get(k) != want.get(k):
                return _first_difference(got.get(k), want.get(k), f"{path}.{k}")
    return f"{path}: recorded {json.dumps(got)[:80]}, expected {json.dumps(want)[:80]}"


def read_dataset(
    root: str | Path,
    schema: Schema,
    *,
    require_complete: bool = True,
    configs: dict | None = None,
) -> tuple[dict, list[DatasetEpisode]]:
    """Validate and read every episode; ``configs``: recorded configs that must be equal
    (e.g. ``{"world": to_dict(world_config)}``)."""
    root = Path(root)
    info = read_info(root)
    _verify_manifest(root)
    _check_features(root, info, schema)
    _check_recorded_with(root, info, _Expect(require_complete, configs or {}))
    rows = _episodes_table(root)
    _check_boundaries(root, info, rows)
    tasks = (
        _read_parquet(root / "meta/tasks.parquet")
        if (root / "meta/tasks.parquet").is_file()
        else None
    )
    cache: dict[tuple[int, int], tuple[Path, pa.Table]] = {}
    out = []
    for ep in rows:
        key = (ep["data/chunk_index"], ep["data/file_index"])
        if key not in cache:
            cache[key] = _load_data(root, info, key, schema)
        path, table = cache[key]
        index = np.asarray(table.column("index"))
        start = int(np.searchsorted(index, ep["dataset_from_index"]))
        part = table.slice(start, ep["length"])
        if part.num_rows != ep["length"] or (
            part.num_rows and index[start] != ep["dataset_from_index"]
        ):
            raise DatasetError(f"{path}: the frames of episode {ep['episode_index']} are missing")
        arrays = _episode_arrays(path, part, ep, schema)
        meta = json.loads(ep["slipkit/meta"]) if ep.get("slipkit/meta") else {}
        task = (ep.get("tasks") or [""])[0]
        out.append(DatasetEpisode(ep["episode_index"], arrays, meta, task))
    _check_tasks(root, tasks, out)
    return info, out


def _check_tasks(root: Path, tasks: pa.Table | None, episodes: list[DatasetEpisode]) -> None:
    """``tasks.parquet``: task_index 0..n-1 indexed by the task strings, every episode's
    task among them with the index its frames carry."""
    path = root / "meta/tasks.parquet"
    if tasks is None:
        raise DatasetError(f"{path}: missing")
    names = [c for c in tasks.column_names if c != "task_index"]
    if "task_index" not in tasks.column_names or len(names) != 1:
        raise DatasetError(f"{path}: expected a task_index column indexed by the task strings")
    index = dict(
        zip(tasks.column(names[0]).to_pylist(), tasks.column("task_index").to_pylist(), strict=True)
    )
    if sorted(index.values()) != list(range(len(index))):
        raise DatasetError(f"{path}: task_index is not 0..{len(index) - 1}")
    for ep in episodes:
        if ep.task not in index or not np.all(ep.arrays["task_index"] == index[ep.task]):
            raise DatasetError(
                f"{path}: episode {ep.index}'s task {ep.task[:80]!r} is not listed with the "
                "task_index its frames carry"
            )
