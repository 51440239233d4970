# reflex_msgs/Finger: one finger's joint angles and its 9 TakkTile barometers
float32 proximal        # rad, 0 open .. pi closed
float32 distal_approx   # rad, estimated from the tendon and the proximal angle
bool[9] contact         # per sensor, 0 proximal .. 8 fingertip
float32[9] pressure     # per sensor (driver units), 0 proximal .. 8 fingertip
