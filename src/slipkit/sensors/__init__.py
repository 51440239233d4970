"""Sensor models (numpy only): taxel arrays, dynamic sensors, accelerometers."""
