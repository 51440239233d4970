"""ROS bag import: synthetic ROS 1 and ROS 2 (MCAP) bags written with rosbags' writer,
read through the mapping files into datasets; a pivot import that ``slipkit train`` takes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from slipkit.cli import main
from slipkit.core.bags import load_bag_mapping, read_bag, typestore
from slipkit.core.config import ConfigError
from slipkit.hand.hardware.reflex import (
    REFLEX_TYPES,
    import_reflex_bags,
    read_reflex,
)
from slipkit.pivot.data.lerobot import read_dataset
from slipkit.pivot.hardware.recording import import_bags

G = 9.81


def _hand_msg(store, t: float):
    Hand = store.types["reflex_msgs/msg/Hand"]
    Finger = store.types["reflex_msgs/msg/Finger"]
    Motor = store.types["reflex_msgs/msg/Motor"]
    fingers = [
        Finger(
            proximal=np.float32(0.1 * f + t),
            distal_approx=np.float32(0.05 * f),
            contact=np.array([i < 3 for i in range(9)], dtype=bool),
            pressure=np.arange(9, dtype=np.float32) + 100 * f + 10 * t,
        )
        for f in range(3)
    ]
    motors = [
        Motor(joint_angle=0.1 * m, raw_angle=0.0, velocity=0.0, load=50.0 * m + t, voltage=12.0,
              temperature=30, error_state="")
        for m in range(4)
    ]  # fmt: skip
    return Hand(finger=fingers, motor=motors)


def test_reflex_hand_from_a_ros1_bag(tmp_path):
    store = typestore(REFLEX_TYPES)
    path = tmp_path / "hand.bag"
    with Writer1(path) as w:
        conn = w.add_connection(
            "/reflex_takktile/hand_state", "reflex_msgs/msg/Hand", typestore=store
        )
        for k in range(50):  # 50 Hz for 1 s
            t = k * 0.02
            w.write(
                conn,
                int(1e9 + t * 1e9),
                store.serialize_ros1(_hand_msg(store, t), "reflex_msgs/msg/Hand"),
            )
    out = tmp_path / "reflex"
    assert main(["import-bags", "--task", "reflex", "--bags", str(path), "--out", str(out)]) == 0
    info, (ep,) = read_reflex(out)
    assert info["total_episodes"] == 1
    p = ep.arrays["observation.pressure"]
    # 250 Hz frames over 0.98 s: 246, each holding the newest 50 Hz message
    assert p.shape == (246, 27)
    np.testing.assert_allclose(p[0, 9:18], np.arange(9) + 100)  # finger 1's sensors
    np.testing.assert_allclose(p[-1, 0], 10 * 0.98, rtol=1e-5)  # the last message's
    np.testing.assert_array_equal(
        ep.arrays["observation.contact"][0, :9], [1, 1, 1, 0, 0, 0, 0, 0, 0]
    )
    np.testing.assert_allclose(ep.arrays["observation.motor_load"][0], [0, 50, 100, 150])
    assert ep.arrays["observation.state"].shape == (246, 33)


def _ros2_demo(path, store, seed: int) -> None:
    """A gripper + tactile session: the bar pivots 10 -> 150 deg after an opening."""
    rng = np.random.default_rng(seed)
    Float32MultiArray = store.types["std_msgs/msg/Float32MultiArray"]
    MultiArrayLayout = store.types["std_msgs/msg/MultiArrayLayout"]
    Float32 = store.types["std_msgs/msg/Float32"]
    JointState = store.types["sensor_msgs/msg/JointState"]
    Imu = store.types["sensor_msgs/msg/Imu"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Quat = store.types["geometry_msgs/msg/Quaternion"]
    Vec = store.types["geometry_msgs/msg/Vector3"]
    layout = MultiArrayLayout(dim=[], data_offset=0)
    cov = np.zeros(9)
    with Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        topics = {
            "/tactile/static": "std_msgs/msg/Float32MultiArray",
            "/tactile/dynamic": "std_msgs/msg/Float32MultiArray",
            "/gripper/joint_states": "sensor_msgs/msg/JointState",
            "/gripper/command": "std_msgs/msg/Float32",
            "/arm/joint_states": "sensor_msgs/msg/JointState",
            "/object/imu": "sensor_msgs/msg/Imu",
        }
        conns = {t: w.add_connection(t, m, typestore=store) for t, m in topics.items()}
        speed = rng.uniform(250, 350)  # deg/s after the opening at 0.2 s
        for k in range(80):
            t = k * 0.01
            ns = int(5e9 + t * 1e9)
            theta = 10.0 + max(0.0, t - 0.2) * speed
            theta = min(theta, 150.0)
            header = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")
            taxels = np.clip(rng.normal(20, 5, 56) + theta / 10, 0, None).astype(np.float32)
            msgs = {
                "/tactile/static": Float32MultiArray(layout=layout, data=taxels),
                "/tactile/dynamic": Float32MultiArray(
                    layout=layout, data=np.full(2, 30.0 if t > 0.2 and theta < 150 else 0.1, np.float32)
                ),
                "/gripper/joint_states": JointState(header=header, name=["finger_joint"],
                    position=np.array([0.6 if t < 0.2 else 0.58]), velocity=np.zeros(1), effort=np.zeros(1)),
                "/gripper/command": Float32(data=np.float32(191 if t < 0.2 else 185)),
                "/arm/joint_states": JointState(header=header, name=[f"j{i}" for i in range(6)],
                    position=np.r_[np.zeros(5), math.radians(10.0)], velocity=np.zeros(6), effort=np.zeros(6)),
                "/object/imu": Imu(header=header, orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0),
                    orientation_covariance=cov, angular_velocity=Vec(x=0.0, y=0.0, z=0.0),
                    angular_velocity_covariance=cov,
                    linear_acceleration=Vec(x=G * math.cos(math.radians(theta)), y=0.0,
                                            z=G * math.sin(math.radians(theta))),
                    linear_acceleration_covariance=cov),
            }  # fmt: skip
            for topic, msg in msgs.items():
                w.write(conns[topic], ns, store.serialize_cdr(msg, topics[topic]))


def test_ros2_mcap_bags_import_into_a_dataset_that_train_accepts(tmp_path):
    store = typestore()
    bags = []
    for seed in range(10):
        _ros2_demo(tmp_path / f"demo{seed}", store, seed)
        bags.append(tmp_path / f"demo{seed}")
    out = tmp_path / "demos"
    assert (
        main(["import-bags", "--task", "pivot", "--bags", *map(str, bags), "--out", str(out)]) == 0
    )
    info, episodes = read_dataset(out)
    assert info["total_episodes"] == 10 and info["total_frames"] == 10 * 80
    ep = episodes[0]
    labels = ep.arrays["label.accel_angle"]
    assert labels[0] == pytest.approx(10.0, abs=1e-3) and labels[-1] == pytest.approx(
        150.0, abs=1e-3
    )
    assert ep.arrays["observation.gripper_closing"][0] == pytest.approx(0.6 * 318.75, rel=1e-6)
    assert ep.arrays["observation.ee_angle"][0] == pytest.approx(10.0, abs=1e-4)
    assert ep.arrays["observation.state"].shape == (80, 60)
    pytest.importorskip("torch")
    run = tmp_path / "runs"
    code = main(["train", "--data", str(tmp_path / "demos"), "--max-epochs", "3",
                 "--no-compare-splits", "--out", str(run)])  # fmt: skip
    assert code == 0
    (folder,) = run.iterdir()
    assert (folder / "model.onnx").is_file()


def test_mapping_errors_name_the_field(tmp_path):
    with pytest.raises(ConfigError, match="rate_hz = 0"):
        load_bag_mapping({"rate_hz": 0, "channels": {"a": {"topic": "/a", "fields": ["data"]}}})
    with pytest.raises(ConfigError, match="channels.a.fields"):
        load_bag_mapping({"channels": {"a": {"topic": "/a", "fields": ["data[x]"]}}})
    with pytest.raises(ConfigError, match="unknown field channels.a.topik"):
        load_bag_mapping({"channels": {"a": {"topik": "/a"}}})
    store = typestore()
    _ros2_demo(tmp_path / "bag", store, 0)
    wrong = load_bag_mapping({"channels": {"a": {"topic": "/tactile/static", "fields": ["datum"]}}})
    with pytest.raises(ConfigError, match="no field 'datum'"):
        read_bag(tmp_path / "bag", wrong)
    missing = load_bag_mapping({"channels": {"a": {"topic": "/nothing", "fields": ["data"]}}})
    with pytest.raises(ConfigError, match="no messages on topic /nothing"):
        read_bag(tmp_path / "bag", missing)
    with pytest.raises(ConfigError, match="channels.static: the pivot import needs it"):
        import_bags([tmp_path / "bag"], wrong_but_readable(), tmp_path / "ds")
    with pytest.raises(ConfigError, match="the hand dataset is 250 Hz"):
        import_reflex_bags([tmp_path / "bag"], wrong_but_readable(), tmp_path / "ds2")


def wrong_but_readable():
    return load_bag_mapping(
        {"channels": {"dynamic": {"topic": "/tactile/dynamic", "fields": ["data"]}}}
    )
