"""Fidelity study: which reading of the report's Table II and text reproduces its Table IV?

The report leaves open, or can be read two ways on, these points; each is a
factor here, and the study trains every combination (the cross product) on
each case asked for, with ``--seeds`` seeds per point, on Table III's trainer
and the report's grid observation:

- ``epsilon_per``: epsilon decayed after every step (the text) or once per
  episode (Algorithm 1 places no decay);
- ``alpha`` (Q-learning): the step size as printed, 0.001, or a larger one;
- ``init`` (Q-learning): a new state's values uniform in [0, 1) ("random
  values") or zeros;
- ``max_cycles``: no episode limit (the report's episode ends only when every
  robot has delivered; 10,000,000 cycles here) or the env's 500;
- ``last``: the last ``--window`` episodes with exploration at its floor, or
  greedy (``greedy_after``: the report's case 1 shows no exploratory move);
- ``target_sync`` (DQN): C = 50 of the agent's steps as printed, or 500;
- ``per_sample`` (DQN): one gradient step on the minibatch, or one per
  experience (the literal reading of Algorithm 2; 32 times the cost).

``--fix FACTOR=VALUE`` holds a factor at one of its values (to leave out the
costly ones). The distance of a point to the report's row of Table IV is the
mean over agents of ``|reward - report| + 0.1 |moves - report| + |collisions -
report|`` (ours: the mean over seeds of each run's last-window means; a move
costs 0.1 of reward). A point "covers" the report when each agent's reported
reward lies within the range of our seeds. No greedy evaluation follows
training (without an episode limit a looping policy would never end). Writes ``fidelity.md`` (per case,
every point, closest first), ``fidelity.json`` and the runs to ``--out``.

Run: ``python benchmarks/fidelity.py --cases 1,2 --seeds 5 --jobs 2 --out results/fidelity``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from pathlib import Path

import numpy as np

from warehouse_env.config import paper_case
from warehouse_rl.commands.options import parse_int_list
from warehouse_rl.common import read_log
from warehouse_rl.experiments.analysis import CASE_ALGORITHMS, METRICS, REPORT_TABLE_IV, last_window_means
from warehouse_rl.experiments.pool import run_all
from warehouse_rl.experiments.presets import learner_config
from warehouse_rl.experiments.runner import RunSpec, claim_folders
from warehouse_rl.experiments.runs import Stopped
from warehouse_rl.files import write_text

NO_LIMIT = 10_000_000
"""``max_cycles`` of "no episode limit": far beyond any episode of 1000 that ends."""

FACTORS = {
    "q": {"epsilon_per": ("step", "episode"), "alpha": (0.001, 0.01, 0.1, 0.5), "init": ("random", "zeros"),
          "max_cycles": (NO_LIMIT, 500), "last": ("floor", "greedy")},
    "dqn": {"epsilon_per": ("step", "episode"), "target_sync": (50, 500), "per_sample": (False, True),
            "max_cycles": (NO_LIMIT, 500), "last": ("floor", "greedy")},
}
"""Per trainer, each factor's readings, the report's literal one first."""

MOVE_WEIGHT = 0.1
"""Weight of a move in the distance to Table IV (a move costs 0.1 of reward)."""


def parse_fixed(entries: list[str]) -> dict[str, str]:
    """``["per_sample=False"]`` as ``{"per_sample": "False"}``, each a known factor."""
    known = {name for factors in FACTORS.values() for name in factors}
    fixed = {}
    for entry in entries:
        name, sep, value = entry.partition("=")
        if not sep or name not in known:
            raise SystemExit(f"--fix takes FACTOR=VALUE with FACTOR one of {', '.join(sorted(known))}; got {entry!r}")
        fixed[name] = value
    return fixed


def points(algorithm: str, fixed: dict[str, str]) -> list[dict]:
    """Every combination of the trainer's factors, with the ``--fix`` ones held (matched as text)."""
    factors = {}
    for name, values in FACTORS[algorithm].items():
        chosen = [v for v in values if name not in fixed or str(v) == fixed[name]]
        if not chosen:
            raise SystemExit(f"--fix {name}={fixed[name]}: the readings are {', '.join(map(str, values))}")
        factors[name] = chosen
    return [dict(zip(factors, combo)) for combo in itertools.product(*factors.values())]


def spec_of(case: int, point: dict, seed: int, episodes: int, window: int, out: Path) -> RunSpec:
    """The run of one point: Table II with the point's readings on top."""
    algorithm = CASE_ALGORITHMS[case]
    fields = {k: v for k, v in point.items() if k not in ("max_cycles", "last")}
    if point["last"] == "greedy":
        fields["greedy_after"] = episodes - window
    name = "-".join(f"{k}={v}" for k, v in point.items())
    return RunSpec(algorithm=algorithm, env_config=paper_case(case, max_cycles=point["max_cycles"]),
                   learner_config=learner_config("paper", algorithm, **fields), seed=seed, episodes=episodes,
                   out=out / f"case{case}" / name / f"seed{seed}", window=window, eval_episodes=0)


def distance(ours: dict[str, dict[str, float]], case: int) -> float:
    """Mean over agents of ``|d reward| + 0.1 |d moves| + |d collisions|`` to the report's Table IV row."""
    report = REPORT_TABLE_IV[case]
    weights = {"return": 1.0, "moves": MOVE_WEIGHT, "collisions": 1.0}
    per_agent = [sum(weights[m] * abs(values[m] - report[m][k]) for m in METRICS)
                 for k, values in enumerate(ours.values())]
    return float(np.mean(per_agent))


def score(case: int, point: dict, runs: list[dict]) -> dict:
    """A point's mean per agent over seeds, its distance to Table IV and whether its seeds cover the report."""
    agents = list(runs[0])
    mean = {a: {m: float(np.mean([r[a][m] for r in runs])) for m in METRICS} for a in agents}
    rewards = [[r[a]["return"] for r in runs] for a in agents]
    covers = all(min(v) - 1e-9 <= theirs <= max(v) + 1e-9
                 for v, theirs in zip(rewards, REPORT_TABLE_IV[case]["return"]))
    return {"case": case, "point": point, "mean": mean, "distance": distance(mean, case), "covers": covers,
            "seeds": len(runs), "per_seed_reward": [[round(x, 3) for x in v] for v in rewards]}


def markdown(scores: list[dict]) -> str:
    """Per case, every point closest first: readings, reward / moves / collisions per agent, distance."""
    parts = []
    for case in sorted({s["case"] for s in scores}):
        rows = sorted((s for s in scores if s["case"] == case), key=lambda s: s["distance"])
        names = list(rows[0]["point"])
        report = REPORT_TABLE_IV[case]
        parts.append(f"### Case {case} ({CASE_ALGORITHMS[case]}), report: reward "
                     f"{', '.join(f'{v:g}' for v in report['return'])}; moves "
                     f"{', '.join(f'{v:g}' for v in report['moves'])}; collisions "
                     f"{', '.join(f'{v:g}' for v in report['collisions'])}\n\n")
        head = [*names, "reward per agent", "moves", "collisions", "distance", "covers", "seeds"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for s in rows:
            cells = [str(s["point"][n]) for n in names]
            cells += [", ".join(f"{v[m]:.{2 if m == 'return' else 1}f}" for v in s["mean"].values()) for m in METRICS]
            cells += [f"{s['distance']:.2f}", "yes" if s["covers"] else "no", str(s["seeds"])]
            lines.append("| " + " | ".join(cells) + " |")
        parts.append("\n".join(lines) + "\n\n")
    return "".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", default="1,2", help="comma-separated cases of Table III (default: %(default)s)")
    parser.add_argument("--seeds", type=int, default=5, help="seeds per point (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=1000, help="training episodes per run (default: %(default)s)")
    parser.add_argument("--window", type=int, default=100, help="episodes averaged at the end (default: %(default)s)")
    parser.add_argument("--fix", nargs="+", default=[], metavar="FACTOR=VALUE",
                        help="hold factors at one reading, e.g. per_sample=False max_cycles=500")
    parser.add_argument("--jobs", type=int, default=2, help="parallel processes (default: %(default)s)")
    parser.add_argument("--out", default="results/fidelity", help="output folder (default: %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--resume", action="store_true", help="keep the finished runs of an earlier call")
    parser.add_argument("--force", action="store_true", help="replace the runs and tables already in --out")
    args = parser.parse_args(argv)
    cases = parse_int_list(args.cases, "cases")
    if not set(cases) <= set(CASE_ALGORITHMS):
        raise SystemExit(f"--cases: the report has cases 1 to 5, got {args.cases!r}")
    if min(args.seeds, args.window) < 1 or args.episodes <= args.window:
        raise SystemExit("--seeds and --window must be at least 1, and --episodes above --window")
    fixed, out = parse_fixed(args.fix), Path(args.out)
    grid = {case: points(CASE_ALGORITHMS[case], fixed) for case in cases}
    specs = {(case, k): [spec_of(case, point, s, args.episodes, args.window, out) for s in range(args.seeds)]
             for case in cases for k, point in enumerate(grid[case])}
    flat = [s for runs in specs.values() for s in runs]
    try:
        claim_folders(flat, root=out, outputs=("fidelity.md", "fidelity.json"), force=args.force, resume=args.resume)
    except ValueError as err:
        raise SystemExit(f"fidelity: error: {err}") from None
    start = time.perf_counter()
    try:
        run_all(flat, jobs=args.jobs, progress=not args.quiet, desc="fidelity study", resume=args.resume)
    except Stopped:
        return 130
    seconds = time.perf_counter() - start
    scores = [score(case, grid[case][k], [last_window_means(read_log(s.log), args.window) for s in runs])
              for (case, k), runs in specs.items()]
    table = markdown(scores)
    title = f"# Fidelity study: {args.seeds} seeds per point, {args.episodes} episodes, last {args.window}\n\n"
    write_text(out / "fidelity.md", title + table)
    write_text(out / "fidelity.json", json.dumps([{**s, "point": {k: str(v) for k, v in s["point"].items()}}
                                                  for s in scores], indent=1))
    print(table)
    print(f"{len(flat)} runs in {seconds:.0f} s with {args.jobs} jobs; wrote {out}/fidelity.md and fidelity.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
