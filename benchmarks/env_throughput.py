"""Random-action throughput of the warehouse env against a do-nothing floor, POGEMA and rware.

Measures agent-steps (one robot's action processed, resets included) per
CPU second of the stepping process, for three sizes: the report's 10x10 map with 4 robots
(``paper_case(5)``) and random solvable maps of 32x32 with 16 robots and 64x64
with 64 (``WarehouseConfig.random(..., density=0.1, seed=0)``). Our env is
driven through ``env()``, ``raw_env()`` and ``parallel_env()``; the AEC forms
and the do-nothing floor (``_peers/floors.py``: the PettingZoo protocol with
no world behind it) share one loop. POGEMA and rware run in their own virtual
environments (created on first use under ``.bench_venvs/``), through small
worker processes (``benchmarks/_peers/``) that answer requests in JSON.

Every measurement is repeated (``--repeats``, default 5), the repeats
interleaved case by case over all columns, and the median is reported, so
ratios come from figures taken side by side on the same (shared, noisy)
machine; CPU time rather than wall time keeps other processes' time out. The goals are
checked on those ratios and printed as PASS/FAIL.

Run: ``python benchmarks/env_throughput.py [--seconds S] [--quick] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import statistics
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from pettingzoo import AECEnv

import warehouse_env
from warehouse_env import WarehouseConfig, paper_case

if str(Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
from _peers.floors import CoreFloorAEC, DoNothingAEC  # noqa: E402
from _peers.steprate import action_rows, random_actions, timed_rate, versions  # noqa: E402
from _peers.venvs import PEERS, PeerWorker, peer_python  # noqa: E402

DENSITY = 0.1
"""Obstacle density of our random 32x32 and 64x64 maps."""
N_ACTIONS = 4

OURS = ("env", "raw_env", "parallel", "floor", "core-floor")
COLUMNS = OURS + ("pogema-pettingzoo", "pogema-native", "rware")


@dataclass(frozen=True)
class Case:
    """One size: our config and the closest config each peer offers."""

    name: str
    ours: WarehouseConfig
    ours_detail: str
    pogema: dict
    rware: dict


def cases() -> list[Case]:
    """The three sizes of the benchmark, smallest first."""
    rware_big = {
        "32x32x16": {"shelf_rows": 3, "column_height": 9, "shelf_columns": 11, "n_agents": 16,
                     "request_queue_size": 16},
        "64x64x64": {"shelf_rows": 7, "column_height": 8, "shelf_columns": 21, "n_agents": 64,
                     "request_queue_size": 64},
    }
    built = [Case("10x10x4", paper_case(5), "paper_case(5): 10x10, 4 obstacles, 4 robots",
                  {"size": 10, "num_agents": 4}, {"id": "rware-tiny-4ag-v2"})]
    for size, robots in ((32, 16), (64, 64)):
        name = f"{size}x{size}x{robots}"
        built.append(Case(
            name,
            WarehouseConfig.random(size, size, robots, density=DENSITY, seed=0),
            f"WarehouseConfig.random({size}, {size}, {robots}, density={DENSITY}, seed=0)",
            {"size": size, "num_agents": robots},
            {"id": "rware-tiny-4ag-v2", "overrides": rware_big[name]},
        ))
    return built


def aec_steps(env: AECEnv, actions: list[int], seed: int, chunk: int = 256):
    """Endless driver of the AEC loop: ``agent_iter``/``last``/``step``, None for finished agents.

    Counts only the non-None actions; resets when ``agents`` runs empty.
    """
    mask = len(actions) - 1
    k = 0
    env.reset(seed=seed)
    while True:
        for _ in env.agent_iter():
            _, _, terminated, truncated, _ = env.last()
            if terminated or truncated:
                env.step(None)
            else:
                env.step(actions[k & mask])
                k += 1
                if k % chunk == 0:
                    yield chunk
        env.reset()


def parallel_steps(env, rows: list[tuple[int, ...]], seed: int):
    """Endless driver of a parallel env: one action per live agent per step, counted as such."""
    mask = len(rows) - 1
    k = 0
    env.reset(seed=seed)
    while True:
        while env.agents:
            live = len(env.agents)
            env.step(dict(zip(env.agents, rows[k & mask])))
            k += 1
            yield live
        env.reset()


def warmup_for(seconds: float) -> float:
    """Untimed CPU seconds before a measurement of ``seconds``."""
    return min(0.25, seconds / 4)


def driver(column: str, config: WarehouseConfig, seed: int = 12345):
    """The endless stepping loop of one of our columns (env, raw_env, parallel, floor) on ``config``."""
    if column == "parallel":
        env = warehouse_env.parallel_env(config)
        return parallel_steps(env, action_rows(seed, N_ACTIONS, config.n_robots), seed)
    make = {"env": warehouse_env.env, "raw_env": warehouse_env.raw_env, "floor": DoNothingAEC,
            "core-floor": CoreFloorAEC}
    if column not in make:
        raise ValueError(f"unknown column {column!r}: choose one of {', '.join(OURS)}")
    return aec_steps(make[column](config), random_actions(seed, N_ACTIONS), seed)


def measure(column: str, config: WarehouseConfig, seconds: float, warmup: float = 0.1,
            seed: int = 12345) -> dict:
    """Time one of our columns on ``config``; the result dict of ``timed_rate``."""
    return timed_rate(driver(column, config, seed), seconds, warmup)


def collect(all_cases: list[Case], seconds: float, warmup: float, repeats: int, seed: int,
            peers: dict[str, Path]) -> dict:
    """Repeats of every measurement, interleaved case by case: ``{case: {column: [result, ...]}}``.

    Within a repeat, each case is measured on all columns (ours, then the
    peers) before the next case, so the columns of one case are timed side
    by side.
    """
    from tqdm import tqdm  # the train extra; not needed by the smoke test

    runs: dict = {c.name: {} for c in all_cases}
    total = repeats * len(all_cases) * (len(OURS) + sum(len(PEERS[p]["columns"]) for p in peers))
    with contextlib.ExitStack() as stack:
        workers = []
        for name, python in peers.items():
            workers.append(PeerWorker(name, python, stack.enter_context(tempfile.TemporaryFile(mode="w+"))))
            stack.callback(workers[-1].close)
        bar = stack.enter_context(tqdm(total=total, desc="measurements", file=sys.stderr))
        for _ in range(repeats):
            for case in all_cases:
                results = []
                for column in OURS:
                    results.append({**measure(column, case.ours, seconds, warmup, seed), "column": column})
                    bar.update()
                for worker in workers:
                    results += worker.measure(case, seconds, warmup, seed)
                    bar.update(len(PEERS[worker.name]["columns"]))
                for result in results:
                    runs[case.name].setdefault(result["column"], []).append(result)
    return runs


def summarise(runs: dict) -> dict:
    """Median rate (and min, max, wall-clock median, all runs) of each case and column."""
    table = {}
    for case, columns in runs.items():
        table[case] = {}
        for column, results in columns.items():
            rates = [r["rate"] for r in results]
            table[case][column] = {"median": statistics.median(rates), "min": min(rates), "max": max(rates),
                                   "wall_median": statistics.median(r["wall_rate"] for r in results),
                                   "runs": results, "detail": results[0].get("detail", "")}
    return table


def goals(table: dict) -> list[dict]:
    """The project's speed goals, computed on the median rates; None where a peer was skipped."""
    def rate(case, column):
        return table[case].get(column, {}).get("median")

    def ratio(a, b):
        return None if a is None or b is None else a / b

    checks = [
        ("env() / pogema-pettingzoo at 10x10x4", ratio(rate("10x10x4", "env"), rate("10x10x4", "pogema-pettingzoo")),
         ">=", 8.0),
        ("env() / rware at 10x10x4", ratio(rate("10x10x4", "env"), rate("10x10x4", "rware")), ">=", 15.0),
    ]
    for case in table:
        checks.append((f"raw_env / floor at {case}", ratio(rate(case, "raw_env"), rate(case, "floor")), ">=", 0.7))
        checks.append((f"raw_env / core-floor at {case}", ratio(rate(case, "raw_env"), rate(case, "core-floor")),
                       ">=", 0.7))
    checks.append(("env() cost per agent-step 64x64x64 / 10x10x4",
                   ratio(rate("10x10x4", "env"), rate("64x64x64", "env")), "<=", 1.5))
    out = []
    for name, value, op, target in checks:
        if value is None:
            verdict = "not measured"
        else:
            verdict = "PASS" if (value >= target if op == ">=" else value <= target) else "FAIL"
        out.append({"goal": name, "value": value, "target": f"{op} {target}", "verdict": verdict})
    return out


def machine() -> dict:
    """Where the figures come from: CPU model, cores, Python, our packages, load average at the start."""
    model = "unknown"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version(),
            "packages": versions("warehouse-env", "pettingzoo", "gymnasium", "numpy"),
            "loadavg_at_start": os.getloadavg()}


def report(table: dict, checks: list[dict], all_cases: list[Case], settings: dict, host: dict) -> str:
    """The printed table: rates, ratios to the floor, goals, configs."""
    lines = [f"machine: {host['cpu']}, {host['cores']} cores, Python {host['python']}, "
             f"load average at start {host['loadavg_at_start'][0]:.2f}",
             f"ours: {host['packages']}",
             f"settings: {settings['seconds']} CPU s per measurement after {settings['warmup']} s warm-up, "
             f"median of {settings['repeats']} interleaved repeats, seed {settings['seed']}", "",
             "agent-steps per CPU second of the stepping process (median)"]
    width = 19
    lines.append("config".ljust(10) + "".join(c.rjust(width) for c in COLUMNS))
    for case in table:
        cells = table[case]
        lines.append(case.ljust(10) + "".join(
            (f"{cells[c]['median']:,.0f}" if c in cells else "-").rjust(width) for c in COLUMNS))
    lines += ["", "ratio to the do-nothing floor and to the core floor (same loop)"]
    pairs = [(c, f) for f in ("floor", "core-floor") for c in OURS[:3]]
    lines.append("config".ljust(10) + "".join(f"{c}/{f}".rjust(width) for c, f in pairs))
    for case in table:
        cells = table[case]
        lines.append(case.ljust(10) + "".join(
            f"{cells[c]['median'] / cells[f]['median']:.2f}x".rjust(width) for c, f in pairs))
    lines += ["", "goals"]
    for g in checks:
        value = "-" if g["value"] is None else f"{g['value']:.2f}x"
        lines.append(f"  {g['verdict']:<12} {g['goal']:<48} {value:>8}  (goal {g['target']}x)")
    lines += ["", "configs"]
    for case in all_cases:
        cells = table[case.name]
        lines.append(f"  {case.name}: ours {case.ours_detail}")
        for c in ("pogema-pettingzoo", "rware"):
            if c in cells:
                lines.append(f"  {' ' * len(case.name)}  {c.split('-')[0]} {cells[c]['detail']}")
    return "\n".join(lines)


def profile(column: str, all_cases: list[Case], seconds: float, seed: int, top: int = 14) -> str:
    """cProfile of one of our columns on every case: the functions with the most own time."""
    import cProfile
    import io
    import pstats

    out = io.StringIO()
    for case in all_cases:
        steps = driver(column, case.ours, seed)
        profiler = cProfile.Profile()
        profiler.enable()
        result = timed_rate(steps, seconds, warmup_for(seconds))
        profiler.disable()
        out.write(f"\n{column} on {case.name} ({result['rate']:,.0f} agent-steps per CPU second under the profiler)\n")
        pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def main(argv: list[str] | None = None) -> None:
    """Command line: measure, print the table and the goals, optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=0.5,
                        help="timed CPU seconds per measurement (default 0.5)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="interleaved repeats; the median is reported (default 5)")
    parser.add_argument("--quick", action="store_true", help="a fast check: 0.2 s per measurement, 1 repeat")
    parser.add_argument("--seed", type=int, default=12345, help="seed of the actions and resets (default 12345)")
    parser.add_argument("--skip-peers", action="store_true", help="measure only our env and the floor")
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write the results as JSON here")
    parser.add_argument("--profile", choices=OURS, metavar="COLUMN",
                        help=f"instead of the table, cProfile one of our columns ({', '.join(OURS)}) on each config")
    args = parser.parse_args(argv)
    if args.quick:
        args.seconds, args.repeats = 0.2, 1
    if args.seconds <= 0 or args.repeats < 1:
        parser.error("--seconds must be > 0 and --repeats >= 1")
    warmup = warmup_for(args.seconds)
    settings = {"seconds": args.seconds, "warmup": warmup, "repeats": args.repeats, "seed": args.seed,
                "density": DENSITY}
    all_cases = cases()
    if args.profile:
        print(profile(args.profile, all_cases, args.seconds, args.seed))
        return
    host = machine()
    peers = {} if args.skip_peers else {name: peer_python(name) for name in PEERS}
    table = summarise(collect(all_cases, args.seconds, warmup, args.repeats, args.seed, peers))
    checks = goals(table)
    print(report(table, checks, all_cases, settings, host))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"machine": host, "settings": settings, "rates": table, "goals": checks},
                                        indent=2))
        print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
