"""Ray: multi-agent PPO on RLlib. Runs where the ``ray`` extra is installed (CI's second virtual
environment: Ray pins gymnasium 1.2.2); skipped elsewhere."""

import json

import numpy as np
import pytest

ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_training_missions_env_passes_the_parallel_api_test():
    from pettingzoo.test import parallel_api_test

    from uavspoof_env.agents.rllib import TrainingMissions

    env = TrainingMissions(max_steps=50)
    parallel_api_test(env, num_cycles=60)
    a, _ = env.reset(seed=3)
    b, _ = TrainingMissions(max_steps=50).reset(seed=3)
    assert all(np.array_equal(a[k], b[k]) for k in a)  # seeded missions and episodes


def test_missions_change_at_reset():
    from uavspoof_env.agents.rllib import TrainingMissions

    env = TrainingMissions()
    env.reset(seed=0)
    first = env.unwrapped.config.name
    env.reset()
    assert env.unwrapped.config.name != first


def test_two_iterations_checkpoint_and_resume(local_ray, tmp_path):
    from uavspoof_env import uav_spoof_v0
    from uavspoof_env.agents import rllib
    from uavspoof_env.agents.policy import load_policy

    out = rllib.train(2400, seed=0, out=tmp_path / "run", env_runners=1, batch=400, minibatch=200, epochs=1)
    rows = (out / "logs" / "progress.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[-1].startswith("2,800,2400,")
    assert [i for i, _ in rllib.checkpoints(out)] == [1, 2]
    settings = json.loads((out / "settings.json").read_text())
    assert settings["algo"] == "rllib-ppo"

    # the saved module flies the env through the project's policy interface, deterministically
    env = uav_spoof_v0.parallel_env(scenario="random", scenario_seed=5)
    pol = load_policy(out / "model", env)
    obs, _ = env.reset(seed=0)
    a1, a2 = pol.act(obs), pol.act(obs)
    assert set(a1) == set(env.agents)
    assert all(np.isfinite(v).all() and np.abs(v).max() <= 1 and np.array_equal(v, a2[k]) for k, v in a1.items())

    # resume: one more iteration from the newest checkpoint; the log gains one row, none repeats
    rllib.train(3600, seed=0, out=out, resume=True, env_runners=1, batch=400, minibatch=200, epochs=1)
    rows = (out / "logs" / "progress.csv").read_text().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == [1, 2, 3]
    assert [i for i, _ in rllib.checkpoints(out)] == [2, 3]


def test_resume_skips_an_unreadable_checkpoint(local_ray, tmp_path, capsys):
    from uavspoof_env.agents import rllib

    out = rllib.train(2400, seed=1, out=tmp_path / "run", env_runners=1, batch=400, minibatch=200, epochs=1)
    newest = rllib.checkpoints(out)[-1][1]
    for f in (newest / "learner_group").rglob("*.pkl"):
        f.write_bytes(b"torn")
    algo, iteration = rllib._restore(out)
    assert iteration == 1 and algo is not None  # the older one
    assert "does not load" in capsys.readouterr().out
    algo.stop()


def _same(a: dict, b: dict) -> bool:
    """Episode records equal but for wall-clock fields."""
    drop = ("wall_s", "esc_solve_ms", "esc_solve_ms_median", "esc_solve_ms_p95", "esc_solve_ms_max")
    clean = lambda r: json.loads(json.dumps(r, default=str), object_hook=lambda d: {k: v for k, v in d.items() if k not in drop})  # noqa: E731
    return clean(a) == clean(b)


def test_evaluate_on_ray_gives_the_process_pool_records(local_ray, tmp_path):
    from uavspoof_env.agents.evaluate import evaluate
    from uavspoof_env.harness import store

    for backend in ("process", "ray"):
        evaluate(["pd_detect", "bilevel"], "heldout", 2, tmp_path / backend, workers=2, backend=backend)
    proc = store.load(tmp_path / "process" / "episodes.jsonl")
    on_ray = store.load(tmp_path / "ray" / "episodes.jsonl")
    assert proc.keys() == on_ray.keys() and len(proc) == 4
    assert all(_same(proc[k], on_ray[k]) for k in proc)


def test_reproduce_on_ray_resumes_and_matches(local_ray, tmp_path):
    from uavspoof_env.harness import reproduce, store

    tasks = [t for t in reproduce._tasks(2) if t["overrides"]["r_effect"] == 30.0 and t["policy"] != "bilevel"]
    recs_proc, _ = reproduce.fly(tasks, [], tmp_path / "p.jsonl", 2, "process")
    half = tasks[: len(tasks) // 2]
    reproduce.fly(half, [], tmp_path / "r.jsonl", 2, "ray")  # an interrupted sweep...
    recs_ray, _ = reproduce.fly(tasks, [], tmp_path / "r.jsonl", 2, "ray")  # ...resumed: only the rest run
    assert len(store.load(tmp_path / "r.jsonl")) == len(tasks)
    assert all(_same(a, b) for a, b in zip(recs_proc, recs_ray))


def test_a_killed_worker_loses_only_its_task(local_ray, tmp_path):
    from uavspoof_env.harness.backends import ray_executor

    def _dies_once(tag: str, folder: str) -> str:  # local: Ray ships it by value
        """Kills its worker process the first time it runs for tag 1 (a marker file remembers)."""
        import os
        from pathlib import Path

        marker = Path(folder) / f"died_{tag}"
        if tag == "1" and not marker.exists():
            marker.write_text("x")
            os._exit(1)
        return tag

    with ray_executor(2) as pool:
        futs = [pool.submit(_dies_once, str(i), str(tmp_path)) for i in range(3)]
        assert [f.result(timeout=120) for f in futs] == ["0", "1", "2"]
    assert (tmp_path / "died_1").exists()  # it did die once, and was retried
