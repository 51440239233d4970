# slipkit run/collect --hardware hw.yaml: the pivot rig of paper 000 (UR arm, Robotiq 2F-85,
# two 4x7 tactile pads with dynamic channels, an accelerometer in the object).
# Every field is optional (defaults: HardwareConfig in slipkit/pivot/hardware/config.py);
# unknown fields and values out of range are refused with the field's name.
emulate: false            # true: the emulator (the MuJoCo pivot world behind Modbus) is the hardware
gripper:
  transport: rtu          # rtu: the gripper's USB/RS-485 adapter; tcp: a Modbus TCP gateway
  serial_port: /dev/ttyUSB0
  baudrate: 115200
  device_id: 9
  host: 192.168.1.11      # tcp only
  port: 502               # tcp only
  timeout_s: 0.02         # each request's answer deadline
  reconnect_attempts: 3
tactile:
  kind: serial            # the frame format: slipkit.pivot.hardware.tactile
  url: /dev/ttyACM0
  baudrate: 921600
  calibration: ""         # per-taxel offset and gain file (JSON or YAML); "" = 0.01 kPa per count
  timeout_frames: 3
imu:
  kind: serial            # the object's accelerometer (the labels); none: no labels
  url: /dev/ttyUSB1
arm:
  host: 192.168.1.10      # the UR controller (RTDE)
  frequency_hz: 500
  wrist3_zero_deg: 0.0    # wrist 3 at a = 0 (tool vertical)
  wrist3_sign: 1
reset: human              # a person places the object between trials and presses Enter
hold_closing: 230         # the firm hold's closing value on your object
world:                    # describes the gripper for the touch opening (stroke, servo stiffness)
  gripper:
    stroke_mm: 85.0
    servo_stiffness_n_m: 2000.0
