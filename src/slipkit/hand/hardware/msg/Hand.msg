# reflex_msgs/Hand (Reflex TakkTile, reflex_takktile driver): the whole hand's state
# finger[0] pointer, finger[1] middle, finger[2] thumb; motor[0..2] fingers, motor[3] preshape
Finger[3] finger
Motor[4] motor
