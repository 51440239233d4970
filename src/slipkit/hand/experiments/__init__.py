"""hand/experiments."""
