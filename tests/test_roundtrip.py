"""A run's config.json fed back with --config repeats the run: collect and train."""

import json

import numpy as np
import onnx
import pyarrow.parquet as pq
import pytest
from onnx import numpy_helper

from slipkit.cli import main


def _tables(root):
    return {p.relative_to(root): pq.read_table(p) for p in sorted(root.rglob("*.parquet"))}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "demos"
    assert main(["collect", "--episodes", "12", "--seed", "4", "--out", str(out)]) == 0
    return out


def test_collect_repeated_from_its_config_records_the_same_dataset(dataset, tmp_path):
    doc = json.loads((dataset / "config.json").read_text())
    assert (doc["command"], doc["config"]["out"]) == ("collect", str(dataset))
    assert doc["config"]["demonstrations"]["episodes"] == 12
    again = tmp_path / "again"
    assert main(["collect", "--config", str(dataset / "config.json"), "--out", str(again)]) == 0
    first, second = _tables(dataset), _tables(again)
    assert first.keys() == second.keys() and len(first) >= 2
    for name, table in first.items():
        assert table.equals(second[name]), name
    assert sum(t.num_rows for n, t in first.items() if "data" in n.parts[0]) > 12 * 50


def test_a_refused_collect_writes_nothing(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["collect", "--episodes", "0", "--out", str(out)]) == 2
    assert "--episodes: " in capsys.readouterr().err
    assert not out.exists()


def test_train_repeated_from_its_config_gives_the_same_model(dataset, tmp_path):
    argv = ["train", "--data", str(dataset), "--max-epochs", "3", "--no-compare-splits"]
    assert main(argv + ["--out", str(tmp_path / "a")]) == 0
    (first,) = (tmp_path / "a").iterdir()
    config = first / "config.json"
    assert main(["train", "--config", str(config), "--out", str(tmp_path / "b")]) == 0
    (second,) = (tmp_path / "b").iterdir()

    def weights(run):
        graph = onnx.load(str(run / "model.onnx")).graph
        return {i.name: numpy_helper.to_array(i) for i in graph.initializer}

    w1, w2 = weights(first), weights(second)
    assert w1.keys() == w2.keys() and len(w1) >= 4
    for name in w1:
        np.testing.assert_array_equal(w1[name], w2[name])
    m1 = json.loads((first / "metrics.json").read_text())
    m2 = json.loads((second / "metrics.json").read_text())
    for m in (m1, m2):
        m.pop("wall_time_s", None)
        m.pop("train_wall_s", None)
    assert m1 == m2
