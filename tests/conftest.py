import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import resource
from pathlib import Path

import pytest

DATASET = Path(__file__).resolve().parent.parent / "data" / "pivot-demos"


# ------------------------------------------------------------------ CPU-time durations
# pytest's --durations are wall-clock times, which another job on the machine stretches;
# --cpu-durations=N lists the N tests that used the most processor time (this process and
# the worker processes it waited for), which the load barely changes.
_CPU: dict[str, float] = {}


def pytest_addoption(parser):
    parser.addoption(
        "--cpu-durations",
        type=int,
        default=None,
        metavar="N",
        help="show the N tests (setup + call + teardown) that used the most CPU time",
    )


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    start = _cpu_s()
    yield
    _CPU[item.nodeid] = _cpu_s() - start


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    n = config.getoption("--cpu-durations")
    if n is None or not _CPU:
        return
    tr = terminalreporter
    tr.write_sep("=", f"CPU time: the {n or len(_CPU)} largest (total {sum(_CPU.values()):.0f} s)")
    for nodeid, s in sorted(_CPU.items(), key=lambda kv: -kv[1])[: n or None]:
        tr.write_line(f"{s:8.1f}s  {nodeid}")


@pytest.fixture(scope="session")
def bundled_demos():
    """The bundled demonstrations (100, the paper's set-up, LeRobot v3): read them, or copy
    them before writing next to them."""
    return DATASET


@pytest.fixture(scope="session")
def small_model(tmp_path_factory):
    """A small predictive model (3 epochs on the bundled demonstrations), exported to ONNX:
    what evaluations need to run, not a model to measure."""
    from slipkit.pivot.data.dataset import DatasetConfig, build_samples, split_samples
    from slipkit.pivot.data.lerobot import read_dataset
    from slipkit.pivot.model.dpm import ModelConfig, TrainConfig, export_onnx, train_model

    cfg = DatasetConfig()
    _, episodes = read_dataset(DATASET)
    parts = split_samples(build_samples(episodes, cfg), cfg)
    result = train_model(
        parts["train"],
        parts["val"],
        model_cfg=ModelConfig(hidden=(32, 32)),
        train_cfg=TrainConfig(max_epochs=3),
    )
    return export_onnx(result, tmp_path_factory.mktemp("model") / "small.onnx", {})
