"""pivot/model."""
