"""Nothing lost or silently wrong: damaged datasets are refused, crashes leave the previous
dataset or a resumable one, and a resumed collection equals an uninterrupted one.

The SIGKILL loop runs ``slipkit collect`` and kills it at random points, every third time
inside the finalisation (as its first new file appears); ``make test`` runs a few kills,
``SLIPKIT_KILLS=25`` the long loop.
"""

import contextlib
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from slipkit.core import lerobot as fmt
from slipkit.core.lerobot import DatasetError, Feature, Schema, Stager, finalize, read_dataset

SCHEMA = Schema(
    "test_robot",
    100,
    (
        Feature("observation.state", "state", "float32", (4,), ["a", "b", "c", "d"], "u"),
        Feature("action", "action", "float32", (1,), ["g"], "counts"),
    ),
)
EXTRA = {"configs": {"world": {"mass": 1.0}}}


def _episode(k: int, n: int) -> dict:
    rng = np.random.default_rng(k)
    return {
        "state": rng.normal(size=(n, 4)).astype(np.float32),
        "action": rng.uniform(0, 255, n).astype(np.float32),
        "timestamp": np.arange(n) * 0.01,
        "meta": {"episode_index": k},
    }


def _stage(root: Path, episodes) -> None:
    stager = Stager(root, SCHEMA)
    for k in episodes:
        stager.write(_episode(k, 20 + 3 * k))


def _arrays(root: Path) -> list[dict]:
    _, eps = read_dataset(root, SCHEMA, require_complete=False)
    return [{"meta": ep.meta, **ep.arrays} for ep in eps]


def _same(a: list[dict], b: list[dict]) -> bool:
    return len(a) == len(b) and all(
        x["meta"] == y["meta"] and all(np.array_equal(x[k], y[k]) for k in x if k != "meta")
        for x, y in zip(a, b, strict=True)
    )


class _Crash(BaseException):
    """Stands for a kill: nothing of the finaliser runs after it."""


def test_a_crash_between_any_two_renames_leaves_the_old_dataset_or_a_refused_resumable_one(
    tmp_path, monkeypatch
):
    base = tmp_path / "base"
    _stage(base, range(3))
    finalize(base, SCHEMA, "task", EXTRA, expected_episodes=5)
    old = _arrays(base)
    _stage(base, range(3, 5))  # two more recorded; the next finalisation commits all five
    reference = tmp_path / "reference"
    shutil.copytree(base, reference)
    finalize(reference, SCHEMA, "task", EXTRA, expected_episodes=5)
    new = _arrays(reference)
    real_replace, outcomes = os.replace, []
    for crash_at in range(7):  # 5 files + the manifest are renamed; 6: no crash
        root = tmp_path / f"crash{crash_at}"
        shutil.copytree(base, root)
        calls = []

        def replace(src, dst, calls=calls, crash_at=crash_at):
            if len(calls) == crash_at:
                raise _Crash
            calls.append(dst)
            real_replace(src, dst)

        monkeypatch.setattr(fmt.os, "replace", replace)
        with contextlib.suppress(_Crash):
            finalize(root, SCHEMA, "task", EXTRA, expected_episodes=5)
        monkeypatch.setattr(fmt.os, "replace", real_replace)
        try:
            seen = _arrays(root)
            outcomes.append("old" if _same(seen, old) else "new" if _same(seen, new) else "WRONG")
        except DatasetError as err:
            assert "run the collection again to resume" in str(err)
            outcomes.append("refused")
        if outcomes[-1] != "new":  # resume: rebuilt from the staged episodes
            finalize(root, SCHEMA, "task", EXTRA, expected_episodes=5)
        assert _same(_arrays(root), new)
        assert not (root / "staging").exists()
    assert "WRONG" not in outcomes
    assert outcomes[0] == "old" and outcomes[-1] == "new" and "refused" in outcomes


def _damage_cases(root: Path):
    data = root / "data/chunk-000/file-000.parquet"
    eps = root / "meta/episodes/chunk-000/file-000.parquet"

    def truncate(p=data):
        p.write_bytes(p.read_bytes()[:-100])

    def drop_column():
        t = pq.read_table(data)
        pq.write_table(t.drop_columns(["action"]), data)

    def nan_value():
        t = pq.read_table(data)
        action = t.column("action").to_numpy().copy()
        action[7] = np.nan
        pq.write_table(
            t.set_column(t.column_names.index("action"), "action", pa.array(action)), data
        )

    def bad_info():
        (root / "meta/info.json").write_text("{ not json")

    def wrong_shape():
        info = json.loads((root / "meta/info.json").read_text())
        info["features"]["observation.state"]["shape"] = [5]
        (root / "meta/info.json").write_text(json.dumps(info))

    def missing_episodes():
        shutil.rmtree(root / "meta/episodes")

    def more_episodes_claimed():
        info = json.loads((root / "meta/info.json").read_text())
        info["total_episodes"] += 1
        (root / "meta/info.json").write_text(json.dumps(info))

    def swapped_frames():  # another episode's frames, manifest updated to match: still caught
        t = pq.read_table(data)
        ep = t.column("episode_index").to_numpy().copy()
        ep[:5] = 1
        pq.write_table(
            t.set_column(t.column_names.index("episode_index"), "episode_index", pa.array(ep)), data
        )
        manifest = json.loads((root / fmt.MANIFEST).read_text())
        manifest["files"]["data/chunk-000/file-000.parquet"] = {
            "sha256": hashlib.sha256(data.read_bytes()).hexdigest(),
            "bytes": data.stat().st_size,
        }
        (root / fmt.MANIFEST).write_text(json.dumps(manifest))

    def other_task():
        pq.write_table(fmt._tasks_table(["another task"]), root / "meta/tasks.parquet")

    return {
        "tasks.parquet of another task": (other_task, "is not listed with the task_index"),
        "truncated parquet": (truncate, "manifest"),
        "missing column": (drop_column, "manifest"),
        "NaN in a frame": (nan_value, "manifest"),
        "bad info.json": (bad_info, "not valid JSON"),
        "wrong feature shape": (wrong_shape, r"expected float32 \[4\]"),
        "missing meta/episodes": (missing_episodes, "manifest"),
        "totals disagree": (more_episodes_claimed, "says 4 episodes"),
        "frames of another episode": (swapped_frames, "are not its own"),
        "truncated episodes file": (lambda: truncate(eps), "manifest"),
    }


def test_damaged_datasets_are_refused_naming_the_file_and_the_fault(tmp_path):
    good = tmp_path / "good"
    _stage(good, range(3))
    finalize(good, SCHEMA, "task", EXTRA, expected_episodes=3)
    cases = _damage_cases(good)
    for k, (name, (_, expected)) in enumerate(cases.items()):
        root = tmp_path / f"case{k}"
        shutil.copytree(good, root)
        _damage_cases(root)[name][0]()
        with pytest.raises(DatasetError, match=expected):
            read_dataset(root, SCHEMA)
    # unchecked manifest (a LeRobot-appended file is not listed): NaN still refused
    root = tmp_path / "nan-unlisted"
    shutil.copytree(good, root)
    _damage_cases(root)["NaN in a frame"][0]()
    (root / fmt.MANIFEST).write_text(json.dumps({"format": 1, "files": {}}))
    with pytest.raises(DatasetError, match=r"'action' is not finite in episode 0, frame 7"):
        read_dataset(root, SCHEMA)
    with pytest.raises(DatasetError, match=r"recorded with another world config \(world.mass"):
        read_dataset(good, SCHEMA, configs={"world": {"mass": 2.0}})


# ------------------------------------------------------------------ SIGKILL of the CLI
def _collect_cmd(out: Path) -> list[str]:
    code = "import sys; from slipkit.cli import main; sys.exit(main(sys.argv[1:]))"
    return [sys.executable, "-c", code, "collect", "--episodes", "8", "--seed", "5",
            "--executor", "serial", "--out", str(out)]  # fmt: skip


def _state(out: Path, reference: dict[int, dict]) -> str:
    """'none' (nothing committed yet), 'valid' (every episode equal to the uninterrupted
    run's), 'refused' (a clear, resumable refusal); anything else fails the test."""
    from slipkit.pivot.data.lerobot import read_dataset as read_pivot

    if not (out / "meta" / "info.json").exists():
        return "none"
    try:
        _, eps = read_pivot(out, require_complete=False)
    except DatasetError as err:
        assert "resume" in str(err), str(err)
        return "refused"
    for ep in eps:
        want = reference[ep.meta["episode_index"]]
        for key, value in ep.arrays.items():
            if key in ("episode_index", "index"):
                continue  # positions in a partial dataset differ from the full one's
            assert np.array_equal(value, want[key]), f"episode {ep.meta['episode_index']}: {key}"
    return "valid"


def test_sigkill_at_random_points_never_leaves_silently_wrong_data(tmp_path):
    from slipkit.pivot.data.lerobot import read_dataset as read_pivot

    kills = int(os.environ.get("SLIPKIT_KILLS", "3"))
    env = {**os.environ, "SLIPKIT_PROGRESS": "off", "OMP_NUM_THREADS": "1"}
    ref_dir = tmp_path / "reference"
    t0 = time.perf_counter()
    subprocess.run(_collect_cmd(ref_dir), check=True, env=env, capture_output=True)
    duration = time.perf_counter() - t0
    _, ref_eps = read_pivot(ref_dir)
    reference = {ep.meta["episode_index"]: ep.arrays for ep in ref_eps}
    out = tmp_path / "killed"
    rng = np.random.default_rng(int(os.environ.get("SLIPKIT_KILL_SEED", "0")))
    states, in_finalisation = [], 0
    for k in range(kills):
        if (out / "meta" / "info.json").exists() and not (out / "staging").exists():
            shutil.rmtree(out)  # finished before the kill: start the next round afresh
        proc = subprocess.Popen(_collect_cmd(out), env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)  # fmt: skip
        if k % 3 == 2:  # inside the finalisation: 0-20 ms after its first new file appears
            while proc.poll() is None and not any(out.glob("**/*.new")):
                time.sleep(0.0005)
            time.sleep(float(rng.uniform(0.0, 0.02)))
        else:  # anywhere
            time.sleep(float(rng.uniform(0.2, 1.1 * duration)))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        in_finalisation += any(out.glob("**/*.new"))
        states.append(_state(out, reference))
    run = subprocess.run(_collect_cmd(out), env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    assert _state(out, reference) == "valid"
    _, eps = read_pivot(out)
    assert len(eps) == len(ref_eps)
    for rel in ("data/chunk-000/file-000.parquet", "meta/episodes/chunk-000/file-000.parquet"):
        assert (out / rel).read_bytes() == (ref_dir / rel).read_bytes(), rel
    print(f"\n{kills} kills over {duration:.1f} s runs ({in_finalisation} inside a finalisation): "
          + ", ".join(f"{s} {states.count(s)}" for s in ("none", "valid", "refused")))  # fmt: skip
