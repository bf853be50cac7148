"""The experiment harness the scripted and the learned side share: episodes flown one at a time
(:mod:`~uavspoof_env.harness.rollout`) or as batched worlds (:mod:`~uavspoof_env.harness.batch_rollout`),
where they run (:mod:`~uavspoof_env.harness.backends`), how they are stored and reused
(:mod:`~uavspoof_env.harness.store`), the paper's reproduction (:mod:`~uavspoof_env.harness.reproduce`,
``uavspoof reproduce``) and its figures (:mod:`~uavspoof_env.harness.figures`).
"""

from uavspoof_env._lazy import submodules

__getattr__ = submodules(__name__)
