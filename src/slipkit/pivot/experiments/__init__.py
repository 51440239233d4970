"""pivot/experiments."""
