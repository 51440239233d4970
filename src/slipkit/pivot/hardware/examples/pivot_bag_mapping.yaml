# A gripper + tactile topic set -> the pivot dataset's channels (slipkit.core.bags).
# One bag is one demonstration; topics are resampled to 100 Hz (zero-order hold).
rate_hz: 100
channels:
  static:          # std_msgs/msg/Float32MultiArray: 56 taxels in kPa, left pad then right, row-major
    topic: /tactile/static
    fields: ["data"]
  dynamic:         # std_msgs/msg/Float32MultiArray: the two dynamic (vibration) channels
    topic: /tactile/dynamic
    fields: ["data"]
  grip_closing:    # sensor_msgs/msg/JointState of a 2F-85: finger_joint 0 (open) .. 0.8 rad (closed)
    topic: /gripper/joint_states
    fields: ["position[0]"]
    scale: 318.75  # 255 counts / 0.8 rad
  command:         # std_msgs/msg/Float32: the closing value sent to the gripper (counts 0..255)
    topic: /gripper/command
    fields: ["data"]
  ee_angle:        # sensor_msgs/msg/JointState of the UR arm: wrist 3 (rad) -> the angle a (deg)
    topic: /arm/joint_states
    fields: ["position[5]"]
    scale: 57.29577951308232
    offset: 0.0    # minus the wrist-3 position at a = 0, in deg
  accelerometer:   # sensor_msgs/msg/Imu on the object: specific force in its frame (m/s^2)
    topic: /object/imu
    fields: ["linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z"]
