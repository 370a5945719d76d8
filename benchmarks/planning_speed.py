"""Planning time of the exact planner on the report's five presets and on random maps of growing size.

For each map: the sum-of-shortest-paths bound, the exact planner's answer
(proven optimal, or not proven when the node budget runs out, with the best
upper bound it proved), nodes expanded,
seconds and nodes per second, the env's replay of the plan (return and
collisions, to show the claim holds), and the prioritised plan's return and
time beside it, with the best return as a fraction of the bound.

Random maps: ``WarehouseConfig.random(size, size, robots, 0.2, seed=s)``, the
default ``max_cycles=500`` and parked finished robots. Times are CPU seconds of
this process (``time.process_time``: the machine is shared, and wall time would
count the other processes too); they depend on the machine, nodes do not.

``--memory`` measures instead the peak memory (``tracemalloc``) of one search
that uses its whole budget, per node expanded.

Run: ``python benchmarks/planning_speed.py [--max-nodes N] [--seeds K] [--quick] [--json PATH] [--memory]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

from tqdm import tqdm

import warehouse_env
from warehouse_env import WarehouseConfig, paper_case
from warehouse_env.planning import feasible_plan, optimal_plan, replay, upper_bound

DENSITY = 0.2
"""Obstacle density of the random maps."""
SIZES = ((6, 3), (6, 6), (8, 4), (8, 8), (10, 6), (10, 12), (12, 8), (16, 12), (20, 16))
"""(side, robots) of the random maps, in growing size and crowding."""
QUICK_SIZES = SIZES[:4]
MEMORY_MAP = (10, 10, 12)
"""(rows, cols, robots) of the map ``--memory`` measures (seed 1: the search uses its whole budget)."""
COLUMNS = (
    "map", "robots", "bound", "best return", "kind", "proven max", "best/bound", "nodes", "CPU s", "nodes/s",
    "replay", "collisions", "feasible", "feasible CPU s",
)


def measure(name: str, config: WarehouseConfig, max_nodes: int) -> dict:
    """Plan ``config`` exactly and by prioritised planning; replay the exact plan through the env."""
    bound = upper_bound(config).total_return
    start = time.process_time()
    plan = optimal_plan(config, max_nodes=max_nodes)
    seconds = time.process_time() - start
    metrics = replay(warehouse_env.env(config), plan)
    start = time.process_time()
    feasible = feasible_plan(config).total_return
    feasible_seconds = time.process_time() - start
    return {
        "map": name,
        "robots": config.n_robots,
        "bound": bound,
        "best return": plan.total_return,
        "kind": plan.kind,
        "proven max": plan.bound,
        "best/bound": plan.total_return / bound if bound > 0 else float("nan"),
        "nodes": plan.nodes,
        "CPU s": seconds,
        "nodes/s": plan.nodes / seconds if seconds > 0 else float("nan"),
        "replay": metrics["total_return"],
        "collisions": sum(metrics["collisions"].values()),
        "feasible": feasible,
        "feasible CPU s": feasible_seconds,
    }


def memory(max_nodes: int) -> dict:
    """Peak memory (``tracemalloc``) of one exact search that uses its whole budget."""
    import tracemalloc

    config = WarehouseConfig.random(*MEMORY_MAP, DENSITY, seed=1)
    tracemalloc.start()
    nodes = optimal_plan(config, max_nodes=max_nodes).nodes
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return {"nodes": nodes, "peak MB": peak / 2**20, "KB per node": peak / 1024 / nodes}


def cases(seeds: int, sizes) -> list[tuple[str, WarehouseConfig]]:
    """The presets, then ``seeds`` random maps of every size."""
    maps = [(f"paper case {k}", paper_case(k)) for k in range(1, 6)]
    for side, robots in sizes:
        for seed in range(seeds):
            config = WarehouseConfig.random(side, side, robots, DENSITY, seed=seed)
            maps.append((f"random {side}x{side}, {robots} robots, seed {seed}", config))
    return maps


def cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 10 else f"{value:.2f}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def table(rows: list[dict]) -> str:
    """A Markdown table of the rows."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(cell(row[c]) for c in COLUMNS) + " |" for row in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-nodes", type=int, default=200_000, help="node budget of each exact search")
    parser.add_argument("--seeds", type=int, default=2, help="random maps per size")
    parser.add_argument("--quick", action="store_true", help="only the four smallest random sizes")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    parser.add_argument("--memory", action="store_true", help="only measure the peak memory of one search")
    args = parser.parse_args(argv)
    command = "python benchmarks/planning_speed.py " + " ".join(sys.argv[1:] if argv is None else argv)
    print(f"command: {command.strip()}")
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"node budget: {args.max_nodes}; random maps: density {DENSITY}, max_cycles 500, finished=park")
    if args.memory:
        rows, cols, robots = MEMORY_MAP
        result = memory(args.max_nodes)
        print(
            f"random {rows}x{cols}, {robots} robots, seed 1: {result['nodes']} nodes, peak "
            f"{result['peak MB']:.0f} MB, {result['KB per node']:.2f} KB per node (tracemalloc)"
        )
        return 0
    rows = []
    maps = cases(args.seeds, QUICK_SIZES if args.quick else SIZES)
    for name, config in tqdm(maps, desc="planning", file=sys.stderr):
        rows.append(measure(name, config, args.max_nodes))
    print(table(rows))
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
