"""Config machinery and object files: safe parsing, unknown fields, ranges."""

import json

import pytest

from slipkit.core.config import ConfigError, describe, from_dict, to_dict
from slipkit.pivot.objects import ObjectSpec, load_object, load_object_set
from slipkit.pivot.world import PivotWorldConfig


def test_round_trip_of_the_full_world_config():
    cfg = PivotWorldConfig()
    again = from_dict(PivotWorldConfig, json.loads(json.dumps(to_dict(cfg))))
    assert again == cfg


def test_nested_unknown_field_names_its_path():
    with pytest.raises(ConfigError, match=r"unknown field gripper\.stroke_cm"):
        from_dict(PivotWorldConfig, {"gripper": {"stroke_cm": 8.5}})


def test_nested_out_of_range_names_its_path():
    with pytest.raises(ConfigError, match=r"gripper\.servo_stiffness_n_m = 5.*\[100, 100000\] N/m"):
        from_dict(PivotWorldConfig, {"gripper": {"servo_stiffness_n_m": 5}})


def test_object_set_from_yaml_and_json(tmp_path):
    y = tmp_path / "set.yaml"
    y.write_text(
        "objects:\n"
        "  - name: light\n    mass_kg: 0.1\n"
        "  - name: long\n    length_mm: 300\n    grasp_offset_mm: 80\n    friction: 0.9\n"
    )
    specs = load_object_set(y)
    assert [s.name for s in specs] == ["light", "long"]
    assert specs[1].length_mm == 300.0 and specs[1].mass_kg == ObjectSpec().mass_kg
    j = tmp_path / "one.json"
    j.write_text(json.dumps({"name": "rod", "shape": "cylinder", "thickness_mm": 14}))
    assert load_object(j).shape == "cylinder"


@pytest.mark.parametrize(
    "text, words",
    [
        ("objects:\n  - name: a\n    colour: red\n", ["objects[0]", "colour", "allowed fields"]),
        ("objects:\n  - name: a\n    mass_kg: -1\n", ["objects[0].mass_kg", "[0.01, 2]"]),
        ("objects:\n  - name: a\n    mass_kg: heavy\n", ["mass_kg", "must be a number"]),
        ("objects:\n  - name: a\n  - name: a\n", ["appears more than once"]),
        ("objects: []\n", ["non-empty list"]),
        ("objects:\n  - name: a\nextra: 1\n", ["unknown top-level field 'extra'"]),
        ("- just\n- a list\n", ["mapping at the top level"]),
        ("name: [unclosed\n", ["could not be parsed"]),
    ],
)
def test_bad_object_files_are_refused(tmp_path, text, words):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_object_set(p)
    for w in words:
        assert w in str(err.value)


def test_yaml_is_parsed_safely(tmp_path):
    p = tmp_path / "evil.yaml"
    p.write_text("name: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(ConfigError, match="could not be parsed"):
        load_object(p)


def test_missing_file_and_wrong_extension(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_object(tmp_path / "nope.yaml")
    p = tmp_path / "obj.toml"
    p.write_text("x = 1")
    with pytest.raises(ConfigError, match="unsupported extension"):
        load_object(p)


def test_every_field_is_documented():
    rows = describe(PivotWorldConfig)
    assert len(rows) > 40
    undocumented = [r[0] for r in rows if not r[3] and not r[0].endswith("name")]
    assert not undocumented, undocumented
