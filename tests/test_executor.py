"""The executor abstraction: local pool, serial and Ray give the same results."""

import pytest

from slipkit.core.config import ConfigError
from slipkit.core.executor import ExecutorConfig, make_executor, worker_info

_square_with_env = worker_info  # importable by Ray workers too


def _fail_on_three(x):
    if x == 3:
        raise ValueError("three")
    return x


@pytest.mark.parametrize("kind", ["serial", "local", "ray"])
def test_executors_agree_and_workers_are_single_threaded(kind):
    with make_executor(ExecutorConfig(kind=kind, workers=2)) as ex:
        results = ex.map(_square_with_env, range(12))
    assert [r[0] for r in results] == [x * x for x in range(12)]
    if kind != "serial":
        assert {r[1] for r in results} == {"1"}
        assert len({r[2] for r in results}) >= 1


def test_results_stream_as_they_finish_with_their_index():
    with make_executor(ExecutorConfig(kind="local", workers=2)) as ex:
        seen = dict(ex.imap_unordered(_square_with_env, [5, 6, 7]))
    assert {i: v[0] for i, v in seen.items()} == {0: 25, 1: 36, 2: 49}


def test_a_failing_task_raises_in_the_caller():
    with (
        make_executor(ExecutorConfig(kind="local", workers=2)) as ex,
        pytest.raises(ValueError, match="three"),
    ):
        ex.map(_fail_on_three, range(6))


def test_unknown_executor_is_refused():
    with pytest.raises(ConfigError, match="kind = 'dask'.*'local', 'serial', 'ray'"):
        ExecutorConfig(kind="dask")
