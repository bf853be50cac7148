"""The learning features, now part of the environment (:mod:`uavspoof_env.features`); kept here
so that the committed models' settings, which name this module, still load."""

from uavspoof_env.features import DIM, NAMES, features

__all__ = ["DIM", "NAMES", "features"]
