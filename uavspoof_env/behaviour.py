"""Behaviour versions: the numbers a stored episode is keyed by (``uavspoof_env/harness/store.py``).

:data:`ENV` is the version of the environment: the kernel, the world, the sensors, the spoofers,
the monitor, the scenario presets and the random scenario generator, and the suites' mission
definitions. :data:`BEHAVIOUR_VERSIONS` gives each policy's: ``bilevel``, ``pd_only`` and
``pd_detect`` (the scripted policies), ``learned`` (the code that turns a learned model's output
into actions: ``uavspoof_env/agents/policy.py``'s ``LearnedPolicy``, ``uavspoof_env/agents/residual.py``, ``uavspoof_env/agents/escape_structured.py``; a learned policy over
the baseline flies ``bilevel`` as well). A policy of the base class ``uavspoof_env.policy.Policy``
is versioned here, by its name, rather than by an attribute of its own.

A version is bumped by one for any change that changes a flown episode (a number, a draw, a step
count), and never for documentation, comments or a refactor: a bump re-flies the stored episodes
that depend on it, and nothing else does. A missed bump is caught by the replay check, a test that
re-flies a sample of the committed records and compares them bit for bit.

The module imports nothing.
"""

ENV = 1
BEHAVIOUR_VERSIONS = {"bilevel": 1, "pd_only": 1, "pd_detect": 1, "learned": 2}


def policy_versions(names) -> dict[str, int]:
    """The versions of the named policy parts an episode flies, by name (sorted; a name given twice
    counts once). An unknown name raises a ValueError that lists the known ones."""
    unknown = sorted(set(names) - set(BEHAVIOUR_VERSIONS))
    if unknown:
        raise ValueError(f"no behaviour version for {', '.join(unknown)}; known: {', '.join(BEHAVIOUR_VERSIONS)}")
    return {name: BEHAVIOUR_VERSIONS[name] for name in sorted(set(names))}
