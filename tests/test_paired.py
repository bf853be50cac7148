"""The paired training env: rewards are the learner's gain over the baseline alone on the same
mission and noise; zero where the correction changes nothing, and resumed runs are exact."""

import shutil

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from uavspoof_env.agents.paired import PairedVecEnv  # noqa: E402
from uavspoof_env.agents.residual import BaselinePool  # noqa: E402
from uavspoof_env.learning import LearningReward  # noqa: E402
from uavspoof_env.learning.batch import LearningBatch  # noqa: E402

REWARD = LearningReward(w_zone=50.0, arrival_bonus=100.0)


def _fly(env, actions, decisions):
    """Step ``env`` ``decisions`` times with ``actions(k)``; per step: rewards, dones, infos."""
    steps = []
    env.reset()
    for k in range(decisions):
        env.step_async(actions(k))
        _, r, d, infos = env.step_wait()
        steps.append((r.copy(), d.copy(), infos))
    return steps


def _baseline_return(mission, noise, n_agents, seed):
    """The baseline alone on ``mission`` in a world of its own seeded with ``noise``: its learning
    return per UAV (the independent form of what the paired env takes off). ``seed``: the env's,
    whose batch config sets the world's ``z_top``."""
    batch = LearningBatch(
        1, "random", lambda rng: mission, None, 5, REWARD, BaselinePool,
        shield="engaged", scenario_seed=seed, num_agents=n_agents, autoreset=False,
    )  # fmt: skip
    batch.world.seed([noise])
    batch.reset()
    total = np.zeros(n_agents)
    while True:
        out = batch.step(np.zeros((batch.num_envs, 2)))
        total += out["reward"][0]
        if out["terminated"][0] or out["truncated"][0]:
            return total


def test_without_a_correction_every_paired_reward_is_zero():
    """The engaged set-up with no correction is the baseline, bit for bit, so every decision's
    paired reward is exactly zero, across episodes that end and restart."""
    env = PairedVecEnv("engaged", n_worlds=2, seed=5, num_agents=3, reward=REWARD)
    steps = _fly(env, lambda k: np.zeros((env.num_envs, 2), np.float32), 700)
    dones = np.array([d for _, d, _ in steps])
    assert dones.any(axis=0).all(), "every world ended an episode"
    assert all(np.all(r == 0.0) for r, _, _ in steps)
    taken = sum(i["baseline_reward"] for _, _, infos in steps for i in infos)
    assert taken > 0  # what was taken off is the baseline's (positive) reward, not nothing
    ended = [infos[j] for _, d, infos in steps for j in np.flatnonzero(d)]
    assert all("terminal_observation" in i and "TimeLimit.truncated" in i for i in ended)


def test_an_episode_s_taken_off_rewards_are_the_baseline_s_return_on_that_mission():
    """With a correction, the rewards taken off over an episode sum to the baseline's return on
    the same mission and noise, flown apart in a world of its own."""
    rng = np.random.default_rng(11)
    env = PairedVecEnv("engaged", n_worlds=1, seed=7, num_agents=3, reward=REWARD)
    env.reset()
    mission, noise = env.missions[0], env.noise_seeds[0]
    taken = np.zeros(3)
    while True:
        env.step_async(rng.uniform(-1.0, 1.0, (env.num_envs, 2)).astype(np.float32))
        _, _, done, infos = env.step_wait()
        taken += [i["baseline_reward"] for i in infos]
        if done.any():
            break
    np.testing.assert_allclose(taken, _baseline_return(mission, noise, 3, seed=7), rtol=1e-12, atol=1e-9)


def test_the_same_seed_draws_the_same_missions_and_noise():
    a, b = (PairedVecEnv("engaged", n_worlds=2, seed=3, num_agents=3) for _ in range(2))
    a.reset(), b.reset()
    assert a.missions == b.missions and a.noise_seeds == b.noise_seeds
    c = PairedVecEnv("engaged", n_worlds=2, seed=4, num_agents=3)
    c.reset()
    assert c.missions != a.missions


def test_ramp_probability_sets_the_training_missions_ramps():
    env = PairedVecEnv("engaged", n_worlds=4, seed=3, num_agents=3, ramp_probability=1.0)
    env.reset()
    assert all(m.bias_ramp_time > 0 for m in env.missions)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(setup="end_to_end"), "set-up over the baseline"),
        (dict(setup="engaged", ramp_probability=1.5), "ramp_probability"),
    ],
)
def test_bad_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PairedVecEnv(**kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(algo="sac", setup="engaged", paired=True), "paired"),
        (dict(algo="ppo", setup="end_to_end", paired=True), "paired"),
        (dict(algo="ppo", setup="engaged", ramp_probability=0.5), "only the paired env"),
        (dict(algo="ppo", setup="engaged", paired=True, ramp_probability=-0.1), "ramp_probability"),
        (dict(algo="ppo", setup="engaged", corrected_only=True), "needs the paired env"),
    ],
)
def test_train_refuses_a_paired_run_it_cannot_fly(tmp_path, kwargs, message):
    from uavspoof_env.agents.train import train

    with pytest.raises(ValueError, match=message):
        train(timesteps=100, seed=0, out=tmp_path / "run", progress_bar=False, **kwargs)
    assert not (tmp_path / "run").exists()


def test_a_paired_run_resumed_after_a_kill_equals_the_uninterrupted_run(tmp_path, monkeypatch):
    """The paired layer's state (its mission draws, the twin's rewards, where each episode is)
    travels with the checkpoint: the resumed run's weights are the uninterrupted run's."""
    from stable_baselines3 import PPO

    from uavspoof_env.agents.train import train

    steps, every = 1536, 768
    options = dict(n_worlds=1, num_agents=3, checkpoint_every=every, progress_bar=False, paired=True)
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    train("ppo", "engaged", steps, 0, straight, **options)
    step_wait, calls = PairedVecEnv.step_wait, [0]

    def kill(self):
        calls[0] += 1
        if calls[0] == 256 + 100:  # in the second rollout, after the checkpoint at 768
            raise KeyboardInterrupt
        return step_wait(self)

    monkeypatch.setattr(PairedVecEnv, "step_wait", kill)
    with pytest.raises(KeyboardInterrupt):
        train("ppo", "engaged", steps, 0, killed, **options)
    monkeypatch.undo()
    train("ppo", "engaged", steps, 0, killed, resume=True, **options)
    want, got = (PPO.load(run / "model.zip", device="cpu").policy.state_dict() for run in (straight, killed))
    assert all(np.array_equal(want[k].numpy(), got[k].numpy()) for k in want)
    shutil.rmtree(tmp_path)


def test_corrected_only_keeps_the_policy_gradient_where_the_correction_acted():
    """After a rollout, the decisions where the correction did not act have advantage 0, the
    others are normalised among themselves; with the engaged set-up those are few. A decision
    counts as corrected where the correction acted in any of its control periods: at a mission's
    first, only where an alarm came up inside it (no zone is known at the start)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from uavspoof_env.agents.paired import corrected_only_callback

    env = PairedVecEnv("engaged", n_worlds=2, seed=2, num_agents=3, reward=REWARD)
    masking, seen = corrected_only_callback(), []

    class Probe(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            seen.append((masking.mask.copy(), self.model.rollout_buffer.advantages.copy()))

    model = PPO("MlpPolicy", env, n_steps=512, batch_size=512, n_epochs=1, normalize_advantage=False, seed=0)
    model.learn(2 * 512 * env.num_envs, callback=[masking, Probe()])
    mask = np.concatenate([m for m, _ in seen])
    adv = np.concatenate([a for _, a in seen])
    assert 0 < mask.mean() < 0.5
    assert np.all(adv[~mask] == 0.0)
    for m, a in seen:
        if m.sum() > 1:
            assert abs(a[m].mean()) < 1e-6 and abs(a[m].std() - 1.0) < 1e-3
    batch, acted = env.batch, []
    paper_actions = batch._paper_actions

    def spy(a, raw, first):  # where the correction was added, period by period
        out = paper_actions(a, raw, first)
        acted.append(~batch._alone.reshape(-1))
        return out

    batch._paper_actions = spy
    first = [info["corrected"] for info in _fly(env, lambda k: np.zeros((env.num_envs, 2), np.float32), 1)[0][2]]
    assert len(acted) == env.batch.decision_interval and not acted[0].any()
    assert first == np.any(acted, axis=0).tolist()
