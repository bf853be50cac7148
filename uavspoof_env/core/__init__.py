"""Pure numpy/scipy math of the paper, in its notation.

Nothing in this package imports gymnasium, pettingzoo, casadi or torch. Every function works on
arrays with arbitrary leading batch dimensions ``(..., )`` so that one UAV and a thousand
environments of fifty UAVs are the same code.
"""

from uavspoof_env.core import bezier, consensus, detector, escape, estimator, model, spoofer

__all__ = ["bezier", "consensus", "detector", "escape", "estimator", "model", "spoofer"]
