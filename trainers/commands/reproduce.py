"""``warehouse-rl reproduce``: the report's five cases (Table III) over several seeds.

Writes to ``--out``: ``table4.md`` (our Table IV beside the report's, and the
greedy evaluation after training), ``figure_case{k}.png`` (the report's
Figures 4 to 8: cumulative reward per agent), ``summary.json`` (every number
of the tables, per run and aggregated) and, per run, ``case{k}-{trainer}/seed{s}/``
with its ``episodes.csv`` and ``result.json`` (what ``--resume`` and
``--tables-only`` read back).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from trainers.analysis import (
    CASE_ALGORITHMS,
    aggregate,
    greedy_markdown,
    last_window_means,
    optimum_returns,
    plot_cumulative,
    reached_optimum,
    table_iv_markdown,
)
from trainers.common import read_log
from trainers.experiments import RunSpec, check_jobs, claim_folders, finished_result, run_all
from trainers.files import write_text
from trainers.presets import learner_config, observation_defaults, preset_observation
from warehouse_env.config import OBSERVATION_MODES, WarehouseConfig, paper_case

DEFAULT_SEEDS = 2
"""Seeds per case by default, few enough for the default run to take minutes on 2 cores (the
measured CPU times are in docs/results.md)."""

TRAINER_CHOICES = ("table3", "q", "dqn", "both")

OUTPUTS = ("table4.md", "summary.json", "figure_case*.png")
"""What ``reproduce`` writes into ``--out`` beside the run folders."""


def parse_int_list(text: str, name: str) -> list[int]:
    """``"1,2,5"`` as ``[1, 2, 5]``, or a clear error naming ``name``."""
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise ValueError(f"--{name} takes comma-separated integers such as 1,2,5; got {text!r}") from None
    if not values:
        raise ValueError(f"--{name} is empty: give at least one value, such as 1,2,5")
    if len(set(values)) != len(values):
        raise ValueError(f"--{name} lists a value twice: {text!r}")
    return values


def run_plan(cases: list[int], trainer: str) -> list[tuple[int, str]]:
    """The (case, trainer) pairs to run, in case order: Table III's trainer, the one named, or both.

    Cases 2 and 3 are the same warehouse (Table III gives them different
    trainers), so with ``both`` each warehouse and trainer is run once: Q-learning
    as case 2 and DQN as case 3, as Table III names them.
    """
    if trainer == "table3":
        return [(case, CASE_ALGORITHMS[case]) for case in cases]
    if trainer != "both":
        return [(case, trainer) for case in cases]
    plan = [(case, CASE_ALGORITHMS[case]) for case in cases]
    seen = {(paper_case(case), algorithm) for case, algorithm in plan}
    for case in cases:
        for algorithm in ("q", "dqn"):
            if (paper_case(case), algorithm) not in seen:
                seen.add((paper_case(case), algorithm))
                plan.append((case, algorithm))
    return sorted(plan, key=lambda pair: (pair[0], pair[1] != CASE_ALGORITHMS[pair[0]]))


def case_summary(case: int, algorithm: str, specs: list[RunSpec], results: list[dict]) -> dict:
    """Aggregate the runs of one case and trainer over seeds (what ``summary.json`` holds per case)."""
    config = specs[0].env_config
    optimum, source = optimum_returns(config)
    agents = config.agents
    runs = []
    for spec, result in zip(specs, results):
        greedy = result["greedy"]
        runs.append({
            "seed": spec.seed,
            "seconds": result["seconds"],
            "cpu_seconds": result["cpu_seconds"],
            "last": result["last"],
            "greedy": None if greedy is None else {
                row["agent"]: {m: float(row[m]) for m in ("return", "moves", "collisions", "delivered")}
                for row in greedy
            },
            "optimal": None if greedy is None else reached_optimum(greedy, optimum),
            "log": str(spec.log),
        })
    evaluated = [run for run in runs if run["greedy"] is not None]
    return {
        "case": case,
        "algorithm": algorithm,
        "agents": agents,
        "obstacles": len(config.obstacles),
        "optimum": optimum,
        "optimum_source": source,
        "last": aggregate([run["last"] for run in runs]),
        "greedy": aggregate([run["greedy"] for run in evaluated]) if evaluated else None,
        "optimal_runs": sum(run["optimal"] for run in evaluated),
        "runs": len(evaluated),
        "per_run": runs,
    }


def logged_result(spec: RunSpec) -> dict | None:
    """A run's result from its folder: its ``result.json``, else (no greedy evaluation) its complete
    ``episodes.csv``; None when neither is there."""
    saved = finished_result(spec)
    if saved is not None:
        return saved
    if not spec.log.exists():
        return None
    rows = read_log(spec.log)
    if len({row["episode"] for row in rows}) != spec.episodes:
        return None
    return {"seed": spec.seed, "episodes": spec.episodes, "last": last_window_means(rows, spec.window),
            "greedy": None, "seconds": None, "cpu_seconds": None}


def figure_name(case: int, algorithm: str) -> str:
    """``figure_case{k}.png`` for Table III's trainer, ``figure_case{k}_{trainer}.png`` for another."""
    suffix = "" if CASE_ALGORITHMS[case] == algorithm else f"_{algorithm}"
    return f"figure_case{case}{suffix}.png"


def write_outputs(out: Path, summaries: list[dict], header: dict) -> None:
    """Write ``table4.md``, the figures and ``summary.json`` from the case summaries."""
    for summary in summaries:
        case, algorithm = summary["case"], summary["algorithm"]
        logs = [read_log(run["log"]) for run in summary["per_run"]]
        n = len(summary["agents"])
        walls = "obstacles" if summary["obstacles"] else "no obstacles"
        title = f"Case {case}: {n} agent{'s' * (n > 1)}, {walls}, {algorithm} ({header['preset']} settings)"
        plot_cumulative(logs, out / figure_name(case, algorithm), title=title, optimum=summary["optimum"])
    seeds = header["seeds"]
    evaluated = [summary for summary in summaries if summary["greedy"] is not None]
    greedy_section = (
        "\n## Greedy evaluation after training\n\n" + greedy_markdown(evaluated) if evaluated else
        "\n(Rebuilt from the episode logs only: no greedy evaluation.)\n"
    )
    text = (
        f"# Table IV, ours beside the report's\n\n"
        f"Preset `{header['preset']}` (observations: "
        f"{', '.join(f'{a} {mode}' for a, mode in header['observation'].items())}), "
        f"{header['episodes']} episodes, seeds {seeds}; "
        f"ours: mean ± sd over seeds of each run's mean over its last {header['window']} episodes.\n\n"
        + table_iv_markdown(summaries)
        + greedy_section
    )
    write_text(out / "table4.md", text)
    write_text(out / "summary.json", json.dumps({**header, "cases": summaries}, indent=1))


def reproduce(args: argparse.Namespace) -> int:
    """Run the cases, then write the tables, figures and summary."""
    cases = parse_int_list(args.cases, "cases")
    unknown = [c for c in cases if c not in CASE_ALGORITHMS]
    if unknown:
        raise ValueError(f"unknown case(s) {unknown}: the report has cases 1, 2, 3, 4 and 5")
    check_run_options(args)
    out = Path(args.out)
    plan = run_plan(cases, args.trainer)
    configs = {algorithm: learner_config(args.preset, algorithm) for _, algorithm in plan}
    observations = {algorithm: preset_observation(args.preset, algorithm, args.observation) for _, algorithm in plan}
    specs = {
        (case, algorithm): [
            RunSpec(
                algorithm=algorithm,
                env_config=paper_case(case, max_cycles=args.max_cycles, observation=observations[algorithm]),
                learner_config=configs[algorithm],
                seed=args.seed + s,
                episodes=args.episodes,
                out=out / f"case{case}-{algorithm}" / f"seed{args.seed + s}",
                window=args.window,
            )
            for s in range(args.seeds)
        ]
        for case, algorithm in plan
    }
    start = time.perf_counter()
    if args.tables_only:
        found = {key: [(s, logged_result(s)) for s in runs] for key, runs in specs.items()}
        missing = [str(s.log) for pairs in found.values() for s, r in pairs if r is None]
        if missing:
            print(f"left out {len(missing)} run(s) without a complete log: {', '.join(missing)}")
        found = {key: [(s, r) for s, r in pairs if r is not None] for key, pairs in found.items()}
        plan = [key for key in plan if found[key]]
        if not plan:
            raise FileNotFoundError(f"--tables-only: no complete run logs under {out}; run without it first")
        summaries = [case_summary(*key, *map(list, zip(*found[key]))) for key in plan]
    else:
        flat = [spec for key in plan for spec in specs[key]]
        claim_folders(flat, root=out, outputs=OUTPUTS, force=args.force, resume=args.resume)
        results = iter(run_all(flat, jobs=args.jobs, progress=not args.quiet,
                               desc=f"reproduce ({args.preset})", resume=args.resume))
        summaries = [
            case_summary(case, algorithm, specs[case, algorithm], [next(results) for _ in specs[case, algorithm]])
            for case, algorithm in plan
        ]
    header = {
        "preset": args.preset,
        "episodes": args.episodes,
        "window": args.window,
        "max_cycles": args.max_cycles,
        "observation": observations,
        "seeds": [spec.seed for spec in specs[plan[0]]],
        "jobs": args.jobs,
        "seconds": round(time.perf_counter() - start, 1),
    }
    write_outputs(out, summaries, header)
    print((out / "table4.md").read_text())
    print(f"wrote {out / 'table4.md'}, {out / 'summary.json'} and {len(summaries)} figures "
          f"in {header['seconds']} s")
    return 0


def add_run_options(parser: argparse.ArgumentParser, *, seeds: int, out: str) -> None:
    """The options ``reproduce`` and ``sweep`` share: seeds, preset, budget, window, env, processes, output."""
    parser.add_argument("--seeds", type=int, default=seeds, help="seeds per run setting (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="first seed; runs use seed, seed+1, ... (default: 0)")
    parser.add_argument("--preset", choices=("paper", "tuned"), default="paper",
                        help="learner settings: the report's Table II or our tuned ones (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=1000, help="training episodes per run (default: %(default)s)")
    parser.add_argument("--window", type=int, default=100,
                        help="episodes at the end of each run averaged (default: %(default)s)")
    parser.add_argument("--max-cycles", type=int, default=WarehouseConfig().max_cycles,
                        help="cycles after which an episode is truncated (default: %(default)s)")
    parser.add_argument("--observation", choices=OBSERVATION_MODES, default=None,
                        help="what each robot sees: paper, the report's 0/1/2/3 grid; channels, one-hot planes "
                             f"(see warehouse-rl train --help) (default: {observation_defaults()})")
    parser.add_argument("--jobs", type=int, default=2, help="parallel processes (default: %(default)s)")
    parser.add_argument("--out", default=out, help="output folder (default: %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--resume", action="store_true",
                        help="continue an earlier call with the same --out and settings: finished runs are kept, "
                             "unfinished ones go on from their last checkpoint")
    parser.add_argument("--force", action="store_true",
                        help="replace the runs, tables and figures an earlier call left in --out")


def check_run_options(args: argparse.Namespace) -> None:
    """Clear errors for bad shared options, before anything runs."""
    for name in ("seeds", "episodes", "window"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be at least 1, got {getattr(args, name)}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    check_jobs(args.jobs)


def register(subparsers) -> None:
    """Add the ``reproduce`` sub-command."""
    parser = subparsers.add_parser(
        "reproduce",
        help="run the report's five cases over several seeds: Table IV beside ours, Figures 4 to 8",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--cases", default="1,2,3,4,5", help="comma-separated cases of Table III (default: %(default)s)")
    parser.add_argument("--trainer", choices=TRAINER_CHOICES, default="table3",
                        help="table3: the trainer Table III gives each case; q or dqn: that trainer on every "
                             "case; both: both trainers on every warehouse (cases 2 and 3 share one) "
                             "(default: %(default)s)")
    add_run_options(parser, seeds=DEFAULT_SEEDS, out="results/reproduce")
    parser.add_argument("--tables-only", action="store_true",
                        help="train nothing: rebuild the tables, figures and summary.json from the runs already "
                             "under --out (from their episodes.csv where a run left no result.json: then "
                             "without greedy evaluation); runs without a complete log are left out")
    parser.set_defaults(func=reproduce)
