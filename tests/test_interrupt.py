"""Interrupted runs and solver faults: nothing lost, nothing left running."""

import importlib.util
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def _children(pid: int) -> list[int]:
    """Live pool workers of ``pid`` (Linux /proc; multiprocessing's resource tracker left out)."""
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z" and b"resource_tracker" not in cmdline:
            kids.append(int(stat.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited
    except OSError:
        return False


def _wait(predicate, timeout: float = 120.0) -> bool:
    """Poll ``predicate`` until true or ``timeout`` (a bound on a hang, not a timing assertion)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return False


def _start_cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "uavspoof_env.cli", *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")


@needs_proc
def test_sigkill_of_reproduce_takes_its_workers_with_it(tmp_path):
    cli = _start_cli("reproduce", "--quick", "--workers", "2", "--out", str(tmp_path))
    try:
        assert _wait(lambda: len(_children(cli.pid)) >= 2), "the pool never started"
        workers = _children(cli.pid)
        cli.kill()
        cli.wait()
        assert _wait(lambda: not any(map(_alive, workers))), "workers outlived their parent"
    finally:
        cli.kill()


@needs_proc
def test_sigterm_stops_evaluate_cleanly_and_says_how_to_resume(tmp_path):
    cli = _start_cli("evaluate", "--policy", "pd_only", "--episodes", "200", "--workers", "2", "--out", str(tmp_path))
    try:
        assert _wait(lambda: len(_children(cli.pid)) >= 2), "the pool never started"
        workers = _children(cli.pid)
        cli.send_signal(signal.SIGTERM)
        _, err = cli.communicate(timeout=120)
    finally:
        cli.kill()
    assert cli.returncode == 130, err
    assert "interrupted" in err and "run the same command again" in err and str(tmp_path) in err
    assert "Traceback" not in err
    assert _wait(lambda: not any(map(_alive, workers)))
    from uavspoof_env.harness import store

    store.load(tmp_path / "episodes.jsonl")  # whatever was written is whole


# --- a fault in the escape controller's solver: counted, and the fallback flies ---------------------------


class _FaultySolvers:
    """An ESC program whose solver calls all raise ``fault``."""

    def __init__(self, program, fault: Exception):
        self._program, self._fault = program, fault
        self.cold = self.warm = self.finish_cold = self.finish_warm = self._raise

    def _raise(self, **kw):
        raise self._fault

    def __getattr__(self, name):
        return getattr(self._program, name)


@pytest.mark.parametrize("fault", [ValueError("bad value"), ZeroDivisionError("division by zero"), KeyError("x")])
def test_any_solver_fault_is_a_counted_failure_and_the_fallback_flies(monkeypatch, fault):
    import uavspoof_env.baselines.esc as esc
    from uavspoof_env import baselines, uav_spoof_v0

    real = esc._program
    monkeypatch.setattr(esc, "_program", lambda *a: _FaultySolvers(real(*a), fault))
    env = uav_spoof_v0.parallel_env(r_effect=30.0)
    policy = baselines.make_policy("bilevel", env)
    obs, _ = env.reset(seed=0)
    policy.reset(0)
    while env.agents and policy.solves < 5:  # up to the attack, then five escape steps
        actions = policy.act(obs)
        assert all(np.all(np.isfinite(a)) and env.action_space(k).contains(a) for k, a in actions.items())
        obs, *_ = env.step(actions)
    assert policy.solves == 5 and policy.stats()["esc_failures"] == 5


# --- train --resume after a kill equals the uninterrupted run -------------------------------------------

needs_sb3 = pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None, reason="needs the train extra")

# one world of 3 UAVs: PPO rollouts of 256 x 3 = 768 agent-steps, 4 of them; a checkpoint after each
STEPS, EVERY = 3072, 768


def _kill_after(monkeypatch, env_steps: int) -> None:
    """Raise KeyboardInterrupt (what SIGTERM and Ctrl-C become) at the ``env_steps``-th step."""
    from uavspoof_env.learning.sb3_vector import LearningVecEnv

    step_wait, calls = LearningVecEnv.step_wait, [0]

    def killed(self):
        calls[0] += 1
        if calls[0] == env_steps:
            raise KeyboardInterrupt
        return step_wait(self)

    monkeypatch.setattr(LearningVecEnv, "step_wait", killed)


def _params(path: Path) -> dict:
    from stable_baselines3 import PPO, SAC

    cls = PPO if "ppo" in path.parent.name else SAC
    return {k: v.numpy() for k, v in cls.load(path, device="cpu").policy.state_dict().items()}


def _logged_steps(out: Path) -> list[float]:
    import csv

    steps = []
    for f in (out / "logs").glob("run_*/progress.csv"):
        with f.open() as fh:
            steps += [float(r["time/total_timesteps"]) for r in csv.DictReader(fh)]
    return sorted(steps)


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    from uavspoof_env.agents.train import train

    out = tmp_path_factory.mktemp("straight") / "ppo"
    train("ppo", "end_to_end", STEPS, 0, out, n_worlds=1, checkpoint_every=EVERY, progress_bar=False)
    return out


@needs_sb3
def test_resume_after_a_kill_equals_the_uninterrupted_run(tmp_path, monkeypatch, capsys, straight):
    from uavspoof_env.agents.train import checkpoints, train

    killed = tmp_path / "ppo"
    _kill_after(monkeypatch, 3 * 256 + 100)  # in the 4th rollout, after the checkpoint at 2304
    with pytest.raises(KeyboardInterrupt):
        train("ppo", "end_to_end", STEPS, 0, killed, n_worlds=1, checkpoint_every=EVERY, progress_bar=False)
    monkeypatch.undo()
    assert [s for s, _ in checkpoints(killed)] == [2304, 1536, 768]
    # a copy whose newest checkpoint is torn (a kill while an older version wrote it in place)
    torn = tmp_path / "ppo_torn"
    shutil.copytree(killed, torn)
    newest = torn / "checkpoints" / "model_2304_steps.zip"
    newest.write_bytes(newest.read_bytes()[:1000])
    capsys.readouterr()

    train("ppo", "end_to_end", STEPS, 0, killed, n_worlds=1, checkpoint_every=EVERY, resume=True, progress_bar=False)
    assert "resuming from model_2304_steps.zip" in capsys.readouterr().out
    train("ppo", "end_to_end", STEPS, 0, torn, n_worlds=1, checkpoint_every=EVERY, resume=True, progress_bar=False)
    said = capsys.readouterr().out
    assert "model_2304_steps.zip is unreadable" in said and "resuming from model_1536_steps.zip" in said

    want = _params(straight / "model.zip")
    for run in (killed, torn):
        got = _params(run / "model.zip")
        assert want.keys() == got.keys()
        assert all(np.array_equal(want[k], got[k]) for k in want), run.name
        # each step logged once, as in the uninterrupted run (the torn run's first segment had
        # logged 2304 before the kill; it resumed from 1536)
        assert _logged_steps(run) == _logged_steps(straight) == [768.0, 1536.0, 2304.0, 3072.0]


@needs_sb3
def test_checkpoints_are_written_atomically(tmp_path, monkeypatch):
    """A kill while a checkpoint is written leaves the previous checkpoints and no partial file
    under a checkpoint's name."""
    import uavspoof_env.agents.train as T
    from uavspoof_env.agents.train import checkpoints, train

    real = T._atomic_write

    def dies_writing_model(path, write):
        if path.name == "model_1536_steps.zip":
            with open(path.with_name(path.name + ".tmp"), "wb") as fh:
                fh.write(b"PK\x03\x04 half")
            raise KeyboardInterrupt
        real(path, write)

    monkeypatch.setattr(T, "_atomic_write", dies_writing_model)
    with pytest.raises(KeyboardInterrupt):
        train("ppo", "end_to_end", STEPS, 0, tmp_path / "ppo", n_worlds=1, checkpoint_every=EVERY, progress_bar=False)
    assert [s for s, _ in checkpoints(tmp_path / "ppo")] == [768]


@needs_sb3
def test_sac_resume_continues_the_same_replay_buffer(tmp_path, monkeypatch, small_replay_buffer):
    """SAC: random exploration (the action space's generator) and the replay buffer carry on."""
    import io
    import pickle

    from stable_baselines3 import SAC

    from uavspoof_env.agents.train import train

    def buffer(run):
        state = pickle.loads((run / "checkpoints" / "state_600_steps.pkl").read_bytes())
        model = SAC.load(run / "model.zip", device="cpu")
        model.load_replay_buffer(io.BytesIO(state["replay_buffer"]))
        return model.replay_buffer

    kw = dict(n_worlds=1, checkpoint_every=150, progress_bar=False)
    train("sac", "end_to_end", 600, 0, tmp_path / "sac", **kw)
    with monkeypatch.context() as m, pytest.raises(KeyboardInterrupt):
        _kill_after(m, 130)
        train("sac", "end_to_end", 600, 0, tmp_path / "sac_killed", **kw)
    train("sac", "end_to_end", 600, 0, tmp_path / "sac_killed", resume=True, **kw)
    a, b = buffer(tmp_path / "sac"), buffer(tmp_path / "sac_killed")
    assert a.pos == b.pos and np.array_equal(a.observations, b.observations) and np.array_equal(a.actions, b.actions)


@needs_sb3
def test_training_bar_ends_at_its_total(tmp_path, capsys):
    from uavspoof_env.agents.train import train

    train("ppo", "end_to_end", 1000, 0, tmp_path / "bar", n_worlds=1, checkpoint_every=10_000)
    err = capsys.readouterr()
    assert "1,536 agent-steps: 1,000 rounded up" in err.out
    last = err.err.replace("\r", "\n").strip().splitlines()[-1]
    assert "1536/1536" in last, last


@needs_sb3
def test_interrupted_train_says_how_to_resume(tmp_path, monkeypatch, capsys):
    from uavspoof_env.cli import main

    _kill_after(monkeypatch, 10)
    out = str(tmp_path / "run")
    assert main(["train", "--timesteps", "100", "--n-worlds", "1", "--out", out]) == 130
    err = capsys.readouterr().err
    assert f"interrupted; the checkpoints in {out}/checkpoints are kept" in err
    assert f"go on with: uavspoof train --timesteps 100 --n-worlds 1 --out {out} --resume" in err


@needs_sb3
def test_fresh_run_refuses_a_folder_with_checkpoints(tmp_path):
    from uavspoof_env.agents.train import train

    train("ppo", "end_to_end", 10, 0, tmp_path / "r", n_worlds=1, checkpoint_every=10_000, progress_bar=False)
    with pytest.raises(ValueError, match="--resume"):
        train("ppo", "end_to_end", 10, 0, tmp_path / "r", n_worlds=1, progress_bar=False)
