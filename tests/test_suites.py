"""The powered suites and the sealed test split of ``uavspoof evaluate``
(``uavspoof_env/agents/configs/suites.toml``), and the power calculation of
``benchmarks/suite_power.py`` (:func:`uavspoof_env.agents.stats.minimal_detectable_difference`).

The suites: 500 missions or more of the kinds they say, on seed ranges of their own, the
validation suites' missions unchanged. The sealed split: refused by every ordinary call, given
only with a committed aims file naming it (checked in a throwaway git repository; nothing is
flown here). The power: Connor's formula against seeded simulations of the paired test."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import uavspoof_env.agents.evaluate as ev
from uavspoof_env.agents.stats import (
    discordance_from_variance,
    exact_minimal_detectable_difference,
    exact_paired_binary_power,
    minimal_detectable_difference,
    paired_binary_power,
    paired_difference,
)

ROOT = Path(__file__).resolve().parent.parent
POWERED = ("heldout_power", "hard_power")
SEALED = ("test_heldout", "test_hard")
Z_A, Z_B = stats.norm.ppf(0.975), stats.norm.ppf(0.8)


def _all_missions(suite: str) -> list[dict]:
    s = ev.configured_suites()[suite]
    return [ev.configured_episode(suite, i) for i in range(s["missions"])]


# --- the suites ---------------------------------------------------------------------------------


def test_the_configured_suites_are_the_powered_ones_and_the_sealed_split():
    suites = ev.configured_suites()
    assert set(suites) == set(POWERED) | set(SEALED)
    assert {s for s in suites if ev.is_sealed(s)} == set(SEALED)
    assert all(s["missions"] >= 500 for s in suites.values())
    assert suites["heldout_power"]["kind"] == suites["test_heldout"]["kind"] == "heldout"
    assert suites["hard_power"]["kind"] == suites["test_hard"]["kind"] == "hard"
    assert not set(suites) & set(ev.SUITES)


@pytest.mark.parametrize("suite", ["heldout_power", "test_heldout"])
def test_the_heldout_kind_flies_paper_and_random_missions_of_3_and_5_uavs(suite):
    missions = _all_missions(suite)
    paper = [m for m in missions if m["scenario"] == "paper"]
    rand = [m for m in missions if m["scenario"] == "random"]
    assert len(paper) == len(missions) // 4 and len(paper) + len(rand) == len(missions)
    assert sorted({m["overrides"]["r_effect"] for m in paper}) == sorted(ev.RADII)
    assert {m["overrides"]["num_agents"] for m in rand} == {3, 5}
    assert all(set(m["overrides"]) == {"scenario_seed", "num_agents"} for m in rand)  # the generator's 0.3 ramps


@pytest.mark.parametrize("suite", ["hard_power", "test_hard"])
def test_the_hard_kind_has_5_6_uavs_ramping_biases_and_several_spoofers(suite):
    from uavspoof_env import make_scenario

    missions = _all_missions(suite)
    assert all(m["scenario"] == "random" and m["overrides"]["ramp_probability"] == 1.0 for m in missions)
    combos = {(m["overrides"]["num_agents"], m["overrides"]["num_spoofers"]) for m in missions}
    assert combos == {(n, k) for n in (5, 6) for k in (1, 2, 3)}
    counts = [m["overrides"]["num_spoofers"] for m in missions]
    assert max(counts.count(k) for k in (1, 2, 3)) - min(counts.count(k) for k in (1, 2, 3)) <= 2  # balanced
    for m in missions[:6]:  # the settings the world flies: that many zones, every bias ramping in
        c = make_scenario(m["scenario"], **m["overrides"])
        zones = [c, *c.spoofers]
        assert len(zones) == m["overrides"]["num_spoofers"] and c.num_agents == m["overrides"]["num_agents"]
        assert all(z.bias_ramp_time > 0 for z in zones)


def _seed_ranges() -> dict[str, tuple[int, int]]:
    """Every scenario-seed range in the project, ``[first, last]``: training's, the validation
    suites' (as far as a 10,000-mission run of them would reach), the validation missions', the
    benchmarks' (from their bases, a million seeds each) and the configured suites'."""
    from uavspoof_env.agents.envs import TRAIN_SEEDS

    ranges = {
        "training": (TRAIN_SEEDS[0], TRAIN_SEEDS[1] - 1),
        "heldout": (ev.HELDOUT_BASE, ev.HELDOUT_BASE + 10**4),
        "hard": (ev.HARD_BASE, ev.HARD_BASE + 10**4),
    }
    for name in ("heldout", "hard"):
        seeds = [
            m["overrides"]["scenario_seed"] for m in ev.suite_missions(str(ROOT / "agents/configs/validation" / f"{name}.toml"))
        ]
        ranges[f"validation/{name}"] = (min(seeds), max(seeds))
    for base in (3, 4, 5):  # benchmarks/moving_spoofer.py, multi_spoofer.py, localisation.py
        ranges[f"benchmarks {base}e9"] = (base * 10**9, base * 10**9 + 10**6)
    for name, s in ev.configured_suites().items():
        ranges[name] = (s["scenario_seed"], s["scenario_seed"] + s["missions"] - 1)
    return ranges


def test_every_suite_has_scenario_seeds_of_its_own():
    ranges = _seed_ranges()
    for name in ev.configured_suites():
        lo, hi = ranges[name]
        for other, (a, b) in ranges.items():
            if other != name:
                assert hi < a or b < lo, f"{name} {ranges[name]} overlaps {other} {(a, b)}"
    for suite in ev.configured_suites():  # and the missions draw exactly those
        seeds = [m["overrides"]["scenario_seed"] for m in _all_missions(suite) if "scenario_seed" in m["overrides"]]
        assert len(set(seeds)) == len(seeds) and ranges[suite][0] <= min(seeds) and max(seeds) <= ranges[suite][1]


def test_every_suite_has_reset_seeds_of_its_own_so_no_paper_mission_repeats():
    resets = {name: {m["seed"] for m in _all_missions(name)} for name in ev.configured_suites()}
    validation = {m["seed"] for s in ev.SUITES for m in ev.suite_missions(s, 10**4)}
    for name, seeds in resets.items():
        assert len(seeds) == ev.configured_suites()[name]["missions"] and not seeds & validation
        assert all(not seeds & other for o, other in resets.items() if o != name)
    paper = lambda missions: {(m["overrides"]["r_effect"], m["seed"]) for m in missions if m["scenario"] == "paper"}  # noqa: E731
    assert not paper(_all_missions("heldout_power")) & paper(ev.suite_missions("heldout", 10**4))


@pytest.mark.parametrize("suite", ["heldout", "hard", "paper"])
def test_the_validation_suites_fly_the_missions_of_their_committed_records(suite):
    """Names and missions unchanged: every committed ``bilevel`` record of the validation suites was
    flown on the mission :func:`suite_episode` gives today."""
    with (ROOT / "reference/learning" / suite / "episodes.jsonl").open() as fh:
        specs = [s for line in fh if (s := json.loads(line)["spec"])["policy"] == "bilevel"]
    assert len(specs) >= 10
    for s in specs:
        mission = ev.suite_episode(suite, s["index"])
        assert s["suite"] == suite and {k: s[k] for k in ("scenario", "overrides", "seed")} == mission


def test_a_powered_suite_flies_all_its_missions_by_default_and_its_first_ones_on_request():
    assert len(ev.suite_missions("hard_power")) == 500
    assert ev.suite_missions("heldout_power", 3) == [ev.suite_episode("heldout_power", i) for i in range(3)]
    with pytest.raises(ValueError, match="holds 500 missions"):
        ev.suite_missions("hard_power", 501)
    with pytest.raises(ValueError, match="episode"):
        ev.suite_episode("hard_power", 500)


# --- the sealed split ---------------------------------------------------------------------------


@pytest.mark.parametrize("suite", SEALED)
def test_an_ordinary_evaluate_refuses_the_sealed_split(suite, tmp_path):
    out = tmp_path / "eval"
    with pytest.raises(ev.SealedSuiteError, match=rf"suite {suite}: a suite of the sealed test split.*--unseal AIMS\.toml"):
        ev.evaluate(["bilevel"], suite, 2, out, workers=1)
    assert not out.exists()  # refused before anything flew or was written
    for call in (
        lambda: ev.suite_missions(suite),
        lambda: ev.suite_missions(suite, 1),
        lambda: ev.suite_episode(suite, 0),
        lambda: ev.episode_spec(ev.policy_spec("bilevel"), suite, 0),
    ):
        with pytest.raises(ev.SealedSuiteError, match="sealed"):
            call()
    assert issubclass(ev.SealedSuiteError, ValueError)  # so the command line reports it as an error


def test_the_command_line_refuses_the_sealed_split_with_the_reason(tmp_path, capsys):
    from uavspoof_env.cli.main import main

    out = tmp_path / "eval"
    assert (
        main(["evaluate", "--policy", "bilevel", "--suite", "test_hard", "--episodes", "1", "--workers", "1", "--out", str(out)])
        == 2
    )
    err = capsys.readouterr().err
    assert "uavspoof: error: suite test_hard: a suite of the sealed test split" in err and "--unseal" in err
    assert not out.exists()


def _git(repo: Path, *args: str) -> str:
    ident = ["-c", "user.name=test", "-c", "user.email=test@example.invalid", "-c", "commit.gpgsign=false"]
    return subprocess.run(["git", "-C", str(repo), *ident, *args], check=True, capture_output=True, text=True).stdout.strip()


AIM = '[[aim]]\nrow = "my_row"\nsuites = {suites}\nseeds_needed = 1\nbounds = []\n'


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_unsealing_needs_a_committed_unchanged_aims_file_naming_the_suite(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    aims = repo / "aims.toml"
    aims.write_text(AIM.format(suites='["test_hard"]'))
    with pytest.raises(ev.SealedSuiteError, match="has no commit"):
        ev.suite_missions("test_hard", 2, unseal=aims)
    _git(repo, "add", "aims.toml")
    with pytest.raises(ev.SealedSuiteError, match="has no commit"):  # staged is not committed
        ev.check_unseal(aims, "test_hard")
    _git(repo, "commit", "-q", "-m", "aim")
    unsealed = ev.check_unseal(aims, "test_hard")
    assert unsealed == {"aims": "aims.toml", "commit": _git(repo, "rev-parse", "HEAD"), "rows": ["my_row"]}
    missions = ev.suite_missions("test_hard", 2, unseal=aims)  # given, not flown
    assert [m["overrides"]["scenario_seed"] for m in missions] == [
        ev.configured_suites()["test_hard"]["scenario_seed"] + i for i in (0, 1)
    ]
    with pytest.raises(ev.SealedSuiteError, match="no \\[\\[aim\\]\\] there names test_heldout"):  # another sealed suite
        ev.check_unseal(aims, "test_heldout")
    aims.write_text(AIM.format(suites='["test_hard", "test_heldout"]'))  # changed after its commit
    with pytest.raises(ev.SealedSuiteError, match="differs from its last commit"):
        ev.check_unseal(aims, "test_heldout")
    with pytest.raises(ev.SealedSuiteError, match="cannot read"):
        ev.check_unseal(repo / "missing.toml", "test_hard")
    outside = tmp_path / "loose.toml"  # no repository
    outside.write_text(AIM.format(suites='["test_hard"]'))
    with pytest.raises(ev.SealedSuiteError, match="git"):
        ev.check_unseal(outside, "test_hard")
    with pytest.raises(ValueError, match="only a suite of the sealed test split"):
        ev.suite_missions("hard_power", 2, unseal=aims)


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_an_unsealed_evaluation_flies_and_records_what_unsealed_it(tmp_path, monkeypatch):
    """Through ``evaluate`` with ``unseal``, on a stand-in sealed suite of one mission (seeds of no
    suite: the real sealed split is not flown here), by ``pd_only``."""
    fake = {"test_standin": {"kind": "hard", "missions": 1, "scenario_seed": 12 * 10**9, "reset_seed": 7, "sealed": True}}
    monkeypatch.setattr(ev, "configured_suites", lambda: fake)
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    (repo / "aims.toml").write_text(AIM.format(suites='["test_standin"]'))
    _git(repo, "add", "aims.toml")
    _git(repo, "commit", "-q", "-m", "aim")
    with pytest.raises(ev.SealedSuiteError):
        ev.evaluate(["pd_only"], "test_standin", None, tmp_path / "eval", workers=1)
    summary = ev.evaluate(["pd_only"], "test_standin", None, tmp_path / "eval", workers=1, unseal=repo / "aims.toml")
    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert summary["pd_only"]["episodes"] == 1 and results["suite"] == "test_standin"
    assert results["unsealed"] == {"aims": "aims.toml", "commit": _git(repo, "rev-parse", "HEAD"), "rows": ["my_row"]}


# --- the power calculation ----------------------------------------------------------------------


@pytest.mark.parametrize("n, psi", [(500, 0.1958), (500, 0.48), (100, 0.1958), (50, 0.46), (2000, 0.05)])
def test_the_closed_form_solves_connors_equation(n, psi):
    d = minimal_detectable_difference(n, psi)
    assert np.sqrt(n) * d == pytest.approx(Z_A * np.sqrt(psi) + Z_B * np.sqrt(psi - d**2), rel=1e-12)
    assert paired_binary_power(n, d, psi) == pytest.approx(0.8, abs=1e-4)  # the far tail adds almost nothing
    assert d == pytest.approx((Z_A + Z_B) * np.sqrt(psi / n), rel=0.05)  # its large-n form
    assert minimal_detectable_difference(4 * n, psi) < d


def _simulate(n: int, delta: float, psi: float, rng: np.random.Generator, reps: int) -> tuple[float, float]:
    """Rejection rates of McNemar's normal test and of the exact binomial test, at 0.05, over
    ``reps`` simulated suites of ``n`` pairs: each pair discordant with probability ``psi``, in the
    candidate's favour with probability ``(psi + delta) / 2``; drawn pair by pair."""
    u = rng.random((reps, n))
    n10 = (u < (psi + delta) / 2).sum(1)
    n01 = ((u >= (psi + delta) / 2) & (u < psi)).sum(1)
    m = n10 + n01
    z = np.abs(n10 - n01) / np.sqrt(np.maximum(m, 1))
    p = np.array([stats.binomtest(int(a), int(b), 0.5).pvalue if b else 1.0 for a, b in zip(n10, m)])
    return float(np.mean(z > Z_A)), float(np.mean(p < 0.05))


@pytest.mark.parametrize("n, rate", [(500, 0.89), (500, 0.6)])
def test_the_smallest_detectable_difference_has_80_percent_power_in_a_seeded_simulation(n, rate):
    """At ``delta*`` from ``bilevel``-like variance (``psi = 2 p (1 - p)``), McNemar's normal test,
    which Connor's formula approximates, rejects in 80 % of simulated suites; the exact test (what
    the report's sign-flip test computes) a little less, as :func:`exact_paired_binary_power`
    says, and 80 % at :func:`exact_minimal_detectable_difference`."""
    rng = np.random.default_rng(20240601)
    psi = 2 * rate * (1 - rate)
    reps = 4000  # standard error of a power near 0.8: 0.0063
    d = minimal_detectable_difference(n, psi)
    normal, exact = _simulate(n, d, psi, rng, reps)
    assert normal == pytest.approx(0.8, abs=0.03)
    assert exact == pytest.approx(exact_paired_binary_power(n, d, psi), abs=0.025) and exact < normal
    d_exact = exact_minimal_detectable_difference(n, psi)
    assert d < d_exact < 1.05 * d
    assert exact_paired_binary_power(n, d_exact, psi) == pytest.approx(0.8, abs=1e-4)
    assert _simulate(n, d_exact, psi, rng, reps)[1] == pytest.approx(0.8, abs=0.025)
    assert _simulate(n, 0.0, psi, rng, reps)[1] <= 0.05 + 0.01  # and the level holds at no difference


def test_the_reports_sign_flip_p_value_is_the_exact_binomial_one():
    """For 0/+-1 differences the sign-flip permutation test of the report estimates the exact
    two-sided binomial p-value of the discordant pairs, which the exact power assumes: with 20,000
    flips to within 0.015 (4 standard errors at most), and with the report's 2,000 to within its
    Monte Carlo error (0.011 at most; 0.05 is 4.5 of it)."""
    rng = np.random.default_rng(7)
    for k in range(6):
        a = (rng.random(500) < 0.62).astype(float)
        b = np.where(rng.random(500) < 0.8, a, (rng.random(500) < 0.6).astype(float))  # correlated with a
        n10, n01 = int(((a == 1) & (b == 0)).sum()), int(((a == 0) & (b == 1)).sum())
        exact = stats.binomtest(n10, n10 + n01, 0.5).pvalue
        many = stats.permutation_test(
            (a - b,), lambda s, axis=-1: np.mean(s, axis=axis), permutation_type="samples", n_resamples=20_000,
            alternative="two-sided", rng=np.random.default_rng(k),
        )  # fmt: skip
        assert many.pvalue == pytest.approx(exact, abs=0.015)
        assert paired_difference(a, b)["p_value"] == pytest.approx(exact, abs=0.05)


def test_the_discordance_is_twice_the_indicators_sample_variance():
    rng = np.random.default_rng(3)
    x = (rng.random(500) < 0.7).astype(float)
    p = x.mean()
    assert discordance_from_variance(x) == pytest.approx(2 * p * (1 - p) * 500 / 499)
    with pytest.raises(ValueError, match="0/1"):
        discordance_from_variance([0.0, 0.5, 1.0])
    assert np.isnan(minimal_detectable_difference(50, 0.05))  # no difference up to psi is detectable there
    with pytest.raises(ValueError, match="discordance"):
        minimal_detectable_difference(500, 0.0)


def test_the_committed_power_table_is_the_formula_on_bilevels_records():
    """``benchmarks/results/suite_power.json`` holds, per suite, ``bilevel``'s headline rate and the
    ``delta*`` the formula gives from its variance; the powered suites flew all their missions."""
    data = json.loads((ROOT / "benchmarks/results/suite_power.json").read_text())
    rows = {r["suite"]: r for r in data["rows"]}
    assert set(POWERED) | {"heldout", "hard"} <= set(rows) and not set(SEALED) & set(rows)
    for r in rows.values():
        psi = 2 * r["variance"]
        assert r["discordance"] == pytest.approx(psi)
        p = r["bilevel_headline"]
        assert r["variance"] == pytest.approx(p * (1 - p) * r["missions"] / (r["missions"] - 1))
        assert r["mde"] == pytest.approx(minimal_detectable_difference(r["missions"], psi), rel=1e-9)
    for suite in POWERED:
        assert rows[suite]["missions"] == ev.configured_suites()[suite]["missions"] >= 500
        assert rows[suite]["definition"] == ev.configured_suites()[suite]
    held = json.loads((ROOT / "reference/learning/heldout/results.json").read_text())["headline_by_episode"]["bilevel"]
    assert rows["heldout"]["bilevel_headline"] == pytest.approx(np.mean(held))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import suite_power

        rendered = suite_power.render(data)
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    assert (ROOT / "benchmarks/results/suite_power.md").read_text() == rendered
