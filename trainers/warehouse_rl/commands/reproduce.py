"""``warehouse-rl reproduce``: the report's five cases (Table III) over several seeds.

Writes to ``--out``: ``table4.md`` (our Table IV beside the report's, and the
greedy evaluation after training), ``figure_case{k}.png`` (the report's
Figures 4 to 8: cumulative reward per agent), ``summary.json`` (every number
of the tables, per run and aggregated) and, per run, ``case{k}-{trainer}/seed{s}/``
with its ``episodes.csv`` and ``result.json`` (what ``--resume`` and
``--tables-only`` read back).

With several presets (``--preset paper,report,tuned``, what ``make reproduce``
runs) each preset's files go to ``--out/<preset>/`` and ``--out`` gets the
side-by-side ``table4.md`` (the report, each preset, the optimum),
``figure_case{k}.png`` (one panel per preset, the report's final values
marked) and ``summary.json``. Without ``--seeds`` each preset and case then
runs the seeds of :data:`MAIN_JOB_SEEDS`, sized to take at most 10 minutes on
2 cores.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from warehouse_env.config import paper_case
from warehouse_env.report import CASE_NUMBERS, check_cases
from warehouse_rl.commands.options import DEFAULT_SEEDS, add_run_options, check_run_options, parse_int_list
from warehouse_rl.experiments.analysis import CASE_ALGORITHMS
from warehouse_rl.experiments.pool import run_all
from warehouse_rl.experiments.presets import (
    PRESETS,
    learner_config,
    preset_observation,
)
from warehouse_rl.experiments.runner import RunSpec, claim_folders
from warehouse_rl.experiments.summaries import case_summary, tables_only, write_comparison, write_outputs

MAIN_JOB_SEEDS = {preset: {1: 5, 2: 5, 3: 2, 4: 1, 5: 1} for preset in PRESETS}
"""Seeds per preset and case of a several-preset run without ``--seeds``: fewer where a run is long (the
literal reading's four-robot runs collide until the 500-cycle limit; docs/results.md gives the times)."""

TRAINER_CHOICES = ("table3", "q", "dqn", "both")

OUTPUTS = ("table4.md", "summary.json", "figure_case*.png")
"""What ``reproduce`` writes into ``--out`` beside the run folders."""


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


def parse_presets(text: str) -> list[str]:
    """``"paper,tuned"`` as ``["paper", "tuned"]``, each a preset of ``warehouse_rl.experiments.presets``."""
    names = [part.strip() for part in text.split(",") if part.strip()]
    unknown = [name for name in names if name not in PRESETS]
    if not names or unknown:
        raise ValueError(f"--preset takes presets from {', '.join(PRESETS)}, comma-separated; got {text!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"--preset lists a preset twice: {text!r}")
    return names


def preset_specs(args: argparse.Namespace, preset: str, plan: list[tuple[int, str]], root: Path,
                 seeds: dict[int, int]) -> dict[tuple[int, str], list[RunSpec]]:
    """The runs of one preset: per (case, trainer), ``seeds[case]`` seeds from ``--seed`` on, under ``root``."""
    specs = {}
    for case, algorithm in plan:
        config = learner_config(preset, algorithm)
        env = paper_case(case, max_cycles=args.max_cycles, observation=preset_observation(preset, algorithm,
                                                                                     args.observation))
        specs[case, algorithm] = [
            RunSpec(algorithm=algorithm, env_config=env, learner_config=config, seed=args.seed + s,
                    episodes=args.episodes, out=root / f"case{case}-{algorithm}" / f"seed{args.seed + s}",
                    window=args.window)
            for s in range(seeds[case])
        ]
    return specs


def shared_runs(specs: dict[str, dict]) -> dict[str, dict]:
    """Where two presets give a case the same run (the same settings and seed), both use the first
    preset's: it is trained once."""
    first: dict[str, RunSpec] = {}
    return {p: {key: [first.setdefault(s.key(), s) for s in runs] for key, runs in by_case.items()}
            for p, by_case in specs.items()}


def longest_first(spec: RunSpec) -> tuple:
    """Sort key that starts the longest runs first (DQN, more robots, Table II's settings), so that the
    processes finish together."""
    literal = spec.learner_config == type(spec.learner_config)()
    return (spec.algorithm != "dqn", -spec.env_config.n_robots, not literal)


def reproduce(args: argparse.Namespace) -> int:
    """Run the cases for every preset asked for, then write the tables, figures and summaries."""
    cases = parse_int_list(args.cases, "cases")
    check_cases(cases)
    presets = parse_presets(args.preset)
    if args.seeds is None:
        args.seeds = DEFAULT_SEEDS
        seeds = {p: MAIN_JOB_SEEDS.get(p, {}) if len(presets) > 1 else {} for p in presets}
    else:
        seeds = {p: {} for p in presets}
    seeds = {p: {case: seeds[p].get(case, args.seeds) for case in cases} for p in presets}
    check_run_options(args)
    out = Path(args.out)
    plan = run_plan(cases, args.trainer)
    roots = {p: out if len(presets) == 1 else out / p for p in presets}
    specs = shared_runs({p: preset_specs(args, p, plan, roots[p], seeds[p]) for p in presets})
    start = time.perf_counter()
    if args.tables_only:
        summaries = {p: tables_only(specs[p]) for p in presets}
    else:
        unique = {s.out: s for p in presets for runs in specs[p].values() for s in runs}
        flat = sorted(unique.values(), key=longest_first)
        outputs = [*OUTPUTS, *(f"{p}/{name}" for p in presets if roots[p] != out for name in OUTPUTS)]
        claim_folders(flat, root=out, outputs=outputs, force=args.force, resume=args.resume)
        done = dict(zip((s.out for s in flat), run_all(flat, jobs=args.jobs, progress=not args.quiet,
                                                       desc=f"reproduce ({args.preset})", resume=args.resume)))
        summaries = {p: [case_summary(*key, runs, [done[s.out] for s in runs]) for key, runs in specs[p].items()]
                     for p in presets}
    seconds = round(time.perf_counter() - start, 1)
    for p in presets:
        first = next(iter(specs[p].values()))
        write_outputs(roots[p], summaries[p], {
            "preset": p, "episodes": args.episodes, "window": args.window,
            "max_cycles": first[0].env_config.max_cycles,
            "observation": {a: specs[p][c, a][0].env_config.observation for c, a in plan},
            "seeds": [s.seed for s in first], "jobs": args.jobs, "seconds": seconds,
        })
    if len(presets) > 1:
        write_comparison(out, summaries, args, seconds)
    print((out / "table4.md").read_text())
    print(f"wrote {out / 'table4.md'}, {out / 'summary.json'} and the figures in {seconds} s")
    return 0


def register(subparsers) -> None:
    """Add the ``reproduce`` sub-command."""
    parser = subparsers.add_parser(
        "reproduce",
        help="run the report's five cases over several seeds: Table IV beside ours, Figures 4 to 8",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--cases", default=",".join(map(str, CASE_NUMBERS)), help="comma-separated cases of Table III (default: %(default)s)")
    parser.add_argument("--trainer", choices=TRAINER_CHOICES, default="table3",
                        help="table3: the trainer Table III gives each case; q or dqn: that trainer on every "
                             "case; both: both trainers on every warehouse (cases 2 and 3 share one) "
                             "(default: %(default)s)")
    add_run_options(parser, seeds=None, out="results/reproduce", several=True)
    parser.add_argument("--tables-only", action="store_true",
                        help="train nothing: rebuild the tables, figures and summary.json from the runs already "
                             "under --out (from their episodes.csv where a run left no result.json: then "
                             "without greedy evaluation); runs without a complete log are left out")
    parser.set_defaults(func=reproduce)
