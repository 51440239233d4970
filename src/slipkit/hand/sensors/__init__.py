"""hand/sensors."""
