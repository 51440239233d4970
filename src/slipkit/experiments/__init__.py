"""Protocols, metrics and reports: the papers' experiments, run on a world."""
