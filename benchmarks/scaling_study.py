"""Scaling study of the report's headline claim: DQN converges faster than Q-learning as the system grows.

For every grid size (cells a side) and robot count, each trainer learns on an
obstacle-free square grid whose robots start on the border and deliver to the
cell opposite through the centre: the four corners first (as in the report,
robot_0 top-left, robot_1 top-right, robot_2 bottom-left, robot_3
bottom-right), then the middles of the top, bottom, left and right edges for
robots 5 to 8. The measure is the episode at which the trailing mean (over
``--window`` episodes) of the training reward per robot first reaches 95% of
the optimum per robot (the mean over robots of the single-robot shortest-path
optimum, ``10 - 0.1 * (L - 1)``), capped at ``--cap`` training episodes; a run
that does not get there by the cap counts as "not reached". A run stops
training at the first check (every 25 episodes) after it got there. The median over
seeds is reported (not reached if most seeds do not reach it, with the highest
trailing mean the seeds that missed got to, beside the target).

Both trainers use the same named preset (``--preset``, default ``tuned``),
each with the observation mode the preset trains it on (``tuned``: the
``"local"`` window for Q-learning, the one-hot ``"channels"`` planes for DQN)
unless ``--observation ALGO=MODE`` names another (``q=paper``: the report's
grid, on which the claim is about a Q-table that grows with the system).

Run: ``python benchmarks/scaling_study.py [--quick] [--out DIR] [--jobs 2] [--resume | --force]``.
``--quick``: grids 10 and 16, 1, 2 and 4 robots, one seed, a cap of 300 episodes.
Writes ``scaling.md``, ``scaling.csv`` and ``scaling.png`` to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import statistics
import textwrap
import time
from pathlib import Path

from warehouse_env.config import OBSERVATION_MODES, WarehouseConfig
from warehouse_rl.commands.options import parse_int_list
from warehouse_rl.common import read_log
from warehouse_rl.experiments.analysis import best_trailing_mean, episodes_to_reach, optimum_returns, pyplot
from warehouse_rl.experiments.pool import run_all
from warehouse_rl.experiments.presets import learner_config, preset_observation
from warehouse_rl.experiments.runner import RunSpec, claim_folders
from warehouse_rl.experiments.runs import Stopped
from warehouse_rl.files import atomic_file, save_figure, write_text

TARGET = 0.95
"""Share of the optimum the trailing mean reward per robot has to reach."""

MAX_ROBOTS = 8


def opposite_layout(size: int, n_robots: int, **fields) -> WarehouseConfig:
    """An obstacle-free ``size`` x ``size`` grid, robots on the border delivering through the centre.

    Corners first (top-left, top-right, bottom-left, bottom-right), then the
    middles of the top, bottom, left and right edges; each robot's delivery
    point is its spawn mirrored through the centre of the grid.
    """
    if not 1 <= n_robots <= MAX_ROBOTS:
        raise ValueError(f"opposite_layout places 1 to {MAX_ROBOTS} robots, got {n_robots}")
    if size < 3:
        raise ValueError(f"the grid needs at least 3 cells a side for this layout, got {size}")
    last, mid = size - 1, size // 2
    spawns = [(0, 0), (0, last), (last, 0), (last, last), (0, mid), (last, mid), (mid, 0), (mid, last)]
    spawns = spawns[:n_robots]
    goals = [(last - r, last - c) for r, c in spawns]
    return WarehouseConfig(rows=size, cols=size, obstacles=(), spawns=spawns, goals=goals, **fields)


def parse_observations(entries: list[str], algorithms: list[str]) -> dict[str, str]:
    """``["q=paper", ...]`` as ``{"q": "paper"}``; a clear error for anything else."""
    chosen = {}
    for entry in entries:
        algorithm, _, mode = entry.partition("=")
        if algorithm not in algorithms or mode not in OBSERVATION_MODES:
            raise SystemExit(f"--observation takes ALGO=MODE with ALGO one of {', '.join(algorithms)} and MODE one "
                             f"of {', '.join(OBSERVATION_MODES)}, got {entry!r}")
        chosen[algorithm] = mode
    return chosen


def median_or_none(values: list[int | None]) -> float | None:
    """Median of the episodes to the target, a run that never reached it counting as infinitely many."""
    ordered = sorted(float("inf") if v is None else v for v in values)
    median = statistics.median(ordered)
    return None if median == float("inf") else float(median)


def plot(rows: list[dict], path: Path, *, cap: int, title: str) -> Path:
    """Episodes to 95% of the optimum against robots, one line per trainer and grid; misses at the cap."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    grids = sorted({r["grid"] for r in rows})
    colours = dict(zip(grids, ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")))
    for algorithm, style in (("q", "--"), ("dqn", "-")):
        for grid in grids:
            points = sorted((r["robots"], r["median"]) for r in rows if r["grid"] == grid and r["algorithm"] == algorithm)
            if not points:
                continue
            x = [p[0] for p in points]
            y = [cap * 1.05 if p[1] is None else p[1] for p in points]
            ax.plot(x, y, style, color=colours[grid], label=f"{algorithm}, {grid}x{grid}")
            misses = [(xi, yi) for xi, yi, p in zip(x, y, points) if p[1] is None]
            if misses:
                ax.plot(*zip(*misses), "x", color=colours[grid], markersize=8)
            ax.plot([xi for xi, p in zip(x, points) if p[1] is not None],
                    [yi for yi, p in zip(y, points) if p[1] is not None], "o", color=colours[grid], markersize=4)
    ax.axhline(cap, color="grey", linestyle=":", linewidth=1)
    ax.text(ax.get_xlim()[1], cap, f"cap {cap} (x: not reached) ", fontsize=7, va="bottom", ha="right")
    ax.set_xscale("log", base=2)
    counts = sorted({r["robots"] for r in rows})
    ax.set_xticks(counts, [str(n) for n in counts])
    ax.set_ylim(0, cap * 1.15)
    ax.set_xlabel("robots")
    ax.set_ylabel(f"episodes to {TARGET:.0%} of the optimum")
    ax.set_title(textwrap.fill(title, 80), fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return path


def markdown(rows: list[dict], cap: int) -> str:
    """One line per grid and robot count, Q-learning beside DQN; where most seeds miss the target, the
    highest trailing mean the seeds that missed it reached, beside the target."""
    def cell(row):
        if row is None:
            return "-"
        reached = sum(v is not None for v in row["episodes"])
        if row["median"] is not None:
            return f"{row['median']:.0f} ({reached} of {len(row['episodes'])} seeds)"
        missed = max(b for b, e in zip(row["best"], row["episodes"]) if e is None)
        others = len(row["episodes"]) - reached
        label = "best" if not reached else "the other at best" if others == 1 else "the others at best"
        return (f"not reached (> {cap}) ({reached} of {len(row['episodes'])} seeds; "
                f"{label} {missed:.2f} of {TARGET * row['optimum']:.2f})")

    keyed = {(r["grid"], r["robots"], r["algorithm"]): r for r in rows}
    lines = ["| grid | robots | optimum per robot | Q-learning | DQN |", "|---|---|---|---|---|"]
    for grid, robots in sorted({(r["grid"], r["robots"]) for r in rows}):
        any_row = keyed.get((grid, robots, "q")) or keyed[grid, robots, "dqn"]
        lines.append(f"| {grid}x{grid} | {robots} | {any_row['optimum']:.2f} "
                     f"| {cell(keyed.get((grid, robots, 'q')))} | {cell(keyed.get((grid, robots, 'dqn')))} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grids", default="10,16,24", help="cells a side, comma-separated (default: %(default)s)")
    parser.add_argument("--robots", default="1,2,4,8", help="robot counts, comma-separated (default: %(default)s)")
    parser.add_argument("--algos", default="q,dqn", help="trainers, comma-separated (default: %(default)s)")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per point (default: %(default)s)")
    parser.add_argument("--cap", type=int, default=1000, help="training episodes per run (default: %(default)s)")
    parser.add_argument("--window", type=int, default=20, help="trailing mean window (default: %(default)s)")
    parser.add_argument("--max-cycles", type=int, default=WarehouseConfig().max_cycles,
                        help="cycles after which an episode is truncated (default: %(default)s)")
    parser.add_argument("--preset", choices=("paper", "tuned"), default="tuned", help="learner settings")
    parser.add_argument("--observation", nargs="+", default=[], metavar="ALGO=MODE",
                        help="an observation mode for a trainer instead of the preset's, e.g. q=paper (the report's "
                             "grid, on which a Q-table is keyed by every robot's position)")
    parser.add_argument("--jobs", type=int, default=2, help="parallel processes (default: %(default)s)")
    parser.add_argument("--out", default="results/scaling", help="output folder (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="grids 10,16; robots 1,2,4; 1 seed; cap 300")
    parser.add_argument("--resume", action="store_true",
                        help="continue an earlier call with the same --out and settings: finished runs are kept, "
                             "unfinished ones go on from their last checkpoint")
    parser.add_argument("--force", action="store_true", help="replace the runs and tables already in --out")
    args = parser.parse_args(argv)
    if args.quick:
        args.grids, args.robots, args.seeds, args.cap = "10,16", "1,2,4", 1, 300
    grids = parse_int_list(args.grids, "grids")
    robots = parse_int_list(args.robots, "robots")
    algorithms = [a.strip() for a in args.algos.split(",") if a.strip()]
    if not set(algorithms) <= {"q", "dqn"} or not algorithms:
        raise SystemExit(f"--algos takes q and/or dqn, got {args.algos!r}")
    if min(args.seeds, args.cap, args.window, args.max_cycles) < 1:
        raise SystemExit("--seeds, --cap, --window and --max-cycles must be at least 1")
    layouts = {(g, n): opposite_layout(g, n, max_cycles=args.max_cycles) for g in grids for n in robots}
    configs = {a: learner_config(args.preset, a) for a in algorithms}
    chosen = parse_observations(args.observation, algorithms)
    observations = {a: preset_observation(args.preset, a, chosen.get(a)) for a in algorithms}
    out = Path(args.out)
    points = [(g, n, a) for g in grids for n in robots for a in algorithms]
    targets = {key: TARGET * statistics.mean(optimum_returns(config, planner=False)[0])
               for key, config in layouts.items()}
    specs = {
        p: [RunSpec(algorithm=p[2], env_config=dataclasses.replace(layouts[p[:2]], observation=observations[p[2]]),
                    learner_config=configs[p[2]], seed=s,
                    episodes=args.cap, out=out / f"{p[0]}x{p[0]}-{p[1]}robots-{p[2]}" / f"seed{s}",
                    window=args.window, stop_at=targets[p[:2]])
            for s in range(args.seeds)]
        for p in points
    }
    start = time.perf_counter()
    flat = [s for p in points for s in specs[p]]
    try:
        claim_folders(flat, root=out, outputs=("scaling.csv", "scaling.md", "scaling.png"), force=args.force,
                      resume=args.resume)
    except ValueError as err:
        raise SystemExit(f"scaling_study: error: {err}") from None
    try:
        run_all(flat, jobs=args.jobs, desc="scaling study", resume=args.resume)
    except Stopped:  # run_all has said what it saved and how to go on
        return 130
    seconds = time.perf_counter() - start
    rows = []
    for grid, n, algorithm in points:
        target = targets[grid, n]
        logs = [read_log(s.log) for s in specs[grid, n, algorithm]]
        reached = [episodes_to_reach(log, target, args.window) for log in logs]
        rows.append({"grid": grid, "robots": n, "algorithm": algorithm, "optimum": target / TARGET,
                     "episodes": reached, "median": median_or_none(reached),
                     "best": [best_trailing_mean(log, args.window) for log in logs]})
    with atomic_file(out / "scaling.csv", "w") as f:
        writer = csv.writer(f)
        writer.writerow(["grid", "robots", "algorithm", "optimum_per_robot", "median_episodes", "episodes_per_seed",
                         "best_mean_per_seed"])
        for r in rows:
            per_seed = ";".join("none" if v is None else str(v) for v in r["episodes"])
            best = ";".join(f"{v:.2f}" for v in r["best"])
            writer.writerow([r["grid"], r["robots"], r["algorithm"], round(r["optimum"], 3), r["median"], per_seed,
                             best])
    seen = ", ".join(f"{a} on {observations[a]}" for a in algorithms)
    title = (f"episodes to {TARGET:.0%} of the optimum (trailing {args.window}), preset {args.preset} ({seen}), "
             f"{args.seeds} seed(s), cap {args.cap}, {args.max_cycles} cycles")
    table = markdown(rows, args.cap)
    write_text(out / "scaling.md", f"# Scaling study: {title}\n\n{table}")
    plot(rows, out / "scaling.png", cap=args.cap, title=title)
    print(table)
    print(f"{len(points) * args.seeds} runs in {seconds:.0f} s with {args.jobs} jobs; wrote {out}/scaling.md, "
          f"scaling.csv, scaling.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
