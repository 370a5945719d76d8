"""Lifelong throughput of the planning baseline as the warehouse fills, beside greedy moves without waiting.

For every square random map size, obstacle density and robot count (powers of
two from 4 to 256; a count whose spawns and delivery points do not fit the
map's largest free region is skipped), five seeds: the map
``WarehouseConfig.random(size, size, robots, density, seed=s, tasks="lifelong",
wait_action=True, observation="channels", max_cycles=256)``, played once by
the lifelong planner and once by the naive comparison (every robot steps
towards its delivery point, never waits) through the parallel env with
``reset(seed=s)``. Throughput is the env's own: all robots' deliveries per
cycle, ``episode_summary()["throughput"]``; mean and sample standard deviation
over the seeds. Blocked moves of the planner (always 0) and CPU microseconds
per robot-step of the whole episode (env step included, ``time.process_time``)
are printed beside it, with the naive run's as the baseline of the same run,
and the planner's own microseconds per robot-step (its ``plan`` calls alone,
seed 0).

The figure plots the planner's mean throughput against the robot count, one
line per map size and density, the peak of each line marked.

Run: ``python benchmarks/lifelong_throughput.py [--quick] [--out FIGURE]``.
``--quick``: 16 x 16 at density 0.1, 4 and 8 robots, 2 seeds, 32 cycles.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

from warehouse_env import WarehouseConfig, parallel_env
from warehouse_env.planning import LifelongPlanner, first_priorities, play_lifelong

SIZES = (16, 32, 64)
DENSITIES = (0.1, 0.2)
ROBOTS = (4, 8, 16, 32, 64, 128, 256)
SEEDS = 5
MAX_CYCLES = 256
QUICK = {"sizes": (16,), "densities": (0.1,), "robots": (4, 8), "seeds": 2, "max_cycles": 32}
LIFELONG = {"tasks": "lifelong", "wait_action": True, "observation": "channels"}
COLUMNS = ("map", "density", "robots", "throughput", "sd", "greedy", "greedy sd", "x greedy", "blocked",
           "episode us/robot-step", "greedy episode us", "planner us")


def episode(config: WarehouseConfig, seed: int, policy: str) -> tuple[dict, float]:
    """The env's summary of one episode and its CPU seconds."""
    start = time.process_time()
    summary = play_lifelong(parallel_env(config), seed=seed, policy=policy)
    return summary, time.process_time() - start


def planner_cost(config: WarehouseConfig, seed: int) -> float:
    """CPU microseconds per robot-step of the planner alone, over one episode played through the env."""
    env = parallel_env(config)
    env.reset(seed=seed)
    world, seconds = env.world, 0.0
    planner, priorities = LifelongPlanner(world.layout.obstacles), first_priorities(config.n_robots)
    while env.agents:
        start = time.process_time()
        actions, priorities = planner.plan(world.positions, world.goals, priorities)
        seconds += time.process_time() - start
        env.step(dict(zip(env.agents, actions)))
    return 1e6 * seconds / (config.max_cycles * config.n_robots)


def measure(size: int, density: float, robots: int, seeds: int, max_cycles: int) -> dict | None:
    """One row: both policies over ``seeds`` maps; None when the robots do not fit the map."""
    runs = {"pibt": [], "greedy": []}
    for seed in range(seeds):
        try:
            config = WarehouseConfig.random(size, size, robots, density, seed=seed, max_cycles=max_cycles,
                                            **LIFELONG)
        except ValueError:
            return None
        for policy, found in runs.items():
            found.append(episode(config, seed, policy))
        if seed == 0:
            planner_us = planner_cost(config, seed)
    steps = max_cycles * robots
    row = {"map": f"{size}x{size}", "density": density, "robots": robots, "plan us": planner_us}
    for policy, found in runs.items():
        throughput = [summary["throughput"] for summary, _ in found]
        row[policy] = statistics.mean(throughput)
        row[f"{policy} sd"] = statistics.stdev(throughput) if len(throughput) > 1 else 0.0
        row[f"{policy} us"] = 1e6 * statistics.mean(seconds for _, seconds in found) / steps
    row["blocked"] = sum(sum(summary["collisions"].values()) for summary, _ in runs["pibt"])
    return row


def table(rows: list[dict]) -> list[str]:
    """The rows as a markdown table."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        ratio = f"{r['pibt'] / r['greedy']:.1f}x" if r["greedy"] > 0 else "-"
        cells = (r["map"], f"{r['density']:.1f}", r["robots"], f"{r['pibt']:.2f}", f"{r['pibt sd']:.2f}",
                 f"{r['greedy']:.2f}", f"{r['greedy sd']:.2f}", ratio, r["blocked"], f"{r['pibt us']:.0f}",
                 f"{r['greedy us']:.0f}", f"{r['plan us']:.0f}")
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return lines


def peaks(rows: list[dict]) -> dict[tuple[str, float], dict]:
    """The row of highest throughput of each map size and density."""
    best: dict[tuple[str, float], dict] = {}
    for r in rows:
        key = (r["map"], r["density"])
        if key not in best or r["pibt"] > best[key]["pibt"]:
            best[key] = r
    return best


def figure(rows: list[dict], out: Path) -> None:
    """Throughput against robots, one line per map size and density, each line's peak marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for (name, density), peak in peaks(rows).items():
        line = [r for r in rows if (r["map"], r["density"]) == (name, density)]
        drawn = ax.errorbar([r["robots"] for r in line], [r["pibt"] for r in line],
                            yerr=[r["pibt sd"] for r in line], marker="o", ms=3, capsize=2,
                            label=f"{name}, density {density:.1f}")
        ax.plot(peak["robots"], peak["pibt"], marker="*", ms=14, color=drawn[0].get_color(), mec="black")
    ax.plot([], [], ls="", marker="*", ms=10, color="grey", mec="black", label="peak")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("robots")
    ax.set_ylabel("deliveries per cycle (mean, sd over seeds)")
    ax.set_title(f"Lifelong throughput of the planning baseline ({rows[0]['cycles']} cycles)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="16x16 at density 0.1, 4 and 8 robots, 2 seeds, 32 cycles")
    parser.add_argument("--out", default="docs/figures/lifelong_throughput.png", help="the figure (default: %(default)s)")
    args = parser.parse_args(argv)
    grid = QUICK if args.quick else {"sizes": SIZES, "densities": DENSITIES, "robots": ROBOTS, "seeds": SEEDS,
                                     "max_cycles": MAX_CYCLES}
    print(f"lifelong throughput: {grid['seeds']} seeds, {grid['max_cycles']} cycles; "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()}", flush=True)
    rows = []
    for size in grid["sizes"]:
        for density in grid["densities"]:
            for robots in grid["robots"]:
                row = measure(size, density, robots, grid["seeds"], grid["max_cycles"])
                if row is None:
                    print(f"{size}x{size} density {density}: {robots} robots do not fit; skipped", file=sys.stderr)
                    continue
                row["cycles"] = grid["max_cycles"]
                rows.append(row)
    print("\n".join(table(rows)))
    for (name, density), peak in peaks(rows).items():
        print(f"peak {name} density {density:.1f}: {peak['pibt']:.2f} deliveries per cycle at {peak['robots']} robots")
    figure(rows, Path(args.out))
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
