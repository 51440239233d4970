# reflex_msgs/Motor: one Dynamixel's state
float64 joint_angle     # rad, at the joint (after calibration)
float64 raw_angle       # rad, at the motor
float64 velocity        # rad/s
float64 load            # the servo's load reading
float64 voltage         # V
int32 temperature       # deg C
string error_state
