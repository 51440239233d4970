"""pivot/data."""
