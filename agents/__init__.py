"""Learned policies (stable-baselines3): training, loading and evaluation. Imports torch."""
