"""pivot/control."""
