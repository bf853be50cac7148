"""The episode store of ``reproduce`` and ``evaluate``: stored
episodes are reused only when what determines them is unchanged; torn and damaged files."""

import json
import os
import signal
import time
from pathlib import Path

import pytest

from uavspoof_env.behaviour import BEHAVIOUR_VERSIONS, ENV
from uavspoof_env.harness import store
from uavspoof_env.harness.reproduce import fly

ROOT = Path(__file__).resolve().parent.parent
SPEC = {"command": "test", "seed": 0}


def _write(path: Path, n: int) -> None:
    with store.EpisodeLog(path) as log:
        for i in range(n):
            log.append(SPEC | {"seed": i}, {"seed": i, "steps": 10 + i})


def test_append_and_load_round_trip(tmp_path):
    path = tmp_path / "episodes.jsonl"
    _write(path, 3)
    lines = path.read_text().splitlines()
    assert len(lines) == 3 and all(json.loads(x)["spec"]["seed"] == i for i, x in enumerate(lines))
    records = store.load(path)
    assert sorted(r["steps"] for r in records.values()) == [10, 11, 12]
    assert all(h == store.spec_hash(r["spec"]) for h, r in records.items())


def test_a_torn_last_line_is_dropped_said_and_its_episode_rerun(tmp_path):
    path = tmp_path / "episodes.jsonl"
    _write(path, 2)
    whole = path.read_bytes()
    path.write_bytes(whole + b'{"seed": 2, "steps": 1')  # a kill in the middle of the third write
    said = []
    records = store.load(path, said.append)
    assert len(records) == 2
    assert len(said) == 1 and "half-written last line (line 3" in said[0] and str(path) in said[0]
    assert path.read_bytes() == whole  # cut off, so the next append starts a clean line
    found, todo = store.reuse(path, [SPEC | {"seed": i} for i in range(3)], said.append)
    assert len(found) == 2 and todo == [SPEC | {"seed": 2}]
    assert "reusing 2 stored episode(s), running 1" in said[-1]


def test_damage_elsewhere_names_the_file_and_line(tmp_path):
    path = tmp_path / "episodes.jsonl"
    _write(path, 3)
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + lines[1][:40] + "\n" + lines[2])
    with pytest.raises(store.StoreError, match=r"episodes\.jsonl, line 2: not a JSON record") as err:
        store.load(path)
    assert isinstance(err.value, ValueError)  # the command line prints it as one line
    path.write_text(lines[0] + "[1, 2]\n")
    with pytest.raises(store.StoreError, match="line 2: expected a JSON object"):
        store.load(path)


@pytest.mark.parametrize("folder", ["reference/reproduce", "reference/learning/heldout", "reference/learning/hard"])
def test_committed_results_load_whole_and_keyed(folder, tmp_path):
    """The committed stores are in the keyed format, undamaged, one record per spec."""
    src = (ROOT / folder / "episodes.jsonl").read_bytes()
    path = tmp_path / "episodes.jsonl"
    path.write_bytes(src)  # load may cut a torn line: a copy
    said = []
    records = store.load(path, said.append)
    assert said == [] and len(records) == len(src.splitlines()) > 0
    assert all(store.spec_hash(r["spec"]) == h for h, r in records.items())


def test_records_of_the_older_format_are_read_and_said_to_be_old(tmp_path):
    path = tmp_path / "episodes.jsonl"
    path.write_text(json.dumps({"seed": 0, "policy": "bilevel", "steps": 10}) + "\n")  # no spec: before the keying
    said = []
    assert store.load(path, said.append) == {}
    assert len(said) == 1 and "of an older format" in said[0] and "run again" in said[0]


def test_code_version_is_the_behaviour_versions_and_the_libraries():
    v = store.code_version(("pd_only", "bilevel", "pd_only"))  # sorted, once each
    policies = {"bilevel": BEHAVIOUR_VERSIONS["bilevel"], "pd_only": BEHAVIOUR_VERSIONS["pd_only"]}
    assert v == {"env": ENV, "policies": policies} | {lib: store.version(lib) for lib in store.LIBRARIES}
    assert list(v["policies"]) == ["bilevel", "pd_only"]
    assert v["numpy"] and store.code_version(())["policies"] == {}
    with pytest.raises(ValueError, match="no behaviour version for nope"):
        store.code_version(("nope",))
    spec = {"x": 1, "code": v}
    assert store.spec_hash(spec) == store.spec_hash(json.loads(json.dumps(spec)))  # order-free, JSON-stable
    assert store.spec_hash(spec) != store.spec_hash({"x": 2, "code": v})


# --- reuse through the commands ---------------------------------------------------------------------------


def _case(r_effect=30.0, seeds=(0, 1)):
    return [
        {
            "key": f"pd_only/r{r_effect}/s{s}",
            "policy": "pd_only",
            "scenario": "paper",
            "seed": s,
            "overrides": {"r_effect": r_effect},
        }
        for s in seeds
    ]


def test_reproduce_reuses_only_episodes_whose_spec_is_unchanged(tmp_path, capsys, monkeypatch):
    log = tmp_path / "episodes.jsonl"
    first, _ = fly(_case(), [], log, workers=1)
    assert "reusing 0 stored episode(s), running 2" in capsys.readouterr().out
    again, _ = fly(_case(), [], log, workers=1)  # same settings, same code: all reused
    assert "reusing 2 stored episode(s), running 0" in capsys.readouterr().out
    assert again == first
    moved, _ = fly(_case(r_effect=31.0), [], log, workers=1)  # a setting changed: nothing reused
    assert "reusing 0 stored episode(s), running 2 (2 stored record(s) for other settings" in capsys.readouterr().out
    assert [r["r_effect"] for r in moved] == [31.0, 31.0]
    monkeypatch.setitem(BEHAVIOUR_VERSIONS, "pd_only", BEHAVIOUR_VERSIONS["pd_only"] + 1)  # its behaviour changed: nothing reused
    fly(_case(), [], log, workers=1)
    assert "reusing 0 stored episode(s), running 2" in capsys.readouterr().out
    assert len(log.read_text().splitlines()) == 6  # nothing overwritten


def test_evaluate_reuses_only_episodes_whose_spec_is_unchanged(tmp_path, capsys, monkeypatch):
    import uavspoof_env.agents.evaluate as ev

    suite_episode = ev.suite_episode
    short = lambda s, i: suite_episode(s, i) | {"overrides": suite_episode(s, i)["overrides"] | {"max_steps": 60}}  # noqa: E731
    monkeypatch.setattr(ev, "suite_episode", short)
    a = ev.evaluate(["pd_only"], "paper", 2, tmp_path, workers=1)
    assert "reusing 0 stored episode(s), running 2" in capsys.readouterr().out
    assert ev.evaluate(["pd_only"], "paper", 2, tmp_path, workers=1) == a
    assert "reusing 2 stored episode(s), running 0" in capsys.readouterr().out
    # the suite's episode 1 flies another radius now: that one runs again, episode 0 is reused
    moved = lambda s, i: short(s, i) | ({"overrides": {"r_effect": 45.0, "max_steps": 60}} if i else {})  # noqa: E731
    monkeypatch.setattr(ev, "suite_episode", moved)
    ev.evaluate(["pd_only"], "paper", 2, tmp_path, workers=1)
    assert "reusing 1 stored episode(s), running 1" in capsys.readouterr().out


def _sleep_then(seconds: float) -> int:
    time.sleep(seconds)
    return os.getpid()


def test_a_pool_worker_dies_of_sigterm_even_under_the_parents_handler():
    """The command line turns SIGTERM into KeyboardInterrupt; a worker forked with that handler
    would report the exception and carry on rather than stop when the pool stops it."""
    from concurrent.futures.process import BrokenProcessPool

    from uavspoof_env.harness.rollout import worker_pool

    old = signal.signal(signal.SIGTERM, lambda *a: None)
    try:
        with worker_pool(1) as pool:
            pid = pool.submit(_sleep_then, 0).result()
            slow = pool.submit(_sleep_then, 30)
            os.kill(pid, signal.SIGTERM)
            with pytest.raises(BrokenProcessPool):
                slow.result(timeout=120)
    finally:
        signal.signal(signal.SIGTERM, old)
