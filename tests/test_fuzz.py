"""Property-based fuzzing of every loader and of the command line (issue 14).

Each generated bad input must be refused with a :class:`ConfigError` (the CLI: exit code 2
and one ``slipkit: error:`` line), never a traceback of another kind, and within 2 s
(hypothesis' deadline). Seeded (``derandomize``), so a failure repeats.
"""

import contextlib
import hashlib
import json
import shutil
import string
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from slipkit.cli import main
from slipkit.core import lerobot as fmt
from slipkit.core.config import ConfigError, from_dict, load_mapping
from slipkit.hand.experiments.rigidity_calibration import RigidityCalibration
from slipkit.hand.movement import load_movement
from slipkit.hand.objects import HandObjectSpec, load_hand_object_set
from slipkit.hand.world import HandWorldConfig
from slipkit.pivot.experiments.evaluation import _load_fit
from slipkit.pivot.model.runtime import PredictiveModel
from slipkit.pivot.objects import ObjectSpec, load_object_set
from slipkit.pivot.world import PivotWorldConfig

FUZZ = settings(
    max_examples=40,
    deadline=2000,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

#: How many cases this module generates (the issue asks for at least 200).
CASES = {"counter": 0}

_KEYS = st.text(string.ascii_letters + "_", min_size=1, max_size=12)
_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=30),
)
_JSONISH = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=5), st.dictionaries(_KEYS, inner, max_size=5)),
    max_leaves=20,
)


def _refused(fn, *args) -> str:
    """Call ``fn``: a ConfigError (its bounded message) or a normal return ('')."""
    CASES["counter"] += 1
    try:
        fn(*args)
    except ConfigError as err:
        text = str(err)
        assert len(text) < 2000, text[:200]
        return text
    return ""


def _write(tmp: Path, name: str, data) -> Path:
    p = tmp / name
    if isinstance(data, bytes):
        p.write_bytes(data)
    else:
        p.write_text(data, encoding="utf-8")
    return p


_YAML_TRICKS = st.sampled_from(
    [
        "a: &x [1, 2]\nb: *x\n",  # an alias
        "a: &a [x, x]\nb: &b [*a, *a]\nc: &c [*b, *b]\nd: [*c, *c, *c]\n",  # an alias bomb
        "a: 1\na: 2\n",  # a duplicate key
        "1: x\n",  # a non-string key
        "? [1, 2]\n: 3\n",
        "!!python/object:os.system x\n",
        "a: !!binary aGVsbG8=\n",
        "[" * 200 + "]" * 200,
        "a: " + "9" * 400 + "\n",
        "a: {b: {c: {d: {e: 1}}}}\n",
        "- 1\n- 2\n",
        "",
        "a: b: c\n",
        "\t a: 1\n",
    ]
)


@FUZZ
@given(
    text=st.one_of(_YAML_TRICKS, st.text(max_size=200)), suffix=st.sampled_from([".yaml", ".json"])
)
def test_load_mapping_refuses_bad_text_with_a_config_error(tmp_path, text, suffix):
    p = _write(tmp_path, "f" + suffix, text)
    t0 = time.perf_counter()
    msg = _refused(load_mapping, p)
    assert time.perf_counter() - t0 < 2.0
    assert msg == "" or msg.startswith("file 'f")


@FUZZ
@given(raw=st.binary(max_size=300))
def test_load_mapping_refuses_bad_bytes(tmp_path, raw):
    p = _write(tmp_path, "f.yaml", raw)
    msg = _refused(load_mapping, p)
    assert msg == "" or "f.yaml" in msg


@FUZZ
@given(
    fields=st.dictionaries(
        st.sampled_from([f.name for f in ObjectSpec.__dataclass_fields__.values()] + ["bogus"]),
        _SCALARS,
        max_size=8,
    ),
    many=st.booleans(),
)
def test_object_files_of_both_robots_are_refused_or_loaded(tmp_path, fields, many):
    doc = {"objects": [fields, fields]} if many else fields
    p = _write(tmp_path, "o.json", json.dumps(doc, default=str))
    for loader in (load_object_set, load_hand_object_set):
        msg = _refused(loader, p)
        assert msg == "" or msg.startswith("file 'o.json'")


@FUZZ
@given(
    data=st.dictionaries(_KEYS, _JSONISH, max_size=6),
    which=st.sampled_from([PivotWorldConfig, HandWorldConfig, ObjectSpec, HandObjectSpec]),
)
def test_configs_from_random_mappings(data, which):
    _refused(from_dict, which, data)


_NESTED = {
    "physics": st.dictionaries(
        st.sampled_from(["timestep_s", "impratio", "cone", "iterations"]), _SCALARS, max_size=3
    ),
    "tactile": st.dictionaries(
        st.sampled_from(["rows", "cols", "pitch_mm", "noise_kpa"]), _SCALARS, max_size=3
    ),
    "gripper": st.dictionaries(
        st.sampled_from(["stroke_mm", "speed_min_mm_s", "servo_stiffness_n_m"]),
        _SCALARS,
        max_size=3,
    ),
    "injected_faults": st.lists(
        st.dictionaries(
            st.sampled_from(["kind", "group", "fraction", "start_s"]), _SCALARS, max_size=3
        ),
        max_size=3,
    ),
}


@FUZZ
@given(data=st.fixed_dictionaries({}, optional=_NESTED))
def test_pivot_world_configs_with_bad_nested_fields(data):
    _refused(from_dict, PivotWorldConfig, data)


@FUZZ
@given(
    doc=st.dictionaries(
        st.sampled_from(
            [
                "paper_threshold_n",
                "compliance_threshold_mm_n",
                "fixed_load_n",
                "least_holding_load_n",
                "calibration_grasps",
                "calibration_objects",
                "rigid_load_n",
            ]
        ),
        _JSONISH,
        max_size=7,
    )
)
def test_rigidity_calibration_files(tmp_path, doc):
    p = _write(tmp_path, "calibration.json", json.dumps(doc, default=str))
    _refused(RigidityCalibration.load, p)


@FUZZ
@given(
    doc=st.one_of(
        st.dictionaries(_KEYS, _JSONISH, max_size=3),
        st.fixed_dictionaries(
            {
                "lookahead_fit": st.dictionaries(
                    st.sampled_from(
                        [
                            "intercept_steps",
                            "slope_steps_per_deg_s",
                            "fixed_steps",
                            "n_trials",
                            "bogus",
                        ]
                    ),
                    _JSONISH,
                    max_size=5,
                )
            }
        ),
    )
)
def test_lookahead_calibration_files(tmp_path, doc):
    p = _write(tmp_path, "calibration.json", json.dumps(doc, default=str))
    _refused(_load_fit, p)


_HOLD_MODEL = {"kind": "slipkit.logistic_slip_detector", "mean": [0.0], "std": [1.0],
               "weights": [1.0], "bias": 0.0, "threshold": 0.0, "history": 4}  # fmt: skip


@FUZZ
@given(
    doc=st.one_of(
        st.dictionaries(_KEYS, _JSONISH, max_size=3),
        st.fixed_dictionaries(
            {
                "thresholds": st.one_of(_JSONISH, st.dictionaries(_KEYS, _SCALARS, max_size=3)),
                "models": st.one_of(
                    _JSONISH,
                    st.dictionaries(
                        _KEYS,
                        st.dictionaries(st.sampled_from(sorted(_HOLD_MODEL)), _JSONISH, max_size=8),
                        max_size=2,
                    ),
                ),
                "roc": st.one_of(
                    _JSONISH,
                    st.dictionaries(
                        _KEYS,
                        st.dictionaries(st.sampled_from(["fpr", "tpr", "auc"]), _JSONISH),
                        max_size=2,
                    ),
                ),
                "best": _JSONISH,
            }
        ),
    ),
    raw=st.booleans(),
)
def test_hold_calibration_files_of_a_resumed_run(tmp_path, doc, raw):
    from slipkit.hand.experiments.hold_resume import CALIBRATION_FILE, HoldRunLog

    text = json.dumps(doc, default=str)
    (tmp_path / CALIBRATION_FILE).write_text(text[: len(text) // 2] if raw else text)
    with HoldRunLog(tmp_path) as runlog:
        _refused(runlog.load_calibration)


@FUZZ
@given(rows=st.lists(st.lists(_SCALARS, max_size=6), max_size=5), csv=st.booleans())
def test_movement_files(tmp_path, rows, csv):
    if csv:
        body = "t_s,x_mm,y_mm,z_mm,roll_deg\n" + "\n".join(
            ",".join(str(v) for v in r) for r in rows
        )
        p = _write(tmp_path, "m.csv", body)
    else:
        p = _write(tmp_path, "m.json", json.dumps({"waypoints": rows}, default=str))
    _refused(load_movement, p)


@FUZZ
@given(
    cut=st.integers(0, 10**6), flips=st.lists(st.integers(0, 10**6), max_size=4), meta=st.booleans()
)
def test_damaged_model_files_are_refused_on_load(tmp_path, small_model, cut, flips, meta):
    raw = bytearray(Path(small_model).read_bytes())
    if meta:  # metadata rewritten by hand: the weights no longer match it, or it breaks
        import onnx

        proto = onnx.load_from_string(bytes(raw))
        prop = next(p for p in proto.metadata_props if p.key == "slipkit")
        doc = json.loads(prop.value)
        doc["horizon"] = [10, 0, "x", None, 25][cut % 5]
        text = json.dumps(doc)
        prop.value = text[: len(text) - (flips[0] % 50 if flips else 0)]
        raw = bytearray(proto.SerializeToString())
    else:
        for f in flips:
            raw[f % len(raw)] ^= 0xFF
        raw = raw[: max(1, len(raw) - cut % len(raw))] if cut % 3 else raw
    p = _write(tmp_path, "m.onnx", bytes(raw))
    msg = _refused(PredictiveModel, p)
    if msg:
        assert msg.startswith("m.onnx:"), msg
    else:  # harmless damage (e.g. in the training notes): the model is the same model
        y = PredictiveModel(p).predict(np.zeros(60, dtype=np.float32))
        ref = PredictiveModel(small_model).predict(np.zeros(60, dtype=np.float32))
        assert np.array_equal(y, ref)


_BAD_OPTION = st.sampled_from(
    [
        ["evaluate", "--task", "hold", "--trials", "0"],
        ["evaluate", "--task", "hold", "--trials", "-3"],
        ["evaluate", "--task", "hold", "--trials", "x"],
        ["evaluate", "--task", "hold", "--workers", "1000"],
        ["evaluate", "--task", "hold", "--workers", "-1"],
        ["evaluate", "--task", "hold", "--executor", "gpu"],
        ["evaluate", "--task", "hold", "--seed", "-1"],
        ["evaluate", "--task", "hold", "--seed", "9" * 400],
        ["evaluate", "--task", "pivot"],
        ["evaluate", "--task", "pivot", "--model", "missing.onnx"],
        ["evaluate", "--task", "faults", "--robots", "arm"],
        ["evaluate", "--task", "faults", "--robots", "hand", "--trials", "0"],
        ["evaluate"],
        ["evaluate", "--task", "nope"],
        ["train", "--label-median-frames", "4"],
        ["train", "--label-median-frames", "-1"],
        ["train", "--hidden", "0"],
        ["train", "--data", "no/such/dir", "--max-epochs", "0"],
        ["collect", "--episodes", "0"],
        ["slip", "--target-deg", "nan"],
        ["slip", "--target-deg", "1e400"],
        ["slip", "--open-force-n", "-1"],
        ["check-objects", "missing.yaml"],
        ["config", "--command", "nope"],
        ["evaluate", "--resume", "no/such/run"],
    ]
)


@pytest.fixture(scope="module")
def warm_cli(tmp_path_factory):
    """One untimed call first: the first command imports the task modules (matplotlib,
    MuJoCo: seconds on a loaded machine), which is not the time to refuse an input."""
    with contextlib.suppress(SystemExit):  # argparse's refusal
        main(["evaluate", "--task", "hold", "--trials", "x"])


@FUZZ
@given(args=_BAD_OPTION, junk=st.text(string.printable, max_size=20), extra=st.booleans())
def test_the_cli_refuses_bad_options_with_exit_code_2(
    tmp_path, capsys, warm_cli, args, junk, extra
):
    argv = (
        [*args, "--out", str(tmp_path / "out")]
        if args[0] in ("evaluate", "train", "slip") and "--resume" not in args
        else list(args)
    )
    if extra:  # a bad file behind an option that reads one
        bad = _write(tmp_path, "bad.yaml", "objects: [" + json.dumps(junk) + "]\n")
        argv = ["evaluate", "--task", "hold", "--objects", str(bad), "--out", str(tmp_path / "o")]
    CASES["counter"] += 1
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals (a value of the wrong type)
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, (argv, err[-300:])
    assert "Traceback" not in err and len(err) < 3000
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def _hardware_loaders():
    from slipkit.core.bags import load_bag_mapping
    from slipkit.pivot.experiments.predictive import load_model_config
    from slipkit.pivot.hardware.config import load_hardware
    from slipkit.pivot.hardware.tactile import Calibration

    return {
        "hw.yaml": load_hardware,
        "tactile_calibration.json": Calibration.load,
        "bag_mapping.yaml": load_bag_mapping,
        "best_model_config.json": load_model_config,
    }


_FIELD_NAMES = st.sampled_from(
    ["offset", "gain", "rate_hz", "channels", "hidden", "activation", "architecture",
     "context_frames", "gripper", "tactile", "port", "baud", "arm", "bogus"]
)  # fmt: skip


@FUZZ
@given(
    which=st.sampled_from(sorted(_hardware_loaders())),
    doc=st.one_of(
        st.dictionaries(_FIELD_NAMES, _JSONISH, max_size=5),
        st.dictionaries(_KEYS, _JSONISH, max_size=3),
        _JSONISH,
    ),
    yaml=st.booleans(),
)
def test_hardware_bag_and_model_config_files(tmp_path, which, doc, yaml):
    """hw.yaml, the tactile calibration, a bag mapping, a searched model config."""
    text = json.dumps(doc, default=str)  # JSON is YAML too
    path = _write(tmp_path, which if yaml else Path(which).with_suffix(".json").name, text)
    t0 = time.perf_counter()
    _refused(_hardware_loaders()[which], path)
    assert time.perf_counter() - t0 < 2.0


# ------------------------------------------------------------------ datasets
_SCHEMA = fmt.Schema(
    "fuzz_robot",
    100,
    (
        fmt.Feature("observation.state", "state", "float32", (3,), ["a", "b", "c"], "u"),
        fmt.Feature("action", "action", "float32", (1,), ["g"], "counts"),
    ),
)


@pytest.fixture(scope="module")
def good_dataset(tmp_path_factory):
    """A small committed dataset of 3 episodes and what the validating reader returns."""
    root = tmp_path_factory.mktemp("ds") / "good"
    stager = fmt.Stager(root, _SCHEMA)
    for k in range(3):
        rng = np.random.default_rng(k)
        n = 15 + 4 * k
        stager.write({"state": rng.normal(size=(n, 3)).astype(np.float32),
                      "action": rng.uniform(0, 255, n).astype(np.float32),
                      "timestamp": np.arange(n) * 0.01, "meta": {"episode_index": k}})  # fmt: skip
    fmt.finalize(root, _SCHEMA, "fuzz task", {"configs": {"world": {"m": 1.0}}}, 3)
    return root, _dataset_arrays(root)


def _dataset_arrays(root: Path) -> list:
    _, eps = fmt.read_dataset(root, _SCHEMA)
    return [(ep.meta, ep.task, {k: v.tolist() for k, v in sorted(ep.arrays.items())}) for ep in eps]


def _damage(path: Path, how: str, where: int, junk: bytes) -> None:
    raw = path.read_bytes()
    k = where % max(1, len(raw))
    if how == "delete":
        path.unlink()
    elif how == "truncate":
        path.write_bytes(raw[:k])
    elif how == "flip":
        path.write_bytes(raw[:k] + bytes([raw[k] ^ 0xFF]) + raw[k + 1 :] if raw else b"x")
    elif how == "splice":
        path.write_bytes(raw[:k] + junk + raw[k + len(junk) :])
    else:  # "json": one value of a JSON file replaced (other files: junk appended)
        try:
            doc = json.loads(raw)
        except ValueError:
            path.write_bytes(raw + junk)
            return
        node = doc
        while isinstance(node, dict) and node:
            key = sorted(node)[k % len(node)]
            if not isinstance(node[key], dict) or k % 3 == 0:
                node[key] = json.loads(junk.decode("latin-1")) if junk[:1] == b"[" else junk.hex()
                break
            node = node[key]
        path.write_text(json.dumps(doc))


def _rehash(root: Path) -> None:
    """The manifest made to match the damaged files (what a careless hand edit does)."""
    doc = json.loads((root / fmt.MANIFEST).read_text())
    for rel in list(doc["files"]):
        p = root / rel
        if p.is_file():
            raw = p.read_bytes()
            doc["files"][rel] = {"sha256": hashlib.sha256(raw).hexdigest(), "bytes": len(raw)}
    (root / fmt.MANIFEST).write_text(json.dumps(doc))


@FUZZ
@given(
    which=st.integers(0, 100),
    how=st.sampled_from(["delete", "truncate", "flip", "splice", "json"]),
    where=st.integers(0, 10**6),
    junk=st.one_of(st.binary(min_size=1, max_size=40), st.just(b"[1, 2]")),
    rehash=st.booleans(),
)
def test_damaged_datasets_are_refused_or_read_unchanged(
    tmp_path, good_dataset, which, how, where, junk, rehash
):
    good, reference = good_dataset
    root = tmp_path / "ds"
    shutil.rmtree(root, ignore_errors=True)
    shutil.copytree(good, root)
    files = sorted(p for p in root.rglob("*") if p.is_file())
    target = files[which % len(files)]
    before = target.read_bytes()
    _damage(target, how, where, junk)
    # the manifest made to match: structural damage only (a flipped byte of a float with a
    # matching checksum is other, valid data: nothing can tell, by design)
    rehash = rehash and how in ("delete", "truncate", "json")
    if rehash and target.name != Path(fmt.MANIFEST).name and (root / fmt.MANIFEST).is_file():
        _rehash(root)
    t0 = time.perf_counter()
    msg = _refused(fmt.read_dataset, root, _SCHEMA)
    assert time.perf_counter() - t0 < 2.0
    if msg:
        assert str(root) in msg, msg  # names the dataset (or its file)
        return
    # read without error: the data must be the recorded data, never silently other data
    changed = not target.is_file() or target.read_bytes() != before
    checked = target.parts[-2:] != ("meta", "info.json") and target.name not in (
        "stats.json", "tasks.parquet"
    )  # fmt: skip
    assert _dataset_arrays(root) == reference, (target.name, how)
    assert not (changed and checked and not rehash), (target.name, how)


def test_at_least_200_generated_cases_ran():
    if CASES["counter"] == 0:
        pytest.skip("run with the fuzz tests above")
    assert CASES["counter"] >= 200


def _edited(small_model, tmp_path, edit, name="e.onnx", rehash=True):
    import onnx

    from slipkit.pivot.model.runtime import weights_digest

    proto = onnx.load(str(small_model))
    edit(proto)
    prop = next(p for p in proto.metadata_props if p.key == "slipkit")
    doc = json.loads(prop.value)
    if rehash:
        doc["weights_sha256"] = weights_digest(proto)
    prop.value = json.dumps(doc)
    path = tmp_path / name
    onnx.save(proto, str(path))
    return path


def test_model_artifacts_are_checked_on_load(tmp_path, small_model):
    from onnx import numpy_helper

    def nan_weight(proto):
        t = next(t for t in proto.graph.initializer if t.name == "layer0.weight")
        a = numpy_helper.to_array(t).copy()
        a[0, 0] = np.nan
        t.CopyFrom(numpy_helper.from_array(a, t.name))

    def overwritten(proto):
        t = next(t for t in proto.graph.initializer if t.name == "layer1.bias")
        t.CopyFrom(numpy_helper.from_array(numpy_helper.to_array(t) + 1.0, t.name))

    def horizon(proto):
        prop = next(p for p in proto.metadata_props if p.key == "slipkit")
        doc = json.loads(prop.value)
        doc["horizon"] = 25
        prop.value = json.dumps(doc)

    def fifty_inputs(proto):
        proto.graph.input[0].type.tensor_type.shape.dim[1].dim_value = 50

    cases = [
        (nan_weight, True, "weight 'layer0.weight' holds values that are not finite"),
        (overwritten, False, "SHA-256 differs from the one recorded at export"),
        (horizon, True, "the metadata's horizon is 25"),
        (fifty_inputs, True, "input has shape [None, 50], the metadata says (batch, 60)"),
    ]
    for edit, rehash, message in cases:
        path = _edited(small_model, tmp_path, edit, rehash=rehash)
        with pytest.raises(
            ConfigError,
            match=message.replace("(", r"\(")
            .replace(")", r"\)")
            .replace("[", r"\[")
            .replace("]", r"\]"),
        ):
            PredictiveModel(path)
    assert PredictiveModel(small_model).predict(np.zeros(60, np.float32)).shape == (20,)
