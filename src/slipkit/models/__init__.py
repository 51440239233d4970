"""Learned models: the deep predictive model (torch, for training) and its torch-free runtime."""
