"""The kill loop (issue 14): SIGKILL at random points of an evaluation, again and again.

Opt-in (a few minutes): ``SLIPKIT_KILL_TEST=1 .venv/bin/python -m pytest tests/test_kill.py``.
A small fault evaluation of both robots (calibration, pivot trials, hand trials) is killed
with SIGKILL at least 20 times, and a tiny hold evaluation (recordings, the detectors'
calibration, closed-loop trials) at least 12 times; each is resumed after each kill: every fourth kill at a random
moment (start-up included), the others while it works, after 1-6 more finished log lines and
a random 0-0.5 s (so kills land in every stage and in the middle of writes). After every
kill: every state file parses (written atomically), every finished log line parses, and
no worker process of the killed run is left. The resumed run's results equal those of an
uninterrupted run of the same config.
"""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import DATASET
from slipkit.core.config import to_dict
from slipkit.core.faults import FaultCase, FaultSpec
from slipkit.hand.experiments.faults import HandFaultsConfig
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS
from slipkit.pivot.experiments.evaluation import PivotEvalConfig
from slipkit.pivot.experiments.faults import PivotFaultsConfig
from slipkit.suites import FaultSuiteConfig
from test_resume import _tiny_hold

pytestmark = [
    pytest.mark.kill,
    pytest.mark.skipif(
        os.environ.get("SLIPKIT_KILL_TEST") != "1", reason="opt-in: SLIPKIT_KILL_TEST=1"
    ),
]

KILLS = 20
HOLD_KILLS = 12


def _config(model: Path) -> dict:
    ev = PivotEvalConfig(targets_deg=(60.0, 120.0), trials_per_target=2, calibration_trials=6)
    pivot = PivotFaultsConfig(
        evaluation=ev,
        cases=(FaultCase("none"), FaultCase("dead pad", (FaultSpec("dead", group=0),))),
        controllers=("reactive", "model_adaptive_lookahead"),
    )
    hand = HandFaultsConfig(
        objects=DEFAULT_HAND_OBJECTS[:2],
        rolls_deg=(90.0,),
        trials=1,
        cases=(
            FaultCase("none"),
            FaultCase("dead finger 0", (FaultSpec("dead", group=0, start_s=1.0),)),
        ),
    )
    cfg = FaultSuiteConfig(pivot=pivot, hand=hand, model=str(model), data=str(DATASET))
    return {"config": to_dict(cfg)}


def _cli(*args) -> list[str]:
    return [sys.executable, "-m", "slipkit.cli", *args, "--workers", "2"]


def _env() -> dict:
    return {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"}


def _descendants(pid: int) -> set[int]:
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = {int(x) for x in (task / "children").read_text().split()}
            except OSError:
                continue
            todo += list(kids - out)
            out |= kids
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _check_state(run: Path) -> int:
    """Every state file parses; every log line but a torn last one parses; the number of
    distinct finished rows."""
    keys = set()
    for p in run.rglob("*.json"):
        json.loads(p.read_text())  # atomic writes: never half a file
    for p in run.rglob("*.jsonl"):
        lines = p.read_text().split("\n")
        for line in lines[:-1]:  # the last one may be torn (the resume drops it)
            keys.add((p.name, json.loads(line)["key"]))
    rows = len(keys)
    assert not [p for p in run.rglob("*.tmp") if not p.name.startswith(".")]
    return rows


def _lines(folder: Path) -> int:
    """Finished log lines (trial rows of every stage) under ``folder`` so far."""
    n = 0
    for p in folder.rglob("*.jsonl"):
        try:
            n += p.read_bytes().count(b"\n")
        except OSError:  # replaced while read
            continue
    return n


def _summaries(run: Path) -> dict:
    return {r: json.loads((run / r / "faults_summary.json").read_text()) for r in ("pivot", "hand")}


def _summary(run: Path) -> dict:
    doc = json.loads((run / "summary.json").read_text())
    doc.pop("wall_time_s")
    return doc


def _kill_loop(tmp_path: Path, task: str, cfg: Path, summaries, kills_wanted: int) -> str:
    """Start, SIGKILL and resume ``evaluate --task task --config cfg`` until
    ``kills_wanted`` kills; every state checked after each kill, the final results
    compared with an uninterrupted run's (``summaries(run)``)."""
    start = ["evaluate", "--task", task, "--config", str(cfg)]
    ref = subprocess.run(
        _cli(*start, "--out", str(tmp_path / "ref")),
        env=_env(), capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert ref.returncode == 0, ref.stderr[-2000:]
    reference = summaries(next((tmp_path / "ref").iterdir()))
    rng = random.Random(14)
    run, kills, rows_seen, fresh, completed, stages = None, 0, [], 0, 0, []
    while kills < kills_wanted:
        if run is None:
            fresh += 1
            out = tmp_path / f"k{fresh}"
            args = _cli(*start, "--out", str(out))
        else:
            args = _cli("evaluate", "--resume", str(run))
        log = tmp_path / "stderr.txt"
        folder = out if run is None else run
        with log.open("w") as err:
            proc = subprocess.Popen(args, env=_env(), stdout=subprocess.DEVNULL, stderr=err)
            if kills % 4 == 0:  # anywhere: start-up, calibration, trials
                time.sleep(rng.uniform(0.5, 7.0))
            else:  # while it works: after 1-6 more finished rows, then 0-0.5 s later
                target = _lines(folder) + rng.randint(1, 6)
                deadline = time.monotonic() + 300
                while proc.poll() is None and _lines(folder) < target:
                    assert time.monotonic() < deadline, "no progress in 300 s"
                    time.sleep(0.02)
                time.sleep(rng.uniform(0.0, 0.5))
            family = _descendants(proc.pid)
            finished = proc.poll() is not None
        if finished:  # it finished before the kill: its results, then a fresh run
            assert proc.returncode == 0, log.read_text()[-2000:]
            if run is not None:
                assert summaries(run) == reference
                completed += 1
            run, rows_seen = None, []
            continue
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        kills += 1
        _no_survivors(family)
        if run is None:
            folders = [f for f in sorted(out.glob("*")) if (f / "config.json").is_file()]
            if not folders:
                continue  # killed before its config.json existed: nothing to resume
            run = folders[0]
        rows_seen.append(_check_state(run))
        stages.append(rows_seen[-1])
    if run is None:  # the last kill came before a run folder: one more run from scratch
        out = tmp_path / "last"
        assert subprocess.run(_cli(*start, "--out", str(out)), env=_env(),
                              capture_output=True, timeout=900).returncode == 0  # fmt: skip
        run = next(out.iterdir())
    done = subprocess.run(
        _cli("evaluate", "--resume", str(run)), env=_env(), capture_output=True, text=True,
        timeout=900,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert summaries(run) == reference
    assert rows_seen == sorted(rows_seen)  # a kill never lost a finished row
    assert max(stages) > 0 and len(set(stages)) >= 3  # kills landed at many points of a run
    return (
        f"{task}: {kills} kills, {completed + 1} killed runs resumed to the end; finished rows "
        f"at each kill: {stages}; of the last run: {rows_seen}"
    )


def _no_survivors(family: set[int]) -> None:
    deadline = time.monotonic() + 10.0
    while any(_alive(p) for p in family) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in family if _alive(p)], "workers outlived the killed run"


def test_sigkill_at_random_points_then_resume_gives_the_same_results(tmp_path, small_model):
    cfg = tmp_path / "suite.json"
    cfg.write_text(json.dumps(_config(small_model)))
    print(_kill_loop(tmp_path, "faults", cfg, _summaries, KILLS))


def test_sigkill_of_a_hold_evaluation_then_resume_gives_the_same_results(tmp_path):
    cfg = _tiny_hold(tmp_path)
    print(_kill_loop(tmp_path, "hold", cfg, _summary, HOLD_KILLS))
