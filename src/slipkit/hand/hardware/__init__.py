"""The hand of paper 001 on real hardware: recorded Reflex TakkTile sessions (ROS bags)."""
