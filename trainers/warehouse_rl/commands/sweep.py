"""``warehouse-rl sweep``: a parameter study of one trainer on one of the report's cases.

Every point of the grid (the product of the ``--grid`` values) is trained with
``--seeds`` seeds on top of a preset. Writes to ``--out``: ``sweep.csv`` and
``sweep.md`` (one row per point, best first), ``sweep.png`` (the mean reward
per agent over the last ``--window`` episodes, per point, with its spread over
seeds) and ``point{i}/seed{s}/episodes.csv``.

Grid entries are ``FIELD=V1,V2,...`` with FIELD a field of the trainer's
config dataclass (``QConfig`` or ``DQNConfig``); tuple fields such as hidden
layer sizes take ``64x64``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np

from warehouse_env.config import paper_case
from warehouse_env.report import CASE_NUMBERS, case_help
from warehouse_env.validation import parse_bool
from warehouse_rl.commands.options import add_run_options, check_run_options
from warehouse_rl.experiments.analysis import optimum_returns, pyplot, reached_optimum, spread
from warehouse_rl.experiments.pool import run_all
from warehouse_rl.experiments.presets import learner_config, preset_observation
from warehouse_rl.experiments.runner import RunSpec, claim_folders
from warehouse_rl.files import atomic_file, save_figure, write_text

GOAL_FRACTION = 8.1 / 8.3
"""The goal drawn in the plot: a mean reward per agent of at least 8.1 where the optimum is 8.3."""


def _parse_value(field: str, text: str, default):
    """One grid value, parsed like the field's current value."""
    try:
        if isinstance(default, bool):
            return parse_bool(text)
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float):
            return float(text)
        if isinstance(default, tuple):
            return tuple(int(part) for part in text.split("x"))
        if default is None:
            for kind in (int, float):
                try:
                    return kind(text)
                except ValueError:
                    pass
            return None if text.lower() == "none" else text
    except ValueError:
        kind = "64x64" if isinstance(default, tuple) else type(default).__name__
        raise ValueError(f"--grid {field}={text!r}: not a valid {kind} (the current value is {default!r})") from None
    return text


def parse_grid(entries: list[str], base) -> dict[str, list]:
    """``["alpha=0.1,0.5", "gamma=0.9"]`` as ``{"alpha": [0.1, 0.5], "gamma": [0.9]}``, checked
    against the fields of the config dataclass ``base``."""
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    grid: dict[str, list] = {}
    for entry in entries:
        name, sep, values = entry.partition("=")
        name = name.strip()
        if not sep or not values.strip():
            raise ValueError(f"--grid entry {entry!r} must look like FIELD=V1,V2 (for example gamma=0.9,0.99)")
        if name not in fields:
            raise ValueError(
                f"--grid field {name!r} is not a field of {type(base).__name__}; "
                f"choose from: {', '.join(sorted(fields))}"
            )
        if name in grid:
            raise ValueError(f"--grid gives {name!r} twice; list all its values in one entry")
        grid[name] = [_parse_value(name, v.strip(), fields[name]) for v in values.split(",") if v.strip()]
    if not grid:
        raise ValueError("--grid is empty: give at least one FIELD=V1,V2 entry")
    return grid


def grid_points(grid: dict[str, list]) -> list[dict]:
    """Every combination of the grid's values, the last field varying fastest."""
    names = list(grid)
    return [dict(zip(names, values)) for values in itertools.product(*grid.values())]


def point_label(point: dict, varied: list[str]) -> str:
    """``alpha=0.1 gamma=0.9``: a short name of a grid point, from the fields that vary in the grid."""
    return " ".join(f"{k}={'x'.join(map(str, v)) if isinstance(v, tuple) else v}"
                    for k, v in point.items() if k in varied) or "the preset"


def summarise_point(point: dict, results: list[dict], optimum: list[float], varied: list[str]) -> dict:
    """Mean and spread over seeds of the reward per agent (mean and worst agent), collisions and
    the share of greedy evaluations that are optimal."""
    mean_reward = [float(np.mean([a["return"] for a in r["last"].values()])) for r in results]
    worst_reward = [min(a["return"] for a in r["last"].values()) for r in results]
    collisions = [float(np.mean([a["collisions"] for a in r["last"].values()])) for r in results]
    optimal = [reached_optimum(r["greedy"], optimum) for r in results]
    return {
        **{k: ("x".join(map(str, v)) if isinstance(v, tuple) else v) for k, v in point.items()},
        "label": point_label(point, varied),
        "reward": spread(mean_reward),
        "worst_agent_reward": spread(worst_reward),
        "collisions": spread(collisions),
        "greedy_optimal": int(sum(optimal)),
        "seeds": len(results),
        "cpu_seconds": round(float(np.sum([r["cpu_seconds"] for r in results])), 1),
    }


def sweep_markdown(rows: list[dict], names: list[str], optimum: float) -> str:
    """The sweep's results, best mean reward first, as a markdown table."""
    head = [*names, "reward per agent", "of optimum", "worst agent", "collisions", "greedy optimal", "CPU s"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in sorted(rows, key=lambda r: -r["reward"]["mean"]):
        cells = [str(row[n]) for n in names] + [
            f"{row['reward']['mean']:.2f} ± {row['reward']['sd']:.2f}",
            f"{row['reward']['mean'] / optimum:.0%}",
            f"{row['worst_agent_reward']['mean']:.2f}",
            f"{row['collisions']['mean']:.2f}",
            f"{row['greedy_optimal']} of {row['seeds']}",
            f"{row['cpu_seconds']:.0f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_sweep(rows: list[dict], path: Path, *, title: str, optimum: float) -> Path:
    """The mean reward per agent of each point (best on top), the sd over seeds as error bars."""
    plt = pyplot()
    ordered = sorted(rows, key=lambda r: r["reward"]["mean"])
    fig, ax = plt.subplots(figsize=(8.0, 1.6 + 0.3 * len(ordered)))
    y = np.arange(len(ordered))
    ax.errorbar([r["reward"]["mean"] for r in ordered], y, xerr=[r["reward"]["sd"] for r in ordered],
                fmt="o", color="tab:blue", capsize=3)
    ax.set_yticks(y, [r["label"] for r in ordered], fontsize=7)
    ax.grid(axis="x", alpha=0.3)
    ax.axvline(optimum, color="k", linestyle="--", linewidth=1, label=f"optimum {optimum:g}")
    ax.axvline(optimum * GOAL_FRACTION, color="tab:green", linestyle=":", linewidth=1,
               label=f"goal {optimum * GOAL_FRACTION:.2f}")
    ax.set_xlabel("mean reward per agent over the last episodes (mean ± sd over seeds)")
    ax.set_title(title, fontsize=8)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def sweep(args: argparse.Namespace) -> int:
    """Run the grid, then write the table, CSV and plot."""
    check_run_options(args)
    base = learner_config(args.preset, args.algo)
    grid = parse_grid(args.grid, base)
    points = grid_points(grid)
    configs = [dataclasses.replace(base, **point) for point in points]
    args.observation = preset_observation(args.preset, args.algo, args.observation)
    env_config = paper_case(args.case, max_cycles=args.max_cycles, observation=args.observation)
    out = Path(args.out)
    specs = [
        [
            RunSpec(
                algorithm=args.algo,
                env_config=env_config,
                learner_config=config,
                seed=args.seed + s,
                episodes=args.episodes,
                out=out / f"point{i}" / f"seed{args.seed + s}",
                window=args.window,
            )
            for s in range(args.seeds)
        ]
        for i, config in enumerate(configs)
    ]
    flat = [s for runs in specs for s in runs]
    claim_folders(flat, root=out, outputs=("sweep.csv", "sweep.md", "sweep.json", "sweep.png"), force=args.force,
                  resume=args.resume)
    results = run_all(flat, jobs=args.jobs, progress=not args.quiet,
                      desc=f"sweep ({len(points)} points)", resume=args.resume)
    optimum, source = optimum_returns(env_config)
    names = list(grid)
    varied = [n for n in names if len(grid[n]) > 1]
    rows = [
        {"point": i, **summarise_point(point, results[i * args.seeds:(i + 1) * args.seeds], optimum, varied)}
        for i, point in enumerate(points)
    ]
    best = float(np.mean(optimum))
    title = (f"{args.algo} on case {args.case}, preset {args.preset}, observation {args.observation}, "
             f"{args.episodes} episodes, {args.seeds} seeds, last {args.window}")
    out.mkdir(parents=True, exist_ok=True)
    with atomic_file(out / "sweep.csv", "w") as f:
        writer = csv.writer(f)
        writer.writerow(["point", *names, "reward_mean", "reward_sd", "worst_agent_reward_mean",
                         "collisions_mean", "greedy_optimal", "seeds", "cpu_seconds"])
        for row in rows:
            writer.writerow([row["point"], *(row[n] for n in names), round(row["reward"]["mean"], 4),
                             round(row["reward"]["sd"], 4), round(row["worst_agent_reward"]["mean"], 4),
                             round(row["collisions"]["mean"], 4), row["greedy_optimal"], row["seeds"],
                             row["cpu_seconds"]])
    text = (f"# Sweep: {title}\n\nOptimum per agent {best:g} ({source}). Reward: mean over agents of each "
            f"run's mean over its last {args.window} episodes; mean ± sd over seeds.\n\n"
            + sweep_markdown(rows, names, best))
    write_text(out / "sweep.md", text)
    write_text(out / "sweep.json", json.dumps({"title": title, "optimum": optimum, "points": rows}, indent=1))
    plot_sweep(rows, out / "sweep.png", title=title, optimum=best)
    print(text)
    print(f"wrote {out / 'sweep.md'}, {out / 'sweep.csv'} and {out / 'sweep.png'}")
    return 0


def register(subparsers) -> None:
    """Add the ``sweep`` sub-command."""
    parser = subparsers.add_parser(
        "sweep",
        help="parameter study: a grid of learner settings over several seeds, with a table and a plot",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--algo", choices=("q", "dqn"), required=True, help="the trainer to tune")
    parser.add_argument("--case", type=int, choices=CASE_NUMBERS, default=CASE_NUMBERS[-1],
                        help=f"{case_help()} (default: %(default)s)")
    parser.add_argument("--grid", nargs="+", required=True, metavar="FIELD=V1,V2",
                        help="config fields and the values to try, e.g. alpha=0.001,0.01 gamma=0.9,0.99")
    add_run_options(parser, seeds=3, out="results/sweep")
    parser.set_defaults(func=sweep)
