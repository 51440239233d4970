"""The command line and the layering rules of DESIGN.md."""

import json
import subprocess
import sys

from slipkit.cli import main


def test_scripted_slip_writes_config_summary_and_plot(tmp_path, capsys):
    assert main(["slip", "--out", str(tmp_path)]) == 0
    runs = list(tmp_path.iterdir())
    assert len(runs) == 1
    run = runs[0]
    summary = json.loads((run / "summary.json").read_text())
    config = json.loads((run / "config.json").read_text())
    assert (run / "slip_trace.png").stat().st_size > 10_000
    assert config["world"]["object"]["mass_kg"] == 0.2
    # re-close at 120 deg from touch: the bar stops past the target, not dropped
    assert 120.0 < summary["final_angle_deg"] < 180.0
    assert not summary["dropped"]
    assert "run folder:" in capsys.readouterr().out


def test_bad_object_file_gives_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "o.yaml"
    bad.write_text("mass_kg: 9\n")
    assert main(["slip", "--object", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "mass_kg" in err and "[0.01, 2]" in err
    assert not any(tmp_path.glob("*-slip")), "no run folder for a refused config"


def test_control_imports_neither_mujoco_nor_torch():
    code = (
        "import sys, slipkit.pivot.control.estimation, slipkit.core.world, slipkit.pivot.objects;"
        "import slipkit.hand.control.touch, slipkit.hand.control.slip_detection, slipkit.hand.control.grip;"
        "import slipkit.hand.control.rigidity;"
        "bad = [m for m in ('mujoco', 'torch') if m in sys.modules]; print(bad); sys.exit(bool(bad))"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
