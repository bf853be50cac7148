"""Learned policies: training smoke tests, resume, load_policy round trip, evaluation."""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from uavspoof_env import uav_spoof_v0  # noqa: E402
from uavspoof_env.agents import load_policy  # noqa: E402
from uavspoof_env.agents.envs import make_training_env  # noqa: E402
from uavspoof_env.agents.evaluate import HELDOUT_BASE, evaluate, suite_episode  # noqa: E402
from uavspoof_env.agents.train import latest_checkpoint, train  # noqa: E402
from uavspoof_env.learning.features import DIM, features  # noqa: E402


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_training_smoke(tmp_path, algo, capsys, small_replay_buffer):
    path = train(algo, "end_to_end", 400, 0, tmp_path / algo, n_worlds=2, checkpoint_every=200, progress_bar=False)
    assert path.exists() and (tmp_path / algo / "settings.json").exists()
    assert latest_checkpoint(tmp_path / algo)[1] >= 200
    # too short to finish an episode: it says so, and what budget the reference models used
    said = capsys.readouterr().out
    assert "no episode finished" in said and "reference.toml" in said


def test_training_smoke_ppo_lagrangian(tmp_path):
    """The safe learner's route as its reference row runs it (residual over bilevel), short: its
    settings name the cost budget, and its log carries the multiplier beside the episodic cost."""
    out = tmp_path / "lag"
    path = train("ppo-lagrangian", "residual", 400, 0, out, n_worlds=2, checkpoint_every=10_000, progress_bar=False)
    settings = json.loads((out / "settings.json").read_text())
    assert path.exists() and settings["algo"] == "ppo-lagrangian" and settings["cost_budget"] > 0
    header = next((out / "logs").rglob("progress.csv")).read_text().splitlines()[0].split(",")
    assert "lagrangian/lambda" in header


def test_reward_weights_and_initial_noise_reach_the_learner(tmp_path):
    """``--reward`` and ``--log-std-init`` (a row's ``reward`` and ``log_std_init``): written to the
    settings, set on the policy, and a resume with other ones refused."""
    from uavspoof_env.agents.train import parse_reward

    out = tmp_path / "run"
    weights = parse_reward(["w_zone=10", "arrival_bonus=50"])
    assert weights == {"w_zone": 10.0, "arrival_bonus": 50.0}
    train("ppo", "engaged", 300, 0, out, n_worlds=1, checkpoint_every=100, progress_bar=False, reward=weights, log_std_init=-3.0)
    settings = json.loads((out / "settings.json").read_text())
    assert settings["reward"] == weights and settings["hyperparameters"]["policy_kwargs"]["log_std_init"] == -3.0
    from stable_baselines3 import PPO

    model = PPO.load(out / "model.zip")
    assert np.allclose(model.policy.log_std.detach().numpy(), -3.0, atol=0.05)  # a few updates move it little
    with pytest.raises(ValueError, match="resume: .* reward="):
        train(
            "ppo", "engaged", 600, 0, out, n_worlds=1, resume=True, progress_bar=False, reward={"w_zone": 5.0}, log_std_init=-3.0
        )


@pytest.mark.parametrize(
    "items, message",
    [
        (["w_zone"], "KEY=VALUE with KEY one of"),
        (["w_speed=1"], "got 'w_speed=1'"),
        (["w_zone=ten"], "w_zone must be a number, got 'ten'"),
        (["w_zone=-1"], "LearningReward.w_zone: must be a finite number >= 0, got -1.0"),
    ],
)
def test_a_bad_reward_weight_is_refused_naming_it(items, message):
    from uavspoof_env.agents.train import parse_reward

    with pytest.raises(ValueError, match=message):
        parse_reward(items)


def test_a_bad_initial_noise_or_team_size_is_refused_before_any_folder(tmp_path):
    with pytest.raises(ValueError, match="log_std_init: .* got 5.0 for ppo"):
        train("ppo", "engaged", 300, 0, tmp_path / "x", n_worlds=1, progress_bar=False, log_std_init=5.0)
    with pytest.raises(ValueError, match="num_agents: .* got 7"):
        train("ppo", "engaged", 300, 0, tmp_path / "x", n_worlds=1, progress_bar=False, num_agents=7)
    assert not (tmp_path / "x").exists()


def test_training_missions_of_another_team_size_give_a_model_for_any_team(tmp_path):
    """``num_agents`` sets the training missions' team; the model's inputs do not depend on it, so
    a model trained on teams of 5 flies a team of 3."""
    out = tmp_path / "five"
    train("ppo", "end_to_end", 400, 0, out, n_worlds=1, progress_bar=False, num_agents=5)
    assert json.loads((out / "settings.json").read_text())["num_agents"] == 5
    env = uav_spoof_v0.parallel_env(scenario="paper", max_steps=20)
    policy = load_policy(out, env)
    obs, _ = env.reset(seed=0)
    actions = policy.act(obs)
    assert set(actions) == set(env.agents) and all(env.action_space(a).contains(actions[a]) for a in env.agents)


def test_resume_continues_from_the_checkpoint(tmp_path):
    out = tmp_path / "run"
    train("ppo", "end_to_end", 600, 0, out, n_worlds=1, checkpoint_every=300, progress_bar=False)
    _, steps = latest_checkpoint(out)
    train("ppo", "end_to_end", 1500, 0, out, n_worlds=1, checkpoint_every=300, resume=True, progress_bar=False)
    _, steps2 = latest_checkpoint(out)
    assert steps2 > steps
    assert (out / "logs" / f"run_{steps}").exists()  # the resumed segment logged separately
    with pytest.raises(ValueError, match="resume"):
        train("sac", "end_to_end", 10, 0, out, n_worlds=1, resume=True, progress_bar=False)


def test_load_policy_round_trip(tmp_path):
    train("ppo", "end_to_end", 300, 0, tmp_path / "m", n_worlds=1, checkpoint_every=10_000, progress_bar=False)
    env = uav_spoof_v0.parallel_env()
    pol = load_policy(tmp_path / "m", env)
    obs, _ = env.reset(seed=0)
    pol.reset(0)
    a1 = pol.act(obs)
    a2 = load_policy(tmp_path / "m" / "model.zip", env).act(obs)
    assert all(np.array_equal(a1[k], a2[k]) for k in a1)
    assert all(env.action_space(k).contains(a1[k]) for k in a1)
    # the same network flies a 5-UAV mission (team-size independent features)
    env5 = uav_spoof_v0.parallel_env(scenario="random", num_agents=5, scenario_seed=1)
    obs5, _ = env5.reset(seed=0)
    assert len(load_policy(tmp_path / "m", env5).act(obs5)) == 5
    with pytest.raises(ValueError, match="policy"):
        load_policy(tmp_path / "nothing")


def test_residual_env_appends_the_baseline_action():
    env = make_training_env("residual", 1, 0)
    obs = env.reset()
    assert obs.shape == (3, DIM + 3)
    obs, rew, dones, infos = env.step(np.zeros((3, 2)))  # zero correction = the baseline's action
    assert np.all(np.isfinite(obs)) and np.all(np.abs(obs[:, DIM:]) <= 1.0)
    assert infos[0]["control_periods"] == 5


@pytest.mark.parametrize("setup", ["end_to_end", "residual", "shielded", "engaged"])
def test_a_loaded_policy_holds_its_decision_interval_and_flies_as_in_training(tmp_path, setup):
    """On the paper interface a learned policy decides every decision_interval control periods and
    maps its action as the learning interface does: the flight equals the learning interface's
    with the same network, bit for bit."""
    from uavspoof_env.learning.batch import LearningBatch

    train("ppo", setup, 300, 0, tmp_path / setup, n_worlds=1, checkpoint_every=10_000, progress_bar=False)
    from uavspoof_env.agents.residual import SHIELD, BaselinePool
    from uavspoof_env.learning.batch import learning_config

    env = uav_spoof_v0.parallel_env(scenario=learning_config("paper", {"r_effect": 50.0}))
    pol = load_policy(tmp_path / setup, env)
    assert pol.decision_interval == 5
    based = setup in ("residual", "shielded", "engaged")
    batch = LearningBatch(
        1, env.config, decision_interval=5, base=BaselinePool if based else None, shield=SHIELD.get(setup, False)
    )
    feats = batch.reset(seed=4)
    obs, _ = env.reset(seed=4)
    pol.reset(4)
    for _ in range(6):  # decisions
        a = pol.forward(feats)  # the model on these rows, as the policy runs it (MIN_ROWS)
        feats = batch.step(a)["features"]
        for _ in range(5):
            obs, *_ = env.step(pol.act(obs))
        assert np.array_equal(env.world.x, batch.world.x)


def test_the_shield_leaves_the_baseline_alone_where_its_safety_level_is_engaged():
    """A shielded residual pushing as hard as it may flies bilevel's own action at every step where
    bilevel's guard is up (alarm, escape, a known zone near), and its correction everywhere else;
    over the paper mission the guard comes up at the detection and goes down again."""
    from uavspoof_env.baselines.bilevel import BiLevel
    from uavspoof_env.learning.batch import RESIDUAL_SCALE, residual_action

    env = uav_spoof_v0.parallel_env(scenario="paper", r_effect=50.0, max_steps=1400)
    base = BiLevel(env)
    obs, _ = env.reset(seed=0)
    base.reset(0)
    push = np.ones((3, 2))
    guarded, clear = 0, 0
    first_alarm = None
    for k in range(1400):
        raw = np.stack([obs[a] for a in env.possible_agents])
        b = base.act_array(raw)
        a = residual_action(b, push, base.guard)
        alarm = base.field(raw, "alarm")[:, 0] > 0.5
        assert np.all(base.guard[alarm])  # an alarm always raises the guard
        if alarm.any() and first_alarm is None:
            first_alarm = k
        assert np.array_equal(a[base.guard], b[base.guard])
        free = ~base.guard
        assert np.allclose(a[free, :2], np.clip(b[free, :2] + RESIDUAL_SCALE, -1, 1))
        guarded, clear = guarded + base.guard.sum(), clear + free.sum()
        obs, *_ = env.step(dict(zip(env.possible_agents, a.astype(np.float32))))
        if not env.agents:
            break
    assert first_alarm is not None and guarded > 0 and clear > guarded


@pytest.mark.parametrize("shield", ["clear", "engaged"])
def test_a_shielded_batch_corrects_only_where_its_mode_says(shield):
    """Over a paper flight with a maximal correction, LearningBatch applies bilevel's own action
    wherever the shield holds the correction off (safety level engaged for "clear", clear for
    "engaged") and the corrected one elsewhere; both kinds of step occur."""
    from uavspoof_env.agents.residual import BaselinePool
    from uavspoof_env.baselines.bilevel import BiLevel
    from uavspoof_env.learning.batch import LearningBatch, residual_action

    batch = LearningBatch(1, "paper", decision_interval=1, base=BaselinePool, shield=shield, r_effect=50.0, max_steps=1300)
    batch.reset(seed=0)
    push = np.ones((1, 3, 2))
    alone_steps = corrected_steps = 0
    for _ in range(1300):
        engaged = batch.base.guard().reshape(1, 3)
        base = batch._base_action.copy()
        alone = engaged if shield == "clear" else ~engaged
        assert np.array_equal(batch._guard(), alone)
        expected = residual_action(base, push, alone)
        assert np.array_equal(batch._paper_actions(push, batch._raw, True), expected)
        alone_steps, corrected_steps = alone_steps + alone.sum(), corrected_steps + (~alone).sum()
        res = batch.step(push.reshape(3, 2))
        if np.any(res["terminated"]) or np.any(res["truncated"]):
            break
    assert alone_steps > 0 and corrected_steps > 0
    assert isinstance(batch.base.policies[0], BiLevel)


def test_features_fixed_size_and_finite():
    for n in (3, 5):
        env = uav_spoof_v0.parallel_env(scenario="random", num_agents=n, scenario_seed=2)
        obs, _ = env.reset(seed=0)
        f = features(np.stack(list(obs.values())), n)
        assert f.shape == (n, DIM) and np.all(np.isfinite(f))


def test_heldout_suite_never_uses_training_seeds():
    from uavspoof_env.agents.envs import TRAIN_SEEDS

    for i in range(40):
        ep = suite_episode("heldout", i)
        if ep["scenario"] == "random":
            assert ep["overrides"]["scenario_seed"] >= HELDOUT_BASE > TRAIN_SEEDS[1]


def test_evaluation_of_scripted_policies_is_deterministic(tmp_path):
    a = evaluate(["pd_detect"], "heldout", 2, tmp_path / "a", workers=1)
    b = evaluate(["pd_detect"], "heldout", 2, tmp_path / "b", workers=1)
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert (tmp_path / "a" / "results.md").exists()


_BASE_INSTALL = """
import sys

class NoTrainExtra:  # as on the base install: the train extra's packages cannot be imported
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "stable_baselines3", "supersuit"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)

sys.meta_path.insert(0, NoTrainExtra())
from uavspoof_env.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_scripted_policies_evaluate_without_the_train_extra(tmp_path):
    import subprocess
    import sys

    run = lambda *a: subprocess.run([sys.executable, "-c", _BASE_INSTALL, *a], capture_output=True, text=True)  # noqa: E731
    ok = run("evaluate", "--policy", "pd_only", "--episodes", "1", "--workers", "1", "--out", str(tmp_path / "e"))
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "e" / "results.md").exists()
    learned = run(
        "evaluate",
        "--policy",
        "reference/learning/ppo/seed_0",
        "--episodes",
        "1",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "l"),
    )
    assert learned.returncode == 2 and 'pip install -e ".[train]"' in learned.stderr
    train = run("train", "--out", str(tmp_path / "t"))
    assert train.returncode == 2 and 'pip install -e ".[train]"' in train.stderr
