"""The task registry and the CLI built from it: options from config fields, --quick,
--config round trips, refusals with exit code 2."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

import numpy as np
import pytest

from slipkit import cli, registry
from slipkit.core.config import ConfigError, param, validate
from slipkit.core.registry import (
    build_config,
    config_document,
    config_from_document,
    get_task,
    task,
)
from slipkit.core.runs import write_json
from slipkit.pivot.objects import ObjectSpec


@dataclass(frozen=True)
class ToyInner:
    gain: float = param(1.0, unit="N", ge=0.0, le=10.0, doc="Gain of the toy.")

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class ToyConfig:
    inner: ToyInner = param(ToyInner(), doc="Inner settings.")
    trials: int = param(3, ge=1, le=100, doc="Trials.")
    seed: int = param(0, ge=0, doc="Seed.")
    widths: tuple[int, ...] = param((1, 2), ge=1, le=512, doc="Widths.")
    objects: tuple[ObjectSpec, ...] = param((), doc="Objects (empty: one default bar).")
    shuffle: bool = param(False, doc="Shuffle.")

    def __post_init__(self) -> None:
        validate(self)

    def quick(self) -> ToyConfig:
        return dataclasses.replace(self, trials=1)


@task(
    "toy",
    config=ToyConfig,
    command="toy-run",
    help="a seeded toy run",
    flags={
        "seed": "seed",
        "trials": "trials",
        "gain": "inner.gain",
        "widths": "widths",
        "objects": "objects",
        "shuffle": "shuffle",
    },
)
def run_toy(cfg: ToyConfig, run_dir, executor) -> None:
    rng = np.random.default_rng(cfg.seed)
    masses = [o.mass_kg for o in cfg.objects] or [0.2]
    values = rng.normal(size=cfg.trials) * cfg.inner.gain + sum(cfg.widths) + sum(masses)
    write_json(run_dir / "summary.json", {"values": values.tolist(), "shuffle": cfg.shuffle})


@pytest.fixture
def toy_only(monkeypatch):
    """The CLI with the toy task (and whatever robot tasks are registered)."""
    monkeypatch.setattr(registry, "_loaded", True)


def _single_run(root):
    runs = sorted(p for p in root.iterdir() if p.is_dir())
    assert len(runs) == 1, runs
    return runs[0]


def test_options_take_type_and_range_from_the_config_fields(tmp_path, toy_only, capsys):
    objects = tmp_path / "objs.yaml"
    objects.write_text("objects:\n  - {name: a, mass_kg: 0.3}\n  - {name: b, mass_kg: 0.5}\n")
    argv = ["toy-run", "--out", str(tmp_path / "r"), "--seed", "3", "--gain", "2.5"]
    argv += ["--widths", "4", "8", "--objects", str(objects), "--shuffle", "--executor", "serial"]
    assert cli.main(argv) == 0
    run = _single_run(tmp_path / "r")
    doc = json.loads((run / "config.json").read_text())
    assert doc["command"] == "toy-run" and doc["task"] == "toy"
    c = doc["config"]
    assert c["seed"] == 3 and c["inner"]["gain"] == 2.5 and c["widths"] == [4, 8]
    assert [o["mass_kg"] for o in c["objects"]] == [0.3, 0.5] and c["shuffle"] is True
    # the object file is inlined: the run no longer depends on it
    objects.unlink()
    again = tmp_path / "again"
    assert cli.main(["toy-run", "--config", str(run / "config.json"), "--out", str(again)]) == 0
    first = json.loads((run / "summary.json").read_text())
    second = json.loads((_single_run(again) / "summary.json").read_text())
    assert first == second and len(first["values"]) == 3
    assert "run folder:" in capsys.readouterr().out


def test_flags_override_a_config_file_and_quick_is_one_method(tmp_path, toy_only):
    spec = get_task("toy-run", "toy")
    cfg_file = tmp_path / "c.json"
    cfg_file.write_text(json.dumps(config_document(spec, ToyConfig(trials=7, seed=5))))
    cfg = build_config(spec, cfg_file, quick=False, overrides={"seed": 9, "trials": None})
    assert (cfg.trials, cfg.seed) == (7, 9)
    assert build_config(spec, None, quick=True).trials == 1
    # a bare mapping of the task config is accepted too
    cfg_file.write_text(json.dumps({"trials": 4, "inner": {"gain": 0.5}}))
    assert build_config(spec, cfg_file).inner.gain == 0.5


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--gain", "11"], "inner.gain = 11.0 is out of range: allowed [0, 10] N"),
        (["--trials", "0"], "trials = 0 is out of range: allowed [1, 100]"),
        (["--widths", "0"], "widths[0] = 0 is out of range"),
        (["--objects", "/nonexistent.yaml"], "does not exist"),
    ],
)
def test_bad_values_exit_2_naming_the_field(tmp_path, toy_only, capsys, argv, needle):
    assert cli.main(["toy-run", "--out", str(tmp_path)] + argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not any(tmp_path.iterdir()), "a refused config makes no run folder"


def test_a_config_of_another_task_is_refused(tmp_path, toy_only, capsys):
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"command": "evaluate", "task": "hold", "config": {}}))
    assert cli.main(["toy-run", "--config", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "does not match this run" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="unknown field config.nope"):
        config_from_document(get_task("toy-run", "toy"), {"config": {"nope": 1}})


def test_every_registered_task_round_trips_its_config():
    """For every task of every command: defaults and the quick preset survive config.json."""
    for command, specs in registry.commands().items():
        for spec in specs.values():
            for quick in (False, True):
                if quick and not hasattr(spec.config, "quick"):
                    continue
                cfg = build_config(spec, None, quick=quick)
                doc = json.loads(json.dumps(config_document(spec, cfg)))
                assert config_from_document(spec, doc) == cfg, (command, spec.name, quick)


def test_evaluate_lists_its_tasks_as_choices(capsys):
    with pytest.raises(SystemExit):
        cli.main(["evaluate", "--help"])
    out = capsys.readouterr().out
    for name in ("pivot", "transport", "hold", "rigidity"):
        assert name in out
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["evaluate", "--task", "nope"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'nope'" in capsys.readouterr().err


def test_a_run_folder_of_an_older_layout_is_refused_clearly(tmp_path):
    from slipkit.core.runs import read_run_config

    (tmp_path / "config.json").write_text(json.dumps({"toy": {"trials": 2}}))
    with pytest.raises(ConfigError, match="not a run's config.json"):
        read_run_config(tmp_path, ToyConfig)
    (tmp_path / "config.json").write_text(json.dumps({"config": {"trials": 2}}))
    assert read_run_config(tmp_path, ToyConfig).trials == 2
