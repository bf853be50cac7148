"""The Lagrange multiplier of PPO-Lagrangian, its reward shaping and its SB3 plumbing."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from uavspoof_env.agents.lagrangian import LagrangeMultiplier, LagrangianCallback, LagrangianVecEnv  # noqa: E402


def test_dual_ascent_by_hand():
    m = LagrangeMultiplier(budget=10.0, ki=0.1)
    # lambda <- max(0, lambda + ki (J_c - d))
    assert [m.update(c) for c in (20, 20, 5, 0, 0)] == pytest.approx([1.0, 2.0, 1.5, 0.5, 0.0])
    assert m.update(0) == 0.0 and m.integral == 0.0  # anti-windup: never below zero


def test_pid_terms_by_hand():
    m = LagrangeMultiplier(budget=10.0, ki=0.1, kp=0.05, kd=0.2)
    assert m.update(20) == pytest.approx(0.05 * 10 + 1.0)  # P + I, no derivative on the first
    assert m.update(30) == pytest.approx(0.05 * 20 + 3.0 + 0.2 * 10)  # rising cost: D acts
    assert m.update(5) == pytest.approx(0.05 * -5 + 2.5)  # falling cost: D is zero
    assert [c for c, _ in m.history] == [20, 30, 5]


def test_cap_and_bad_settings():
    m = LagrangeMultiplier(budget=0.0, ki=10.0, max_value=3.0)
    assert m.update(1.0) == 3.0
    with pytest.raises(ValueError, match="budget"):
        LagrangeMultiplier(budget=-1.0)
    with pytest.raises(ValueError, match="ki"):
        LagrangeMultiplier(budget=1.0, ki=float("nan"))
    with pytest.raises(ValueError, match="episode_cost"):
        m.update(float("inf"))


def test_lambda_stays_bounded_when_the_cost_always_exceeds_the_budget():
    """A budget below every cost: lambda rises to max_value and stays there, and the integral does
    not wind up past it, so lambda falls at the first rollout under budget."""
    m = LagrangeMultiplier(budget=1.0, ki=0.5, kp=0.2, kd=0.1, max_value=5.0)
    values = [m.update(c) for c in np.linspace(2.0, 50.0, 200)]
    assert all(0.0 <= v <= 5.0 for v in values) and values[-1] == 5.0
    assert 0.0 <= m.integral <= 5.0
    assert m.update(0.0) < 5.0
    with pytest.raises(ValueError, match="value"):
        LagrangeMultiplier(budget=1.0, value=6.0, max_value=5.0)


def test_train_checks_lambda_max_before_writing(tmp_path):
    from uavspoof_env.agents.train import LAMBDA_MAX, train

    assert LagrangeMultiplier(budget=1.0).max_value == LAMBDA_MAX
    for bad in (0.0, -1.0, float("inf"), float("nan"), True):
        with pytest.raises(ValueError, match=f"lambda_max: .*got {bad!r}"):
            train("ppo-lagrangian", "residual", 10, 0, tmp_path / "run", lambda_max=bad, progress_bar=False)
    assert not (tmp_path / "run").exists()


def test_shaping():
    m = LagrangeMultiplier(budget=1.0, value=1.0)
    assert m.shape(np.array([2.0, 2.0]), np.array([0.0, 1.0])) == pytest.approx([1.0, 0.5])


def test_wrapper_counts_episode_costs_and_the_callback_updates_lambda():
    from stable_baselines3 import PPO

    from uavspoof_env.views.sb3_vector import UAVSpoofVecEnv

    venv = UAVSpoofVecEnv(n_worlds=2, scenario="paper", max_steps=20, seed=3)
    m = LagrangeMultiplier(budget=0.0, ki=0.5)
    env = LagrangianVecEnv(venv, m)
    env.reset()
    total = np.zeros(env.num_envs)
    for _ in range(20):
        _, r, dones, infos = env.step(np.zeros((env.num_envs, 3), np.float32))
        total += [i["cost"] for i in infos]
        assert np.allclose(r, [i["reward_unshaped"] for i in infos])  # lambda = 0: unchanged
    assert dones.all()  # truncated at 20 steps
    assert sorted(env.pop_episode_costs()) == sorted(total.tolist())
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0)
    model.learn(2 * 32 * env.num_envs, callback=LagrangianCallback(env))  # two rollouts, each ending episodes
    assert len(m.history) == 2 and m.value == pytest.approx(max(0.0, 0.5 * sum(c for c, _ in m.history)))
    venv.close()
