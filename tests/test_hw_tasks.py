"""``slipkit run --hardware`` and ``slipkit collect --hardware`` with the emulator as the
hardware (Modbus TCP on loopback): trials and demonstrations recorded into datasets."""

from __future__ import annotations

import json

from slipkit.cli import main
from slipkit.pivot.data.lerobot import read_dataset
from slipkit.pivot.hardware.emulator import free_port


def _hw_yaml(tmp_path, transport: str = "tcp"):
    path = tmp_path / "hw.yaml"
    path.write_text(f"emulate: true\nreset: scripted\ngripper:\n  transport: {transport}\n")
    return path


def test_run_hardware_records_trials_and_a_dataset(tmp_path, small_model):
    hw = _hw_yaml(tmp_path)
    # the command line, with the model controller (the deadline is generous: the
    # test machine's load is not what is tested here)
    code = main(["run", "--hardware", str(hw), "--model", str(small_model), "--target", "90",
                 "--deadline", "0.2", "--out", str(tmp_path / "runs")])  # fmt: skip
    assert code == 0
    (run,) = (tmp_path / "runs").iterdir()
    (row,) = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines()]
    assert row["fault"] == "" and not row["dropped"]
    assert row["final_deg"] > 30.0 and row["closed_at_s"] > 0  # it pivoted, then re-closed
    assert row["timing"]["frames"] > 50
    info, (episode,) = read_dataset(run / "dataset")
    assert info["slipkit"]["configs"]["hardware"]["emulate"] is True
    labels = episode.arrays["label.accel_angle"]
    assert labels[0] < 20.0 and labels[-1] > 60.0  # the recorded labels show the pivot
    # the recorded closing values are the driver's requests: the hold, then the opening
    commands = episode.arrays["action"].ravel()
    closing = episode.arrays["observation.gripper_closing"].ravel()
    assert commands[0] > closing[0] > 100  # the hold's request is past the contact
    assert commands.min() < commands[0] and commands[-1] == 255  # opened, then re-closed


def test_collect_hardware_and_bad_input(tmp_path, capsys):
    hw = _hw_yaml(tmp_path)
    out = tmp_path / "demos"
    assert main(["collect", "--hardware", str(hw), "--episodes", "1", "--out", str(out)]) == 0
    info, (ep,) = read_dataset(out)
    assert info["total_episodes"] == 1 and info["slipkit"]["complete"]
    # the demonstration pivots the bar from the start past the recording's rest angle
    labels = ep.arrays["label.accel_angle"]
    assert labels[0] < 20.0 and labels[-1] > 140.0
    bad = tmp_path / "bad.yaml"
    bad.write_text("gripper:\n  port: 70000\n")
    assert main(["collect", "--hardware", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "hardware.gripper.port = 70000 is out of range" in capsys.readouterr().err
    assert main(["run", "--hardware", str(tmp_path / "none.yaml")]) == 2
    # real devices that do not answer: a clear error (exit 2), no traceback
    (tmp_path / "empty.bin").write_bytes(b"")
    real = tmp_path / "real.yaml"
    real.write_text(
        f"gripper:\n  transport: tcp\n  port: {free_port()}\n  timeout_s: 0.05\n"
        f"tactile:\n  kind: replay\n  replay_file: {tmp_path / 'empty.bin'}\n"
    )
    capsys.readouterr()
    assert main(["run", "--hardware", str(real), "--controller", "reactive"]) == 2
    assert "--hardware: gripper: cannot connect over tcp 127.0.0.1" in capsys.readouterr().err
