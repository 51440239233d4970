# The Reflex TakkTile hand's state topic -> the hand's channels (slipkit.core.bags).
# reflex_msgs/Hand: finger[3] (9 pressures, 9 contacts, proximal, distal_approx) and motor[4].
rate_hz: 250
channels:
  pressure:        # 27 barometers: fingers 0..2 x sensors 0..8 (proximal .. fingertip)
    topic: /reflex_takktile/hand_state
    fields: ["finger[*].pressure"]
  contact:         # 27 contact flags (the driver's threshold), 0 or 1
    topic: /reflex_takktile/hand_state
    fields: ["finger[*].contact"]
  motor_position:  # the three finger joints (proximal), rad
    topic: /reflex_takktile/hand_state
    fields: ["finger[*].proximal"]
  distal:          # the distal joints' estimates, rad
    topic: /reflex_takktile/hand_state
    fields: ["finger[*].distal_approx"]
  motor_load:      # the three finger motors' loads, then the preshape motor's
    topic: /reflex_takktile/hand_state
    fields: ["motor[*].load"]
