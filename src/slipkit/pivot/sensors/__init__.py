"""pivot/sensors."""
