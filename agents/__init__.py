"""Learned agents on stable-baselines3."""
