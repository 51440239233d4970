"""The command line and the layering rules of DESIGN.md."""

import json
import subprocess
import sys
from pathlib import Path

from importlinter.cli import lint_imports

import slipkit.hand
import slipkit.pivot
from slipkit.cli import main

_PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def test_scripted_slip_writes_config_summary_and_plot(tmp_path, capsys):
    assert main(["slip", "--out", str(tmp_path)]) == 0
    runs = list(tmp_path.iterdir())
    assert len(runs) == 1
    run = runs[0]
    summary = json.loads((run / "summary.json").read_text())
    config = json.loads((run / "config.json").read_text())
    assert (run / "slip_trace.png").stat().st_size > 10_000
    assert config["command"] == "slip"
    assert config["config"]["world"]["object"]["mass_kg"] == 0.2
    # re-close at 120 deg from touch: the bar stops past the target, not dropped
    assert 120.0 < summary["final_angle_deg"] < 180.0
    assert not summary["dropped"]
    assert "run folder:" in capsys.readouterr().out


def test_a_runs_config_fed_back_reproduces_the_run(tmp_path):
    """The physics run of ``slip`` repeated from its own config.json gives the same summary."""
    argv = ["slip", "--target-deg", "100", "--open-force-n", "1.4", "--seed", "3"]
    assert main(argv + ["--out", str(tmp_path / "a")]) == 0
    (first,) = (tmp_path / "a").iterdir()
    assert main(["slip", "--config", str(first / "config.json"), "--out", str(tmp_path / "b")]) == 0
    (second,) = (tmp_path / "b").iterdir()
    one = json.loads((first / "summary.json").read_text())
    two = json.loads((second / "summary.json").read_text())
    one.pop("wall_time_s", None)
    two.pop("wall_time_s", None)
    assert one == two
    assert 90.0 < one["final_angle_deg"] < 180.0
    c1 = json.loads((first / "config.json").read_text())["config"]
    assert c1 == json.loads((second / "config.json").read_text())["config"]


def test_bad_object_file_gives_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "o.yaml"
    bad.write_text("mass_kg: 9\n")
    assert main(["slip", "--object", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "mass_kg" in err and "[0.01, 2]" in err
    assert not any(tmp_path.glob("*-slip")), "no run folder for a refused config"


def test_check_objects_knows_both_robots(capsys, tmp_path):
    hand_set = Path(slipkit.hand.__file__).parent / "bundled" / "rigidity_test.yaml"
    pivot_set = Path(slipkit.pivot.__file__).parent / "bundled" / "pivot_in_range.yaml"
    assert main(["check-objects", str(hand_set)]) == 0
    assert "as hand objects" in capsys.readouterr().out
    assert main(["check-objects", str(pivot_set)]) == 0
    assert "as pivot objects" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects:\n  - {name: x, shape: sphere, mass_kg: 50}\n")
    assert main(["check-objects", str(bad)]) == 2  # a sphere: only the hand has spheres
    err = capsys.readouterr().err
    assert "mass_kg = 50" in err and "[0.01," in err and err.count("\n") == 1
    ambiguous = tmp_path / "amb.yaml"
    ambiguous.write_text("name: y\nshape: box\n")
    assert main(["check-objects", str(ambiguous)]) == 2
    assert "hand and pivot" in capsys.readouterr().err
    assert main(["check-objects", str(ambiguous), "--robot", "pivot"]) == 0
    capsys.readouterr()
    broken = tmp_path / "broken.yaml"
    broken.write_text("objects: [ {name: x\n  mass_kg: : 3\n")
    assert main(["check-objects", str(broken)]) == 2
    err = capsys.readouterr().err
    assert "could not be parsed" in err and err.count("\n") == 1


def test_import_linter_contracts_hold():
    """No circles, no upward imports, controllers free of MuJoCo and torch (pyproject.toml)."""
    assert lint_imports(config_filename=str(_PYPROJECT), no_cache=True, no_logo=True) == 0


def test_control_imports_neither_mujoco_nor_torch():
    code = (
        "import sys, pkgutil, importlib, slipkit.pivot.control, slipkit.hand.control;"
        "[importlib.import_module(m.name) for p in (slipkit.pivot.control, slipkit.hand.control)"
        " for m in pkgutil.walk_packages(p.__path__, p.__name__ + '.')];"
        "import slipkit.core.control, slipkit.core.world;"
        "bad = [m for m in ('mujoco', 'torch') if m in sys.modules]; print(bad); sys.exit(bool(bad))"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
