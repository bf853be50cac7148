"""The action fuzz of ``tests/test_fuzz_actions.py`` at scale: every env form, tens of thousands
of bad actions (seeded), each of which must be refused with a ``ValueError``/``TypeError`` naming
the agent or the input, leave the state bit-identical, and leave the trajectory that of a clean
run. Also runs the per-world vector views (``CentralizedVectorEnv``, ``SingleAgentVectorEnv``)
where :mod:`uavspoof_env.views.gymnasium_vector` has them, and adds to the test's bad actions array-likes numpy
cannot read (torch tensors that need grad, of bfloat16 or on the meta device, when torch is
installed; an object whose ``__array__`` raises), whole and as entries.

Then, for the PettingZoo forms (parallel, AEC), bad resets and copies in mid-episode: a bad seed
(negative, a bool, not an int) or non-dict options must be refused naming ``seed`` or ``options``
and change no state; a ``copy.deepcopy`` or ``pickle`` round trip must step on bit-identically.
Writes ``fuzz.json`` and ``fuzz.md`` to ``--out``.

    python benchmarks/fuzz.py [--steps 1000] [--bad-per-step 10] [--seed 0] [--out benchmarks/results]
"""

from __future__ import annotations

import argparse
import copy
import pickle
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the harness is the test's, so both check the same things

import _results  # noqa: E402
import test_fuzz_actions as harness  # noqa: E402

try:
    import torch
except ImportError:  # the unreadable tensors are left out
    torch = None

UNREADABLE_SHARE = 0.1  # of the entries and of the whole inputs drawn


class NoArray:
    """An array-like whose ``__array__`` raises, as a broken one's would."""

    def __array__(self, *args, **kwargs):
        raise RuntimeError("no array here")

    def __repr__(self) -> str:
        return "NoArray()"


def unreadable(shape: tuple[int, ...] = ()) -> list:
    """Array-likes of ``shape`` that numpy cannot read."""
    out: list = [NoArray()]
    if torch is not None:
        out += [
            torch.zeros(shape, requires_grad=True),
            torch.zeros(shape, dtype=torch.bfloat16),
            torch.zeros(shape, device="meta"),
        ]
    return out


_test_entries, _test_whole = harness._entries, harness._whole


def _entries(rng):
    """The test's bad entries, and now and then one numpy cannot read (a 0-d tensor or ``NoArray``)."""
    if rng.random() < UNREADABLE_SHARE:
        pool = unreadable()
        return pool[int(rng.integers(len(pool)))], False
    return _test_entries(rng)


def _whole(rng, g):
    """The test's bad whole inputs, and now and then one of the action's shape numpy cannot read."""
    if rng.random() < UNREADABLE_SHARE:
        pool = unreadable(g.shape)
        return pool[int(rng.integers(len(pool)))]
    return _test_whole(rng, g)


harness._entries, harness._whole = _entries, _whole  # bad_array draws from these


class CentralizedVector(harness.GymVector):
    name = "gym_vector.CentralizedVectorEnv"
    shape = (2, 9)

    def make(self):
        from uavspoof_env.views.gymnasium_vector import CentralizedVectorEnv

        return CentralizedVectorEnv(num_envs=2, max_steps=harness.MAX_STEPS)


class SingleAgentVector(harness.GymVector):
    name = "gym_vector.SingleAgentVectorEnv"
    agents = ["uav_1"]
    shape = (2, 3)

    def make(self):
        from uavspoof_env.views.gymnasium_vector import SingleAgentVectorEnv

        return SingleAgentVectorEnv(num_envs=2, max_steps=harness.MAX_STEPS)


def forms() -> list[type]:
    from uavspoof_env.views import gymnasium_vector as gym_vector

    extra = [f for f in (CentralizedVector, SingleAgentVector) if hasattr(gym_vector, f.name.split(".")[1])]
    return harness.FORMS + extra


BAD_SEEDS = [-1, -(2**70), True, False, np.True_, 1.5, np.float64(2.0), "0", b"0", object()]
BAD_OPTIONS = [3, "seed", ["a"], ("a", 1), np.zeros(2), object()]
COPY_STEPS = 5  # good steps a copy must fly as the original does
RESET_FAILURES = ("accepted", "wrong_error", "unnamed", "state_changed", "copy_differs")


def fuzz_resets(form_cls, seed: int, steps: int, tries_per_step: int) -> dict:
    """``steps`` good steps of a PettingZoo form; before each, ``tries_per_step`` bad resets, and
    with probability 0.1 a copy (``deepcopy`` or ``pickle``) that must fly the next
    :data:`COPY_STEPS` good steps bit-identically to the original."""
    rng, form = np.random.default_rng([seed, 2]), form_cls(seed)
    counts, examples = Counter(), []

    def fail(what, value, detail=""):
        counts[what] += 1
        if len(examples) < 5:
            examples.append(f"{what} {value!r} {detail}")

    for _ in range(steps):
        before = form.state()
        for _ in range(tries_per_step):
            if rng.random() < 0.6:
                kwargs, label = {"seed": BAD_SEEDS[int(rng.integers(len(BAD_SEEDS)))]}, "seed"
            else:
                kwargs, label = {"options": BAD_OPTIONS[int(rng.integers(len(BAD_OPTIONS)))]}, "options"
            try:
                form.env.reset(**kwargs)
            except (ValueError, TypeError) as err:
                if f"{label}:" in str(err):
                    counts["refused"] += 1
                else:
                    fail("unnamed", kwargs, f"-> {err!r}")
            except Exception as err:  # noqa: BLE001  (any other error is a finding)
                fail("wrong_error", kwargs, f"-> {type(err).__name__}: {err}")
            else:
                fail("accepted", kwargs)
                return {"counts": dict(counts), "examples": examples}  # the episode restarted: the rest is void
            if not harness._same(form.state(), before):
                fail("state_changed", kwargs)
        if rng.random() < 0.1:
            how = "deepcopy" if rng.random() < 0.5 else "pickle"
            twin = copy.deepcopy(form) if how == "deepcopy" else pickle.loads(pickle.dumps(form))
            counts["copies"] += 1
            for _ in range(COPY_STEPS):
                good = form.good(rng)
                if not harness._same(form.step(good), twin.step(good)) or not harness._same(form.state(), twin.state()):
                    fail("copy_differs", how)
                    break
        form.step(form.good(rng))
    return {"counts": dict(counts), "examples": examples}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1000, help="good steps per form")
    p.add_argument("--bad-per-step", type=int, default=10, help="bad actions tried before each good step")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=_results.OUT)
    args = p.parse_args()
    _results.OUT = args.out
    command = "python benchmarks/fuzz.py " + " ".join(sys.argv[1:])
    results = {}
    for form in forms():
        t0 = time.perf_counter()
        r = harness.fuzz(form, args.seed, args.steps, args.bad_per_step)
        r["seconds"] = round(time.perf_counter() - t0, 1)
        r["tried"] = sum(r["kinds"].values())
        results[form.name] = r
        print(f"{form.name}: {r['tried']} bad actions, {dict(r['counts'])}", file=sys.stderr, flush=True)  # progress
    total = sum(r["tried"] for r in results.values())
    failures = sum(r["counts"].get(k, 0) for r in results.values() for k in harness.FAILURES)
    resets = {}
    for form in (harness.Parallel, harness.AEC):
        t0 = time.perf_counter()
        r = fuzz_resets(form, args.seed, args.steps, args.bad_per_step)
        r["seconds"] = round(time.perf_counter() - t0, 1)
        resets[form.name] = r
        print(f"{form.name}: bad resets and copies, {dict(r['counts'])}", file=sys.stderr, flush=True)
    failures += sum(r["counts"].get(k, 0) for r in resets.values() for k in RESET_FAILURES)
    meta = {"command": command.strip(), "seed": args.seed, "steps": args.steps, "bad_per_step": args.bad_per_step}
    meta["torch"] = None if torch is None else torch.__version__
    meta["numpy"] = np.__version__
    data = {"meta": meta, "total_bad_actions": total, "failures": failures, "forms": results, "resets_and_copies": resets}
    _results.write("fuzz", data, render)
    sys.exit(1 if failures else 0)


def render(data: dict) -> str:
    """``fuzz.md`` from ``fuzz.json``: the bad actions per env form, then the bad resets and copies."""
    m, forms = data["meta"], data["forms"]
    rows = [[form, q["tried"], *(q["counts"].get(k, 0) for k in ("refused", *harness.FAILURES)), q["seconds"]]
            for form, q in forms.items()]  # fmt: skip
    action_failures = sum(q["counts"].get(k, 0) for q in forms.values() for k in harness.FAILURES)
    versions = ", ".join(f"{lib} {m[lib]}" for lib in ("numpy", "torch") if m.get(lib))
    blocks = [
        _results.table(["form", "bad actions", "refused as promised", *harness.FAILURES, "s"], rows),
        f"{data['total_bad_actions']:,} bad actions over {len(forms)} env forms, {action_failures} failures"
        + (f" ({versions})." if versions else "."),
    ]
    resets = data.get("resets_and_copies", {})
    if resets:
        kinds = RESET_FAILURES[:-1]
        rows = [[form, sum(r["counts"].get(k, 0) for k in ("refused", *kinds)),
                 *(r["counts"].get(k, 0) for k in ("refused", *kinds, "copies", "copy_differs")), r["seconds"]]
                for form, r in resets.items()]  # fmt: skip
        failed = sum(r["counts"].get(k, 0) for r in resets.values() for k in RESET_FAILURES)
        blocks += [
            "Bad resets (a negative, bool or non-int seed, options that are not a dict) and copies in mid-episode "
            "(`copy.deepcopy`, `pickle`) of the PettingZoo forms:",
            _results.table(["form", "bad resets", "refused as promised", *kinds, "copies", "copy_differs", "s"], rows),
            f"Bad resets and mid-episode copies of the PettingZoo forms: {failed} failures.",
        ]
    return _results.section(
        "fuzz",
        f"Seeded random bad actions (seed {m['seed']}) over every env form: wrong shapes and types, NaN/inf, strings, "
        "complex numbers, dates, `None`, ragged lists, bools, and array-likes numpy cannot read. Each must be refused "
        "with a `ValueError` or `TypeError` naming the agent, change no state, and leave the run what it would have "
        "been with a good action.",
        m["command"],
        m.get("machine"),
        *blocks,
    )


if __name__ == "__main__":
    main()
