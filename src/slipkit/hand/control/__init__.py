"""hand/control."""
