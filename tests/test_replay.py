"""The replay check: a sample of every committed store, per policy and suite, flies again to the
bit (:mod:`uavspoof_env.agents.replay`), so a change of behaviour that did not bump its version is caught."""

from pathlib import Path

import pytest

from uavspoof_env.agents import replay

ROOT = Path(__file__).resolve().parent.parent
STORES = sorted((ROOT / "reference").rglob("episodes.jsonl"))


def test_every_committed_store_is_replayed():
    assert len(STORES) >= 9
    assert all(replay.regenerate_command(p) != "the command that wrote it" for p in STORES)


@pytest.mark.parametrize("path", STORES, ids=[p.parent.relative_to(ROOT).as_posix() for p in STORES])
def test_committed_records_fly_again_to_the_bit(path):
    problems, skipped = replay.check_store(path)
    assert not problems, replay.explain(path, problems)
    assert len(skipped) < len(replay.sample(replay.store.load(path, lambda _: None)))  # something was compared


def test_a_behaviour_change_is_caught_and_named(monkeypatch):
    """The PD gain k_p edited by 1 % without a version bump: the stored record no longer flies."""
    import uavspoof_env.baselines.scripted as scripted

    records = replay.sample(replay.store.load(ROOT / "reference/reproduce/episodes.jsonl", lambda _: None))
    record = next(r for r in records if r["spec"]["policy"] == "pd_detect")
    k_p, k_d = scripted.CoordinatedPD.__init__.__defaults__
    monkeypatch.setattr(scripted.CoordinatedPD.__init__, "__defaults__", (k_p * 1.01, k_d))
    problems = replay.replay([record])
    assert len(problems) == 1 and "pd_detect, seed" in problems[0] and record["spec_hash"] in problems[0]
    message = replay.explain("reference/reproduce/episodes.jsonl", problems)
    assert "uavspoof_env/behaviour.py" in message and "uavspoof reproduce --out reference/reproduce --seeds 20" in message
