"""``uavspoof reference-runs``: the reference learning results, retrained and re-evaluated by one command.

The rows, budgets and seeds are in ``uavspoof_env/agents/configs/reference.toml``. For every row and seed the
run folder ``OUT/ROW/seed_S`` is trained by the row's learner (:mod:`uavspoof_env.agents.train` for SB3,
:mod:`uavspoof_env.agents.benchmarl` for BenchMARL, :mod:`uavspoof_env.agents.rllib` for RLlib) unless it holds a finished
model already (SB3 runs resume from their checkpoints; an unfinished BenchMARL run starts again).
Then:

- ``OUT/learning_curves.png`` and ``curves.json``: per row, the mean over seeds of the episodic
  return and cost per UAV against agent-steps, with a 95 % percentile-bootstrap band over seeds;
- ``OUT/heldout/``, ``OUT/hard/`` and ``OUT/paper/``: ``uavspoof evaluate`` of every seed's model
  and the scripted baselines on the held-out suite, its hard tier and the ``paper`` suite (the same
  missions for every policy);
- ``OUT/seeds.md`` and ``seeds.json``: per row and suite, the headline success of each seed, their
  interquartile mean with a bootstrap interval over seeds, and the probability that a seed of
  the row beats ``bilevel`` on a mission (the probability of improvement, ties counted half);
- ``OUT/aim.md`` and ``aim.json``: each aim of the config's ``[[aim]]`` tables (a row's claim,
  stated before its evaluation), in order, tested seed by seed (:mod:`uavspoof_env.agents.aim`).

Each step writes its results as it finishes; a rerun skips what is done.
"""

from __future__ import annotations

import csv
import json
import shutil
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

CONFIG = Path(__file__).resolve().parent / "configs" / "reference.toml"
SCRIPTED = ("bilevel", "pd_only", "pd_detect")
BENCHMARL = ("mappo", "ippo", "masac")


def load_rows(path: str | Path = CONFIG) -> dict[str, dict[str, Any]]:
    """The rows of a reference config (``[rows.NAME]`` tables), checked."""
    rows = tomllib.loads(Path(path).read_text())["rows"]
    for name, row in rows.items():
        for key in ("algo", "setup", "timesteps", "seeds"):
            if key not in row:
                raise ValueError(f"{path}: rows.{name}: missing {key!r}")
    return rows


def load_aims(path: str | Path = CONFIG) -> list[dict[str, Any]]:
    """The config's aims, in order (``[[aim]]`` tables, or one ``[aim]``), each checked against its
    rows; ``[]`` if it states none."""
    from uavspoof_env.agents.aim import check_config

    aims = tomllib.loads(Path(path).read_text()).get("aim", [])
    rows = load_rows(path)
    return [check_config(aim, rows) for aim in ([aims] if isinstance(aims, dict) else aims)]


def load_aim(path: str | Path = CONFIG) -> dict[str, Any] | None:
    """The config's latest aim (the headline row's), or ``None`` if it states none."""
    aims = load_aims(path)
    return aims[-1] if aims else None


def run_folder(out: Path, name: str, seed: int) -> Path:
    return Path(out) / name / f"seed_{seed}"


def finished(folder: Path, row: dict) -> bool:
    """Whether ``folder`` holds the final model of a run of ``row``."""
    settings = folder / "settings.json"
    if not settings.exists():
        return False
    if row["algo"] in BENCHMARL:
        return (folder / "policy.pt").exists()
    if row["algo"] == "rllib-ppo":
        return (folder / "model" / "rllib_checkpoint.json").exists()
    s = json.loads(settings.read_text())
    return (folder / "model.zip").exists() and s.get("trained_steps", 0) >= row["timesteps"]


def command(name: str, row: dict, seed: int, out: Path) -> str:
    """The ``uavspoof train`` command of one seed of a row."""
    parts = ["uavspoof train", f"--algo {row['algo']}", f"--setup {row['setup']}", f"--timesteps {row['timesteps']}"]
    if "n_worlds" in row:
        parts.append(f"--n-worlds {row['n_worlds']}")
    if row.get("coordination", "policy") != "policy":
        parts.append(f"--coordination {row['coordination']}")
    parts += [f"--reward {k}={v:g}" for k, v in row.get("reward", {}).items()]
    if "log_std_init" in row:
        parts.append(f"--log-std-init {row['log_std_init']:g}")
    if "num_agents" in row:
        parts.append(f"--num-agents {row['num_agents']}")
    if row.get("paired"):
        parts.append("--paired")
    if row.get("corrected_only"):
        parts.append("--corrected-only")
    if "ramp_probability" in row:
        parts.append(f"--ramp-probability {row['ramp_probability']:g}")
    return " ".join([*parts, f"--seed {seed}", f"--out {run_folder(out, name, seed)}"])


def train_one(name: str, row: dict, seed: int, out: Path) -> Path:
    folder = run_folder(out, name, seed)
    if finished(folder, row):
        return folder
    print(command(name, row, seed, out), flush=True)
    if row["algo"] in BENCHMARL:
        from uavspoof_env.agents import benchmarl

        shutil.rmtree(folder, ignore_errors=True)  # an unfinished BenchMARL run starts again
        benchmarl.train(
            row["algo"],
            max(1, row["timesteps"] // 3),
            seed,
            folder,
            n_worlds=row.get("n_worlds", 64),
            coordination=row.get("coordination", "policy"),
            setup=row["setup"],
        )
    elif row["algo"] == "rllib-ppo":
        from uavspoof_env.agents import rllib

        rllib.train(row["timesteps"], seed, folder, resume=folder.exists())
    else:
        from uavspoof_env.agents import train

        resume = bool(train.checkpoints(folder))
        train.train(
            row["algo"],
            row["setup"],
            row["timesteps"],
            seed,
            folder,
            n_worlds=row.get("n_worlds", 16),
            resume=resume,
            coordination=row.get("coordination", "policy"),
            reward=row.get("reward"),
            log_std_init=row.get("log_std_init"),
            num_agents=row.get("num_agents", 3),
            paired=row.get("paired", False),
            ramp_probability=row.get("ramp_probability"),
            corrected_only=row.get("corrected_only", False),
        )
    return folder


# learning curves ------------------------------------------------------------------------------------
def seed_curve(folder: Path, row: dict) -> dict[str, list[tuple[float, float]]]:
    """``{"return": [(agent-steps, value)], "cost": [...]}`` of one run."""
    if row["algo"] in BENCHMARL:
        with (folder / "curve.csv").open() as fh:
            rows = [r for r in csv.DictReader(fh) if r["return"]]
        return {
            "return": [(float(r["decisions"]), float(r["return"])) for r in rows],
            "cost": [(float(r["decisions"]), float(r["cost"])) for r in rows],
        }
    if row["algo"] == "rllib-ppo":
        with (folder / "logs" / "progress.csv").open() as fh:
            rows = [r for r in csv.DictReader(fh) if r["episode_return_mean"] not in ("", "nan")]
        return {"return": [(float(r["agent_steps"]), float(r["episode_return_mean"]) / 3) for r in rows], "cost": []}
    from uavspoof_env.agents.train import curve_points

    return curve_points(folder)


def band(curves: list[list[tuple[float, float]]], points: int = 60) -> dict[str, list[float]]:
    """Mean over seeds and its 95 % percentile-bootstrap band, each seed interpolated onto a
    common grid of agent-steps (up to the shortest run)."""
    from uavspoof_env.agents.stats import bootstrap_interval

    curves = [c for c in curves if len(c) >= 2]
    if not curves:
        return {"x": [], "mean": [], "low": [], "high": []}
    top = min(c[-1][0] for c in curves)
    bottom = max(c[0][0] for c in curves)
    x = np.linspace(bottom, top, points)
    ys = np.array([np.interp(x, [p[0] for p in c], [p[1] for p in c]) for c in curves])  # (seeds, points)
    out: dict[str, list[float]] = {"x": x.tolist(), "mean": [], "low": [], "high": []}
    for j in range(points):
        ci = bootstrap_interval(ys[:, j], seed=j) if len(curves) > 1 else {"mean": ys[0, j], "low": ys[0, j], "high": ys[0, j]}
        out["mean"].append(float(ci["mean"]))
        out["low"].append(float(ci["low"]))
        out["high"].append(float(ci["high"]))
    return out


def learning_curves(out: Path, rows: dict[str, dict]) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data: dict[str, dict] = {}
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for name, row in rows.items():
        runs = [seed_curve(run_folder(out, name, s), row) for s in row["seeds"] if finished(run_folder(out, name, s), row)]
        if not runs:
            continue
        data[name] = {key: band([r[key] for r in runs]) for key in ("return", "cost")} | {"seeds": len(runs)}
        for ax, key in zip(axes, ("return", "cost")):
            b = data[name][key]
            if b["x"]:
                (line,) = ax.plot(b["x"], b["mean"], label=f"{name} ({len(runs)} seeds)")
                ax.fill_between(b["x"], b["low"], b["high"], color=line.get_color(), alpha=0.25)
    for ax, label in zip(axes, ("episodic return per UAV", "episodic cost per UAV")):
        ax.set_xscale("log")
        ax.set_xlabel("agent-steps (decisions of every UAV)")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle("learning curves: mean over seeds, 95 % bootstrap band")
    fig.savefig(out / "learning_curves.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    (out / "curves.json").write_text(json.dumps(data, indent=1))
    return data


# evaluation and the seeds table ---------------------------------------------------------------------
def evaluate_all(out: Path, rows: dict[str, dict], suites: dict[str, int], workers: int = 2) -> dict[str, dict]:
    from uavspoof_env.agents.evaluate import evaluate

    models = [
        str(run_folder(out, name, s))
        for name, row in rows.items()
        for s in row["seeds"]
        if finished(run_folder(out, name, s), row)
    ]
    return {suite: evaluate([*SCRIPTED, *models], suite, n, out / suite, workers=workers) for suite, n in suites.items()}


def _iqm_axis(x: np.ndarray, axis: int = -1) -> Any:
    """The interquartile mean along ``axis`` (for the bootstrap's batched resamples)."""
    from scipy import stats

    return stats.trim_mean(x, 0.25, axis=axis)


def seeds_table(out: Path, rows: dict[str, dict], suites: list[str]) -> dict:
    """Per row and suite: each seed's headline success, their IQM [bootstrap CI over seeds], and
    the probability of improvement over ``bilevel`` (per mission, ties half)."""
    from uavspoof_env.agents.stats import bootstrap_interval, iqm, probability_of_improvement

    table: dict[str, dict] = {}
    for suite in suites:
        results = json.loads((out / suite / "results.json").read_text())
        episodes = {p: dict(enumerate(v)) for p, v in results["headline_by_episode"].items()}
        ref = episodes.get("bilevel", {})
        for name, row in rows.items():
            per_seed, poi = [], []
            for s in row["seeds"]:
                mine = episodes.get(str(run_folder(out, name, s)))
                if not mine:
                    continue
                common = sorted(set(mine) & set(ref))
                per_seed.append(float(np.mean([mine[i] for i in common])))
                poi.append(float(np.mean([probability_of_improvement([mine[i]], [ref[i]]) for i in common])))
            if per_seed:
                ci = (
                    bootstrap_interval(per_seed, statistic=_iqm_axis, seed=0)
                    if len(per_seed) > 1
                    else {"low": per_seed[0], "high": per_seed[0]}
                )
                table.setdefault(name, {})[suite] = {
                    "per_seed": per_seed,
                    "iqm": iqm(per_seed),
                    "iqm_ci95": [float(ci["low"]), float(ci["high"])],
                    "probability_of_improvement": float(np.mean(poi)),
                    "bilevel": float(np.mean(list(ref.values()))) if ref else None,
                }
    (out / "seeds.json").write_text(json.dumps(table, indent=1))
    lines = [
        "| row | suite | seeds | headline success per seed | IQM [95 % CI over seeds] | bilevel | P(seed beats bilevel on a mission) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, by_suite in table.items():
        for suite, t in by_suite.items():
            seeds = ", ".join(f"{v:.2f}" for v in t["per_seed"])
            lines.append(
                f"| {name} | {suite} | {len(t['per_seed'])} | {seeds} | {t['iqm']:.2f} [{t['iqm_ci95'][0]:.2f}, {t['iqm_ci95'][1]:.2f}] "
                f"| {t['bilevel']:.2f} | {t['probability_of_improvement']:.2f} |"
            )
    (out / "seeds.md").write_text("\n".join(lines) + "\n")
    return table


def main(args) -> int:
    from tqdm import tqdm

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = load_rows(args.config)
    aims = load_aims(args.config)
    if args.row:
        unknown = set(args.row) - set(rows)
        if unknown:
            raise ValueError(f"row: unknown {sorted(unknown)}; the config has {sorted(rows)}")
        rows = {k: v for k, v in rows.items() if k in args.row}
    if not args.skip_training:
        jobs = [(name, row, s) for name, row in rows.items() for s in row["seeds"]]
        for name, row, s in tqdm(jobs, desc="reference runs", unit="run"):
            train_one(name, row, s, out)
    learning_curves(out, rows)
    written = "learning_curves.png, curves.json"
    if not args.skip_evaluation:
        suites = {"heldout": args.episodes, "hard": args.hard_episodes, "paper": args.paper_episodes}
        evaluate_all(out, rows, suites, args.workers)
        seeds_table(out, rows, list(suites))
        tested = [aim for aim in aims if aim["row"] in rows]
        if tested:
            from uavspoof_env.agents.aim import check, markdown

            verdicts = [check(aim, out, rows[aim["row"]]["seeds"]) for aim in tested]
            text = "\n".join(markdown(v) for v in verdicts)
            (out / "aim.json").write_text(json.dumps(verdicts, indent=1))
            (out / "aim.md").write_text(text)
            print(text)
        written += ", heldout/, hard/, paper/, seeds.md" + (", aim.md" if tested else "")
    print(f"wrote {out}/ ({written})")
    return 0
