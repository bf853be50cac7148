"""Deprecated: the scripted policies are :mod:`uavspoof_env.baselines`, the experiment harness
:mod:`uavspoof_env.harness` and the detection benchmark :mod:`uavspoof_env.benchmarks.detection`.

``import baselines`` and every ``baselines.X`` of the earlier layout still work, as the same
modules, with a ``FutureWarning``; this package goes in the next release.
"""

from uavspoof_env import _renamed

_renamed.install()
_renamed.warn("baselines")

from uavspoof_env.baselines import *  # noqa: E402,F403
from uavspoof_env.baselines import POLICIES, make_bilevel, make_pd_detect, make_pd_only, make_policy  # noqa: E402,F401
