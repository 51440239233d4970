"""Nothing lost: atomic state files, resumable trial logs, evaluations that resume (issue 14)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import DATASET
from slipkit.cli import main
from slipkit.core.config import to_dict
from slipkit.core.faults import FaultCase, FaultSpec
from slipkit.core.runs import TrialLog, has_results, write_json
from slipkit.pivot.experiments.evaluation import PivotEvalConfig
from slipkit.pivot.experiments.faults import PivotFaultsConfig
from slipkit.suites import FaultSuiteConfig


def test_a_torn_last_line_is_dropped_and_the_rest_resumes(tmp_path):
    path = tmp_path / "trials.jsonl"
    with TrialLog(path, resume=False) as log:
        for k in range(3):
            log.append({"key": str(k), "value": k * 1.5})
    with path.open("a") as fh:
        fh.write('{"key": "3", "val')  # SIGKILL in the middle of a write
    log = TrialLog(path)
    assert [r["key"] for r in log.rows()] == ["0", "1", "2"] and "3" not in log
    log.append({"key": "3", "value": 4.5})
    log.close()
    lines = path.read_text().splitlines()
    assert [json.loads(x)["key"] for x in lines] == ["0", "1", "2", "3"]
    assert not list(tmp_path.glob(".*tmp"))  # the rewrite left no temporary file


def test_state_files_are_replaced_whole(tmp_path):
    target = tmp_path / "state.json"
    write_json(target, {"a": 1})
    write_json(target, {"a": [2] * 1000})
    assert json.loads(target.read_text()) == {"a": [2] * 1000}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.json"]
    (tmp_path / "run").mkdir()
    write_json(tmp_path / "run" / "config.json", {})
    assert not has_results(tmp_path / "run")
    (tmp_path / "run" / "trials.jsonl").write_text('{"key": "0"}\n')
    assert has_results(tmp_path / "run")


def _strict(text: str):
    """JSON as the standard defines it: a bare NaN or Infinity is an error."""

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_run_files_are_valid_json_and_trial_logs_read_back_their_nan(tmp_path):
    import numpy as np

    nan, inf = float("nan"), float("inf")
    write_json(tmp_path / "s.json", {"a": nan, "b": [1.0, -inf], "c": np.float32("nan")})
    assert _strict((tmp_path / "s.json").read_text()) == {"a": None, "b": [1.0, None], "c": None}
    row = {"key": "0", "t": nan, "v": [0.5, inf, -inf], "d": {"x": nan}, "none": None}
    with TrialLog(tmp_path / "t.jsonl", resume=False) as log:
        log.append(row)
    (line,) = (tmp_path / "t.jsonl").read_text().splitlines()
    assert _strict(line)["t"] is None and _strict(line)["none"] is None
    back = TrialLog(tmp_path / "t.jsonl").get("0")
    assert np.isnan(back["t"]) and np.isnan(back["d"]["x"]) and back["none"] is None
    assert back["v"][0] == 0.5 and back["v"][1] == inf and back["v"][2] == -inf
    assert set(back) == set(row)  # the reserved key does not leak into the rows


def _small_suite(model: Path) -> FaultSuiteConfig:
    ev = PivotEvalConfig(targets_deg=(90.0,), trials_per_target=2, calibration_trials=4)
    pivot = PivotFaultsConfig(
        evaluation=ev,
        cases=(FaultCase("none"), FaultCase("dead pad", (FaultSpec("dead", group=0),))),
        controllers=("model_adaptive_lookahead",),
    )
    return FaultSuiteConfig(robots=("pivot",), pivot=pivot, model=str(model), data=str(DATASET))


def _summary(run: Path) -> dict:
    return json.loads((run / "pivot" / "faults_summary.json").read_text())


def test_an_interrupted_evaluation_resumes_to_the_same_results(tmp_path, small_model, capsys):
    cfg_file = tmp_path / "suite.json"
    cfg_file.write_text(json.dumps({"config": to_dict(_small_suite(small_model))}))
    args = ["evaluate", "--task", "faults", "--config", str(cfg_file), "--executor", "serial"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    full = next((tmp_path / "a").iterdir())
    # an interruption during the calibration's second pass: half of it, nothing after it
    part = tmp_path / "b" / "run"
    (part / "pivot").mkdir(parents=True)
    (part / "config.json").write_text((full / "config.json").read_text())
    rows = (full / "pivot" / "calibration_trials.jsonl").read_text().splitlines()
    kept = [r for r in rows if not json.loads(r)["key"].startswith("pass2/3")]
    (part / "pivot" / "calibration_trials.jsonl").write_text("\n".join(kept) + "\n")
    capsys.readouterr()
    assert main(["evaluate", "--resume", str(part), "--executor", "serial"]) == 0
    assert _summary(part) == _summary(full)
    assert (part / "pivot" / "calibration.json").read_text() == (
        full / "pivot" / "calibration.json"
    ).read_text()
    # resumed again with every trial finished: nothing runs, the same results
    before = (part / "pivot" / "trials.jsonl").read_text()
    assert main(["evaluate", "--resume", str(part), "--executor", "serial"]) == 0
    out = capsys.readouterr().out
    assert "read from" in out and "4/4 trials already done" in out
    assert (part / "pivot" / "trials.jsonl").read_text() == before
    assert _summary(part) == _summary(full)
    for p in [*part.rglob("*.json"), *full.rglob("*.json")]:
        _strict(p.read_text())  # every file standard JSON (null, never a bare NaN)
    for p in [*part.rglob("*.jsonl"), *full.rglob("*.jsonl")]:
        assert all(_strict(line) for line in p.read_text().splitlines())


def test_resume_refuses_other_options_and_unresumable_runs(tmp_path, capsys):
    run = tmp_path / "r"
    run.mkdir()
    assert main(["evaluate", "--resume", str(run)]) == 2
    assert "not a run folder (no config.json)" in capsys.readouterr().err
    write_json(run / "config.json", {"command": "evaluate", "task": "physics", "config": {}})
    assert main(["evaluate", "--resume", str(run)]) == 2
    assert "task 'physics' cannot resume" in capsys.readouterr().err
    assert main(["evaluate", "--resume", str(run), "--trials", "3"]) == 2
    assert "--trials is not allowed with it" in capsys.readouterr().err


def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text() if (task / "children").exists() else ""
        out |= {int(x) for x in text.split()}
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_sigkill_of_the_main_process_ends_its_workers_and_the_resource_tracker(tmp_path):
    code = (
        "from slipkit.core.executor import ExecutorConfig, make_executor, worker_info\n"
        "import time\n"
        "ex = make_executor(ExecutorConfig(kind='local', workers=2))\n"
        "print(ex.map(worker_info, [1, 2, 3, 4]), flush=True)\n"
        "time.sleep(60)\n"
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, env=env, text=True
    )
    try:
        proc.stdout.readline()  # the workers are up
        kids = set()
        for pid in _children(proc.pid):
            kids |= {pid} | _children(pid)
        assert len(kids) >= 3  # two workers and the resource tracker
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10.0
        while any(_alive(p) for p in kids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [p for p in kids if _alive(p)]
    finally:
        proc.kill()


def test_out_that_is_a_file_and_the_interrupted_message(tmp_path, capsys, monkeypatch):
    import slipkit.hand.experiments.tasks as hand_tasks

    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["evaluate", "--task", "hold", "--quick", "--out", str(afile)]) == 2
    assert "cannot make a run folder there" in capsys.readouterr().err

    def stopped(cfg, run_dir, executor):
        raise KeyboardInterrupt

    monkeypatch.setattr(hand_tasks, "run_hold", stopped)
    assert main(["evaluate", "--task", "hold", "--out", str(tmp_path / "runs")]) == 130
    assert "interrupted before any result was finished" in capsys.readouterr().err

    def stopped_later(cfg, run_dir, executor):
        (run_dir / "trials.jsonl").write_text('{"key": "0"}\n')
        raise KeyboardInterrupt

    monkeypatch.setattr(hand_tasks, "run_hold", stopped_later)
    assert main(["evaluate", "--task", "hold", "--out", str(tmp_path / "runs")]) == 130
    err = capsys.readouterr().err
    assert "finished results are kept in" in err and f"--resume {tmp_path / 'runs'}" in err


def test_an_interrupted_rigidity_evaluation_resumes_to_the_same_results(tmp_path, capsys):
    import dataclasses

    import slipkit.hand.experiments.tasks  # noqa: F401  (registers the hand's tasks)
    from slipkit.core.registry import build_config, config_document, get_task

    objects = tmp_path / "objects.yaml"
    objects.write_text(
        "objects:\n"
        "  - {name: can, shape: cylinder, diameter_mm: 50, length_mm: 100, mass_kg: 0.3}\n"
        "  - {name: foam, shape: cylinder, diameter_mm: 50, length_mm: 100, mass_kg: 0.06, "
        "youngs_modulus_kpa: 40}\n"
    )
    spec = get_task("evaluate", "rigidity")
    cfg = build_config(spec, quick=True, overrides={"objects": str(objects),
                                                    "calibration_objects": str(objects)})  # fmt: skip
    cfg = dataclasses.replace(cfg, grasps=1, hold_trials=0, sweep_kpa=())
    cfg_file = tmp_path / "rigidity.json"
    write_json(cfg_file, config_document(spec, cfg))
    args = ["evaluate", "--task", "rigidity", "--config", str(cfg_file), "--executor", "serial"]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    full = next((tmp_path / "a").iterdir())

    def summary(run):
        doc = json.loads((run / "summary.json").read_text())
        doc.pop("wall_time_s")
        return doc

    rows = (full / "trials.jsonl").read_text().splitlines()
    splits = [json.loads(r)["split"] for r in rows]
    cal, test = splits.index("calibration"), splits.index("test")
    for name, kept, calibrated in (("during-calibration", rows[: cal + 1], False),
                                   ("during-test", rows[: test + 1], True)):  # fmt: skip
        part = tmp_path / name
        part.mkdir()
        (part / "config.json").write_text((full / "config.json").read_text())
        if calibrated:
            (part / "calibration.json").write_text((full / "calibration.json").read_text())
        torn = rows[len(kept)][:25]  # killed in the middle of the next line
        (part / "trials.jsonl").write_text("\n".join(kept) + "\n" + torn)
        capsys.readouterr()
        assert main(["evaluate", "--resume", str(part), "--executor", "serial"]) == 0
        assert ("1 grasps already done" in capsys.readouterr().out) == calibrated
        assert summary(part) == summary(full), name
        back = [json.loads(r) for r in (part / "trials.jsonl").read_text().splitlines()]
        assert sorted(r["split"] for r in back) == sorted(splits)  # no row twice, none torn


def _tiny_hold(tmp_path: Path) -> Path:
    """A hold evaluation small enough for a test: one object and orientation, two fixed
    squeezes and a tightening (the recordings; the two squeezes again on the closed-loop
    trial's own grasp), one trial per closed-loop method."""
    import dataclasses

    import slipkit.hand.experiments.tasks  # noqa: F401  (registers the hand's tasks)
    from slipkit.core.registry import build_config, config_document, get_task
    from slipkit.hand.objects import DEFAULT_HAND_OBJECTS

    spec = get_task("evaluate", "hold")
    sphere = next(o for o in DEFAULT_HAND_OBJECTS if o.shape == "sphere")
    cfg = dataclasses.replace(
        build_config(spec, quick=True, overrides={}),
        protocol="objects", objects=(sphere,), rolls_deg=(0.0,), trials=1, motion="lift",
        levels_rad=(0.0, 0.3), squeeze_levels_rad=(), mlp_epochs=20, videos=False,
    )  # fmt: skip
    path = tmp_path / "hold.json"
    write_json(path, config_document(spec, cfg))
    return path


def test_an_interrupted_hold_evaluation_resumes_to_the_same_results(tmp_path, capsys, monkeypatch):
    from slipkit.hand.experiments.hold_resume import HoldRunLog

    args = ["evaluate", "--task", "hold", "--config", str(_tiny_hold(tmp_path))]
    assert main([*args, "--executor", "serial", "--out", str(tmp_path / "a")]) == 0
    full = next((tmp_path / "a").iterdir())

    def summary(run):
        doc = json.loads((run / "summary.json").read_text())
        doc.pop("wall_time_s")
        return doc

    keep = HoldRunLog._keep
    finished = {"n": 0, "stop": 2}

    def interrupted(self, key, record):  # Ctrl-C once `stop` more trials have finished
        row = keep(self, key, record)
        finished["n"] += 1
        if finished["n"] == finished["stop"]:
            raise KeyboardInterrupt
        return row

    monkeypatch.setattr(HoldRunLog, "_keep", interrupted)
    # during the recordings (2 of 5 done: 2 levels, a tightening, the 2 levels on the
    # closed-loop trial's own grasp): no calibration yet
    assert main([*args, "--executor", "serial", "--out", str(tmp_path / "b")]) == 130
    part = next((tmp_path / "b").iterdir())
    assert not (part / "calibration.json").exists() and len(list((part / "traces").iterdir())) == 2
    # resumed, and interrupted again during the closed loop (the 3 recordings left, then 4
    # of 10 closed loops done)
    finished.update(n=0, stop=7)
    capsys.readouterr()
    assert main(["evaluate", "--resume", str(part), "--executor", "serial"]) == 130
    assert "recordings: 2/5 trials already done" in capsys.readouterr().out
    with (part / "trials.jsonl").open("a") as fh:
        fh.write('{"key": "closed/4", "kind": "clo')  # and killed in the middle of a line
    finished.update(n=0, stop=-1)
    assert main(["evaluate", "--resume", str(part), "--executor", "serial"]) == 0
    out = capsys.readouterr().out
    assert "calibration read from" in out and "closed loop: 4/10 trials already done" in out
    assert summary(part) == summary(full)
    assert not list((part / "traces").glob("recordings-*"))  # removed once calibrated
    lines = (part / "trials.jsonl").read_text().splitlines()
    keys = [_strict(line)["key"] for line in lines]
    assert len(keys) == len(set(keys)) == 15  # 5 recordings and 10 closed loops, each once
    # resumed once more with everything finished: nothing runs, the same results
    assert main(["evaluate", "--resume", str(part), "--executor", "serial"]) == 0
    assert "closed loop: 10/10 trials already done" in capsys.readouterr().out
    assert (part / "trials.jsonl").read_text().splitlines() == lines
    assert summary(part) == summary(full)
    for p in [*part.rglob("*.json"), *full.rglob("*.json")]:
        _strict(p.read_text())
    # a log of an older slipkit (no keys) is refused, not overwritten
    old = tmp_path / "old"
    old.mkdir()
    (old / "config.json").write_text((full / "config.json").read_text())
    unkeyed = '{"kind": "fixed", "object_name": "sphere"}\n'
    (old / "trials.jsonl").write_text(unkeyed)
    assert main(["evaluate", "--resume", str(old), "--executor", "serial"]) == 2
    assert "an older slipkit (rows without a key)" in capsys.readouterr().err
    assert (old / "trials.jsonl").read_text() == unkeyed
