"""The paper's math in its notation (numpy/scipy; the per-axis forms are ``register_jitable``, so
the compiled world step in :mod:`uavspoof_env.sim.kernel` runs exactly these functions).

Nothing in this package imports gymnasium, pettingzoo, casadi or torch. The matrix forms work on
arrays with arbitrary leading batch dimensions ``(..., )``; the per-axis forms on scalars or
elementwise on arrays (a few, such as ``velocity_governor``, on scalars only).
"""

from uavspoof_env.core import bezier, consensus, detector, escape, estimator, model, spoofer

__all__ = ["bezier", "consensus", "detector", "escape", "estimator", "model", "spoofer"]
