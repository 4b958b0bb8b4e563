"""Stable-baselines3 agent factories for the complexity-augmented environments."""
