r"""Detection benchmark of the on-board monitor: the chi-square CUSUM of Eq. (9)-(12) measured as
detection papers measure a monitor, on the ``paper`` mission flown by ``pd_only`` (which never
reacts, so the flight, and the statistic, do not depend on the alarm); parts 7 and 8 fly ``bilevel``,
which does react.

What it measures, and why each is measured this way:

1. **False alarms** in attack-free flight (bias 0 and the spoofer moved far away, so nothing of
   the monitor ever sees a zone): alarm steps and alarm onsets per UAV-step and per UAV-hour, with
   a Wilson interval (steps taken as independent) and a bootstrap over episodes (which keeps the
   CUSUM's memory within an episode). The attacker's location is revealed only by a detection
   inside the zone, so only a false alarm inside the zone makes the bi-level baseline leave its
   path; the false alarms are counted inside and outside the mission's true zone.
2. **Detection delay**: from a UAV's first step inside the zone to its first alarm inside the zone,
   for each bias magnitude and ramp time, and the share of zone passes never detected.
3. **ROC**: the CUSUM state :math:`S_k` (Eq. (11)) recorded with the in-loop alarm switched off
   (``alpha`` so small that :math:`S_k` never reaches the threshold), so the estimator fuses GPS
   throughout, exactly as a monitor with any threshold :math:`h` does until its first alarm. An
   offline threshold (alarm when :math:`S_k > h`) is therefore exact up to its first alarm. The
   false-alarm axis is the per-step rate :math:`P(S_k > h)` over attack-free steps; the detection
   axis the share of zone passes with :math:`S_k > h` at some step inside the zone within a window
   after entry. The plain chi-square test on the same statistic,
   :math:`\hat d_k^\top (P_k^d)^{-1} \hat d_k > \chi^2_2(\alpha)` (Eq. (10)), is swept the same
   way and both are compared at an equal measured false-alarm rate.
4. **Calibration**: without attack the per-step statistic is :math:`\chi^2_2` only if
   :math:`P_k^d` is the innovation's true covariance, so its measured exceedance of
   :math:`\chi^2_2(\alpha)` is compared with :math:`\alpha`, and that of the CUSUM with the
   closed-form stationary law of :math:`S_k` under i.i.d. :math:`\chi^2_2` statistics
   (:func:`~uavspoof_env.benchmarks.detection.stats.cusum_exceedance`).
5. **Bias laws** (``bias_law``): the same delay under the capture law (every UAV in the zone
   reported at one point, ramped or not) and under the stealthy, zero-alarm attacker, for whom
   the first stay in the zone (entry to first exit) is counted apart: there it keeps
   :math:`S_k \le (1 - \epsilon) h`, and only an alarm carried in from outside can reveal a re-entry.
6. **The stealthy attacker's induced error**: the true error :math:`\|r - \hat r\|` it leaves in the
   monitor's estimate at the exit and at most in the stay, against :math:`\epsilon`, the share of
   passes beyond :math:`\zeta`, and whether the alarm fires once the spoofed reading stops.
7. **The cost of a false alarm to ``bilevel``**: attack-free ``paper`` missions with the zone in
   place flown with the live monitor and, paired by seed, with the alarm switched off: the UAVs
   that escape for nothing and what the missions lose in time, control effort and arrival spread.
8. **``bilevel`` against the stealthy attacker**: whether it learns of the zone, arrives, and how
   far off its estimate is at the end.

The team monitor (``team_monitor``, over inter-UAV ranging) is measured beside the paper's in every
part: the ``pd_only`` cases fly with it on (it gates nothing, so the flights are the same), its
gate (its verdict "spoofed" or "ambiguous") taken as its alarm and its CUSUM as its statistic (parts 1-3, 5, 6); parts 7 and
8 also fly ``bilevel`` with its verdict gating GPS (``gps_monitor="team"``), and part 8 the paper's
monitor with GPS re-acquisition (``reacquire_window``). Part 4 is the paper's statistic alone (the
team statistic's calibration is a test of its own).

Every seed of a case flies at once in one batched world (:class:`uavspoof_env.sim.world.World`, a
generator per world), the cases and the ``bilevel`` episodes in ``--workers`` processes. The
package: :mod:`~uavspoof_env.benchmarks.detection.flights` (what is flown), :mod:`~uavspoof_env.benchmarks.detection.stats`
(the offline detector and the intervals), :mod:`~uavspoof_env.benchmarks.detection.measures`,
:mod:`~uavspoof_env.benchmarks.detection.report` (tables and figures); this module runs them and is the
``uavspoof detection`` command.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from uavspoof_env.benchmarks.detection.flights import (
    BIASES,
    CAPTURE_DISTANCES,
    COST_SEEDS,
    FAR_AWAY,
    POLICY,
    RAMPS,
    SCENARIO,
    SEEDS,
    SILENT_ALPHA,
    STEALTH_BIASES,
    STEALTH_COST_EPS,
    STEALTH_COST_SEEDS,
    STEALTH_MARGINS,
    cases,
    cost_overrides,
    fly,
    fly_bilevel,
    fly_case,
    law_cases,
    overrides,
)
from uavspoof_env.benchmarks.detection.measures import (
    AFTER_EXIT_S,
    CALIBRATION_ALPHAS,
    WINDOW_S,
    calibration,
    delays,
    equal_false_alarm,
    false_alarm_cost,
    false_alarms,
    law_delays,
    roc,
    stealthy_bilevel,
    stealthy_error,
    team_view,
)
from uavspoof_env.benchmarks.detection.report import figures, markdown
from uavspoof_env.benchmarks.detection.report import jsonable as _jsonable
from uavspoof_env.benchmarks.detection.stats import (
    CONFIDENCE,
    auc,
    bootstrap_ratio,
    cusum,
    cusum_exceedance,
    delay_summary,
    detection_delays,
    first_stay,
    paired_difference,
    per_step_statistic,
    quartiles,
    rate_matched_threshold,
    roc_curve,
    wilson,
    window_max,
)

__all__ = [
    "AFTER_EXIT_S",
    "BIASES",
    "CALIBRATION_ALPHAS",
    "CAPTURE_DISTANCES",
    "CONFIDENCE",
    "COST_SEEDS",
    "FAR_AWAY",
    "RAMPS",
    "SEEDS",
    "SILENT_ALPHA",
    "STEALTH_BIASES",
    "STEALTH_COST_EPS",
    "STEALTH_COST_SEEDS",
    "STEALTH_MARGINS",
    "WINDOW_S",
    "add_parser",
    "auc",
    "bootstrap_ratio",
    "calibration",
    "cases",
    "cost_overrides",
    "cusum",
    "cusum_exceedance",
    "delay_summary",
    "delays",
    "detection_delays",
    "equal_false_alarm",
    "false_alarm_cost",
    "false_alarms",
    "first_stay",
    "fly",
    "fly_bilevel",
    "fly_case",
    "law_cases",
    "law_delays",
    "main",
    "markdown",
    "overrides",
    "paired_difference",
    "per_step_statistic",
    "quartiles",
    "rate_matched_threshold",
    "roc",
    "roc_curve",
    "run",
    "stealthy_bilevel",
    "stealthy_error",
    "wilson",
    "window_max",
]


def _commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent, timeout=10)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def run(
    out_dir: str | Path,
    seeds: int = SEEDS,
    workers: int = 2,
    biases=BIASES,
    ramps=RAMPS,
    window_s: float = WINDOW_S,
    max_steps: int | None = None,
    command: str | None = None,
    capture=CAPTURE_DISTANCES,
    margins=STEALTH_MARGINS,
    stealth_biases=STEALTH_BIASES,
    cost_seeds: int = COST_SEEDS,
    stealth_seeds: int = STEALTH_COST_SEEDS,
) -> dict:
    """Fly every case, measure, and write ``detection.json``, ``detection.md`` and the figures to
    ``out_dir``; returns what ``detection.json`` holds. The capture law flies at the offset law's
    ramps; ``cost_seeds = 0`` and ``stealth_seeds = 0`` leave out the parts that ``bilevel`` flies."""
    from uavspoof_env import make_scenario

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    biases, ramps = tuple(float(b) for b in biases), tuple(float(r) for r in ramps)
    capture, margins = tuple(float(d) for d in capture), tuple(float(e) for e in margins)
    stealth_biases = tuple(float(b) for b in stealth_biases)
    if not biases or min(biases) <= 0:
        raise ValueError(f"biases: need at least one bias magnitude above 0 m, got {biases}")
    if stealth_biases and min(stealth_biases) <= 0:
        raise ValueError(f"stealth_biases: each must be above 0 m, got {stealth_biases}")
    if margins and not all(0.0 <= e < 1.0 for e in margins):
        raise ValueError(f"margins: each eps must be in [0, 1), got {margins}")
    if seeds < 1 or cost_seeds < 0 or stealth_seeds < 0:
        raise ValueError(
            f"seeds: need at least 1 (cost_seeds, stealth_seeds at least 0), got {seeds}, {cost_seeds}, {stealth_seeds}"
        )
    t0 = time.perf_counter()
    others = law_cases(capture, ramps, margins, stealth_biases)
    todo = cases(biases, ramps) + others
    runs, episodes = fly(todo, list(range(seeds)), workers, max_steps, cost_seeds, stealth_biases, stealth_seeds)
    flown = time.perf_counter() - t0
    c = make_scenario(SCENARIO)
    live = runs["attack-free/live"]
    roc_res = roc(runs, biases, ramps, window_s, c.alpha)
    res: dict[str, Any] = {
        "meta": {
            "command": command or f"uavspoof detection --out {out} --seeds {seeds}",
            "scenario": SCENARIO,
            "policy": POLICY,
            "seeds": seeds,
            "biases_m": biases,
            "ramps_s": ramps,
            "capture_distances_m": capture,
            "stealth_margins": margins,
            "stealth_biases_m": stealth_biases,
            "cost_policy": "bilevel",
            "cost_seeds": cost_seeds,
            "stealth_seeds": stealth_seeds,
            "stealth_bilevel_eps": STEALTH_COST_EPS,
            "max_steps": max_steps or c.max_steps,
            "alpha": c.alpha,
            "delta": c.delta,
            "threshold": live["threshold"],
            "dt": c.dt,
            "attacker": list(c.attacker),
            "r_effect": c.r_effect,
            "zeta": list(c.zeta),
            "bias_direction": [1 / math.sqrt(2.0), 1 / math.sqrt(2.0)],
            "recorded_alpha": SILENT_ALPHA,
            "recorded_in_loop_alarms": int(sum(int(r["alarm"].sum()) for n, r in runs.items() if n.endswith("/recorded"))),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "git_commit": _commit(),
        },
        "false_alarms": false_alarms(live),
        "false_alarms_team": false_alarms(team_view(live)),
        "delays": delays(runs, biases, ramps),
        "roc": roc_res,
        "equal_false_alarm": equal_false_alarm(
            runs, biases, ramps, {"cusum": roc_res["cusum_threshold"], "chi2": roc_res["chi2_matched_threshold"]}
        ),
        "calibration": calibration(runs["attack-free/recorded"], live),
        "law_delays": law_delays(runs, others),
        "stealthy_error": stealthy_error(runs, others),
        "false_alarm_cost": false_alarm_cost(episodes),
        "false_alarm_cost_team": false_alarm_cost(episodes, "team"),
        "stealthy_bilevel": stealthy_bilevel(episodes),
        "stealthy_bilevel_team": stealthy_bilevel(episodes, "team"),
        "stealthy_bilevel_reacquire": stealthy_bilevel(episodes, "reacquire"),
    }
    res["meta"]["figures"] = figures(res, runs, out)
    res["meta"]["wall_s"] = {"flying": flown, "total": time.perf_counter() - t0}
    res = _jsonable(res)
    (out / "detection.json").write_text(json.dumps(res, indent=1) + "\n")
    (out / "detection.md").write_text(markdown(res))
    return res


# --- command line --------------------------------------------------------------------------------


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got {text!r}") from None


def _options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="folder for detection.json, detection.md and the figures")
    p.add_argument("--seeds", type=int, default=SEEDS, help="episodes (seeds) per case, flown at once in one batched world")
    p.add_argument("--workers", type=int, default=2, help="processes that fly the cases")
    p.add_argument("--biases", type=_floats, default=_join(BIASES), help="bias magnitudes in m, separated by commas")
    p.add_argument(
        "--ramps",
        type=_floats,
        default=_join(RAMPS),
        help="ramp times in s, separated by commas; 0 is the constant bias",
    )
    p.add_argument("--window", type=float, default=WINDOW_S, help="seconds after zone entry within which an ROC detection counts")
    p.add_argument(
        "--capture",
        type=_floats,
        default=_join(CAPTURE_DISTANCES),
        help="distances in m from the zone's centre to the capture law's fake point, separated by commas (flown at each ramp)",
    )
    p.add_argument(
        "--eps",
        type=_floats,
        default=_join(STEALTH_MARGINS),
        help="stealth margins of the zero-alarm attacker, separated by commas: it keeps the CUSUM at or below (1 - eps) h",
    )
    p.add_argument(
        "--stealth-biases",
        type=_floats,
        default=_join(STEALTH_BIASES),
        help="bias magnitudes in m the stealthy attacker aims at, separated by commas",
    )
    p.add_argument(
        "--cost-seeds",
        type=int,
        default=COST_SEEDS,
        help="bilevel missions per monitor (live, alarm off, team) for the cost of a false alarm; 0 leaves it out",
    )
    p.add_argument(
        "--stealth-seeds",
        type=int,
        default=STEALTH_COST_SEEDS,
        help="bilevel missions per stealthy target bias and monitor (live, team, re-acquiring), at eps 0.1; 0 leaves them out",
    )
    p.add_argument("--max-steps", type=int, default=None, help="cut every episode after this many steps (a quick check)")


def _join(values) -> str:
    return ",".join(f"{v:g}" for v in values)


DESCRIPTION = (
    "Fly pd_only on the paper mission without attack and under each bias law (offset, capture, stealthy), and bilevel "
    "on attack-free missions with the zone in place, and write the detector's false-alarm rates, detection delays, ROC "
    "curves against a plain chi-square test, its calibration, the stealthy attacker's induced error and what a false "
    "alarm costs bilevel to detection.json, detection.md and figures in --out."
)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``detection`` to argparse's sub-parsers ``subparsers``."""
    p = subparsers.add_parser(
        "detection", help="false alarms, detection delay and ROC of the on-board CUSUM detector", description=DESCRIPTION
    )
    _options(p)
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    argv = ["--out", str(args.out), "--seeds", str(args.seeds)]
    for flag, value, default in (
        ("--biases", args.biases, BIASES),
        ("--ramps", args.ramps, RAMPS),
        ("--capture", args.capture, CAPTURE_DISTANCES),
        ("--eps", args.eps, STEALTH_MARGINS),
        ("--stealth-biases", args.stealth_biases, STEALTH_BIASES),
    ):
        if tuple(value) != default:
            argv += [flag, _join(value)]
    if args.cost_seeds != COST_SEEDS:
        argv += ["--cost-seeds", str(args.cost_seeds)]
    if args.stealth_seeds != STEALTH_COST_SEEDS:
        argv += ["--stealth-seeds", str(args.stealth_seeds)]
    if args.window != WINDOW_S:
        argv += ["--window", f"{args.window:g}"]
    if args.max_steps is not None:
        argv += ["--max-steps", str(args.max_steps)]
    command = "uavspoof detection " + " ".join(argv)
    n = len(cases(args.biases, args.ramps)) + len(law_cases(args.capture, args.ramps, args.eps, args.stealth_biases))
    print(
        f"detection: flying {n} cases of {args.seeds} seeds and {3 * args.cost_seeds + 3 * len(args.stealth_biases) * args.stealth_seeds} "
        f"bilevel missions in {args.workers} processes"
    )
    res = run(
        args.out,
        args.seeds,
        args.workers,
        args.biases,
        args.ramps,
        args.window,
        args.max_steps,
        command,
        args.capture,
        args.eps,
        args.stealth_biases,
        args.cost_seeds,
        args.stealth_seeds,
    )
    print((Path(args.out) / "detection.md").read_text())
    print(
        f"wrote {args.out}/ (detection.json, detection.md, {len(res['meta']['figures'])} figures) in {res['meta']['wall_s']['total']:.0f} s"
    )
    return 0


class _Defaults(argparse.HelpFormatter):
    """Adds "(default: X)" to an option's help, as ``uavspoof`` does, but not for a required option
    or a default of None."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if not action.option_strings or action.required or action.default in (None, argparse.SUPPRESS):
            return text
        return f"{text} (default: %(default)s)"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m uavspoof_env.benchmarks.detection", description=DESCRIPTION, formatter_class=_Defaults
    )
    _options(p)
    return p
