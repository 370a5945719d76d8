"""The files ``warehouse-rl reproduce`` writes: per case a summary over seeds, Table IV, Figures 4 to 8.

A case summary (:func:`case_summary`, one entry of ``summary.json``) holds
every number of the tables for one case and trainer, per run and aggregated,
so that the tables and figures can be rebuilt from the run folders without
training again (:func:`tables_only`). A run of several presets also writes
the side-by-side table and figures of :mod:`warehouse_rl.experiments.comparison`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from warehouse_rl import determinism
from warehouse_rl.common import read_log
from warehouse_rl.experiments.analysis import (
    CASE_ALGORITHMS,
    REPORT_TABLE_IV,
    aggregate,
    greedy_markdown,
    last_window_means,
    optimum_returns,
    plot_cumulative,
    reached_optimum,
    report_case,
    table_iv_markdown,
)
from warehouse_rl.experiments.comparison import by_case, comparison_markdown, plot_side_by_side
from warehouse_rl.experiments.runner import RunSpec, finished_result
from warehouse_rl.files import write_text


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


def tables_only(specs: dict[tuple[int, str], list[RunSpec]]) -> list[dict]:
    """The case summaries of the runs already in their folders (``--tables-only``); a case without a
    complete run is left out."""
    found = {key: [(s, logged_result(s)) for s in runs] for key, runs in specs.items()}
    missing = [str(s.log) for pairs in found.values() for s, r in pairs if r is None]
    if missing:
        print(f"left out {len(missing)} run(s) without a complete log: {', '.join(missing)}")
    found = {key: [(s, r) for s, r in pairs if r is not None] for key, pairs in found.items()}
    found = {key: pairs for key, pairs in found.items() if pairs}
    if not found:
        root = Path(next(iter(specs.values()))[0].out).parents[1]
        raise FileNotFoundError(f"--tables-only: no complete run logs under {root}; run without it first")
    return [case_summary(*key, *map(list, zip(*pairs))) for key, pairs in found.items()]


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
        + f"\nMade on {determinism.describe()}.\n"
    )
    write_text(out / "table4.md", text)
    write_text(out / "summary.json", json.dumps({**header, "machine": determinism.machine(), "cases": summaries},
                                                indent=1))


def write_comparison(out: Path, summaries: dict[str, list[dict]], args: argparse.Namespace, seconds: float) -> None:
    """The side-by-side ``table4.md``, figures and ``summary.json`` of a several-preset run."""
    for (number, algorithm), ours in by_case(summaries).items():
        case = next(iter(ours.values()))
        n = len(case["agents"])
        report = REPORT_TABLE_IV.get(report_case(number, algorithm), {}).get("return", ())
        logs = {p: [read_log(run["log"]) for run in c["per_run"]] for p, c in ours.items()}
        title = (f"Case {number}: {n} agent{'s' * (n > 1)}, "
                 f"{'obstacles' if case['obstacles'] else 'no obstacles'}, {algorithm}")
        plot_side_by_side(logs, out / figure_name(number, algorithm), title=title, report=report,
                          window=args.window)
    runs = {run["log"]: run["cpu_seconds"] for cases in summaries.values() for c in cases for run in c["per_run"]}
    cpu = sum(runs.values()) if None not in runs.values() else None
    timing = f"{len(runs)} runs" + ("" if cpu is None else f", {cpu:.0f} CPU s in all")
    text = comparison_markdown(summaries, episodes=args.episodes, window=args.window)
    write_text(out / "table4.md", text + f"\n{timing}; this call took {seconds:.0f} s with {args.jobs} processes.\n"
               f"Made on {determinism.describe()}.\n")
    write_text(out / "summary.json", json.dumps({"presets": list(summaries), "episodes": args.episodes,
                                                 "window": args.window, "seconds": seconds,
                                                 "machine": determinism.machine(), "cases": summaries}, indent=1))
