"""Results of training runs: last-window means per agent, spread over seeds, the optimum, Table IV, figures.

Everything here works on plain data: the rows of ``episodes.csv``
(:func:`warehouse_rl.common.read_log`) and the JSON-ready summaries built from
them, so a table or a figure can be rebuilt from files without training again.
matplotlib is imported lazily (Agg backend) by the plotting functions only.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from warehouse_env.config import WarehouseConfig
from warehouse_env.core import shortest_distances
from warehouse_env.planning import optimal_plan
from warehouse_env.report import CASES, same_warehouse
from warehouse_rl.files import save_figure

METRICS = ("return", "moves", "collisions")
"""The per-agent metrics of Table IV, named as the columns of ``episodes.csv``."""

METRIC_TITLES = {"return": "reward", "moves": "moves", "collisions": "collisions"}
"""How the report's Table IV names each metric (it says "steps" for moves)."""

CASE_ALGORITHMS = {k: case.trainer for k, case in CASES.items()}
"""The trainer of each of the report's cases (Table III, from :data:`warehouse_env.report.CASES`)."""

SAME_WAREHOUSE = {k: other for k in CASES if (other := same_warehouse(k)) is not None}
"""Cases 2 and 3 are the same warehouse (2 robots, 4 obstacles) with different trainers."""

REPORT_TABLE_IV: dict[int, dict[str, tuple[float, ...]]] = {k: dict(case.table_iv) for k, case in CASES.items()}
"""The report's Table IV (from :data:`warehouse_env.report.CASES`): per case, per agent (agent 1 first),
the means over the last 100 of 1000 episodes of reward, steps and collisions."""


def report_case(case: int, algorithm: str) -> int | None:
    """The report's case whose Table IV row fits ``algorithm`` on ``case``'s warehouse, if any."""
    for candidate in (case, SAME_WAREHOUSE.get(case)):
        if candidate is not None and CASE_ALGORITHMS.get(candidate) == algorithm:
            return candidate
    return None


def last_window_means(rows: Sequence[Mapping], window: int = 100) -> dict[str, dict[str, float]]:
    """Per agent, the mean of each of :data:`METRICS` over the last ``window`` episodes of a log.

    ``rows`` are the rows of one run's ``episodes.csv``. A log shorter than
    ``window`` episodes is averaged over all its episodes. Agents keep the
    order in which they first appear in the log.
    """
    if window < 1:
        raise ValueError(f"window must be at least 1 episode, got {window}")
    if not rows:
        raise ValueError("the episode log is empty: train for at least one episode first")
    last = max(int(row["episode"]) for row in rows)
    first = last - window + 1
    sums: dict[str, dict[str, list[float]]] = {}
    for row in rows:
        per_agent = sums.setdefault(row["agent"], {m: [] for m in METRICS})
        if int(row["episode"]) >= first:
            for metric in METRICS:
                per_agent[metric].append(float(row[metric]))
    return {agent: {m: float(np.mean(v)) if v else math.nan for m, v in values.items()}
            for agent, values in sums.items()}


def spread(values: Sequence[float]) -> dict[str, float]:
    """Mean and sample standard deviation (0 for a single value) of numbers, e.g. over seeds."""
    data = np.asarray(values, dtype=float)
    if data.size == 0:
        raise ValueError("spread of no values: give at least one run")
    sd = float(data.std(ddof=1)) if data.size > 1 else 0.0
    return {"mean": float(data.mean()), "sd": sd, "n": int(data.size)}


def aggregate(per_run: Sequence[Mapping[str, Mapping[str, float]]]) -> dict[str, dict[str, dict[str, float]]]:
    """Combine per-run ``{agent: {metric: value}}`` into ``{agent: {metric: spread}}`` over the runs.

    Every run must report the same agents.
    """
    if not per_run:
        raise ValueError("nothing to aggregate: give at least one run")
    agents = list(per_run[0])
    for k, run in enumerate(per_run):
        if list(run) != agents:
            raise ValueError(f"run {k} reports agents {list(run)}, the first run {agents}")
    metrics = list(per_run[0][agents[0]])
    return {a: {m: spread([run[a][m] for run in per_run]) for m in metrics} for a in agents}


def optimum_returns(config: WarehouseConfig, *, planner: bool = True) -> tuple[list[float], str]:
    """The best return of every robot, and where it comes from.

    Uses the exact joint planner (``warehouse_env.planning.optimal_plan``,
    each robot's return in the plan of the best joint return) when ``planner``
    is set; otherwise each robot's
    single-robot shortest path of L moves, ``reward_delivered + reward_move *
    (L - 1) + reward_closer * L``: an upper bound that is exact whenever the
    robots need not wait for or detour around each other (8.3 per robot on the
    report's map).
    """
    if planner:
        plan = optimal_plan(config)
        source = "planner" if plan.optimal else f"planner ({plan.kind}, not proven optimal)"
        return [float(plan.returns[a]) for a in config.agents], source
    mask = config.obstacle_mask()
    best = []
    for spawn, goal in zip(config.spawns, config.goals):
        moves = int(shortest_distances(mask, goal)[spawn])
        best.append(config.reward_delivered + config.reward_move * (moves - 1) + config.reward_closer * moves)
    return best, "shortest paths"


def reached_optimum(rows: Sequence[Mapping], optimum: Sequence[float], tol: float = 1e-6) -> bool:
    """Whether one evaluation episode (one row per agent) is optimal: every agent delivered,
    earned its optimum and never collided."""
    if len(rows) != len(optimum):
        raise ValueError(f"{len(rows)} agent rows but {len(optimum)} optimum values")
    return all(
        int(row["delivered"]) == 1 and float(row["collisions"]) == 0 and float(row["return"]) >= best - tol
        for row, best in zip(rows, optimum)
    )


def cumulative_returns(rows: Sequence[Mapping]) -> dict[str, np.ndarray]:
    """Per agent, the cumulative return after each episode of a log (the report's Figures 4 to 8)."""
    per_agent: dict[str, list[tuple[int, float]]] = {}
    for row in rows:
        per_agent.setdefault(row["agent"], []).append((int(row["episode"]), float(row["return"])))
    return {a: np.cumsum([r for _, r in sorted(v)]) for a, v in per_agent.items()}


def moving_mean(values: Sequence[float], window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start)."""
    data = np.asarray(values, dtype=float)
    sums = np.cumsum(np.concatenate([[0.0], data]))
    idx = np.arange(1, data.size + 1)
    lo = np.maximum(idx - window, 0)
    return (sums[idx] - sums[lo]) / (idx - lo)


def trailing_means(rows: Sequence[Mapping], window: int = 20) -> tuple[list[int], np.ndarray]:
    """The episodes of a log and, at each, the trailing ``window``-episode mean of the reward per agent."""
    per_episode: dict[int, list[float]] = {}
    for row in rows:
        per_episode.setdefault(int(row["episode"]), []).append(float(row["return"]))
    episodes = sorted(per_episode)
    return episodes, moving_mean([np.mean(per_episode[e]) for e in episodes], window)


def episodes_to_reach(rows: Sequence[Mapping], target: float, window: int = 20) -> int | None:
    """First episode at which the trailing ``window``-episode mean of the reward per
    agent reaches ``target``; None if it never does in the log."""
    episodes, smooth = trailing_means(rows, window)
    hits = np.flatnonzero(smooth >= target)
    return int(episodes[hits[0]]) if hits.size else None


def best_trailing_mean(rows: Sequence[Mapping], window: int = 20) -> float:
    """The highest trailing ``window``-episode mean of the reward per agent in a log."""
    return float(np.max(trailing_means(rows, window)[1]))


def _fmt(value: float, digits: int = 2) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _fmt_spread(s: Mapping[str, float], digits: int = 2) -> str:
    if s["n"] > 1:
        return f"{_fmt(s['mean'], digits)} ± {_fmt(s['sd'], digits)}"
    return _fmt(s["mean"], digits)


def table_iv_markdown(cases: Sequence[Mapping]) -> str:
    """Our Table IV beside the report's, as a markdown table.

    ``cases`` are case summaries (as ``warehouse-rl reproduce`` writes them to
    ``summary.json``), each with ``case``, ``algorithm``, ``agents``,
    ``optimum`` (one value per agent) and ``last`` (``{agent: {metric:
    spread}}`` over seeds). Ours is the mean ± sample sd over seeds; "of
    optimum" is our mean reward divided by the optimum. The report's column
    is filled where the report ran that trainer on that warehouse
    (:func:`report_case`; Q-learning on case 3's warehouse is the report's
    case 2, DQN on case 2's its case 3).
    """
    head = ["case", "trainer", "runs", "agent", "optimum"]
    for metric in METRICS:
        title = METRIC_TITLES[metric]
        head += [f"{title}: ours", f"{title}: report"]
        if metric == "return":
            head.append("of optimum")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for summary in cases:
        case = int(summary["case"])
        theirs_case = report_case(case, summary["algorithm"])
        report = REPORT_TABLE_IV.get(theirs_case, {})
        label = str(case) if theirs_case in (case, None) else f"{case} (report: case {theirs_case})"
        for k, agent in enumerate(summary["agents"]):
            ours = summary["last"][agent]
            best = summary["optimum"][k]
            cells = [label, summary["algorithm"], str(ours["return"]["n"]), str(k + 1), _fmt(best)]
            for metric in METRICS:
                theirs = report.get(metric, ())
                cells += [_fmt_spread(ours[metric]), _fmt(theirs[k]) if k < len(theirs) else "-"]
                if metric == "return":
                    share = ours["return"]["mean"] / best if best > 0 else None
                    cells.append("-" if share is None else "< 0" if share < 0 else f"{share:.0%}")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def greedy_markdown(cases: Sequence[Mapping]) -> str:
    """The greedy evaluation after training, per case and agent, as a markdown table.

    Reads ``greedy`` (``{agent: {metric: spread}}`` over seeds), ``optimal_runs``
    and ``runs`` (counts) from each case summary (see :func:`table_iv_markdown`).
    """
    lines = [
        "| case | trainer | agent | optimum | greedy reward | greedy moves | greedy collisions "
        "| runs optimal, 0 collisions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for summary in cases:
        case = summary["case"]
        for k, agent in enumerate(summary["agents"]):
            greedy = summary["greedy"][agent]
            optimal = f"{summary['optimal_runs']} of {summary['runs']}" if k == 0 else ""
            lines.append(
                f"| {case} | {summary['algorithm']} | {k + 1} | {_fmt(summary['optimum'][k])} "
                f"| {_fmt_spread(greedy['return'])} | {_fmt_spread(greedy['moves'], 1)} "
                f"| {_fmt_spread(greedy['collisions'], 1)} | {optimal} |"
            )
    return "\n".join(lines) + "\n"


def pyplot():
    """matplotlib.pyplot on the Agg backend, imported on first use."""
    matplotlib = importlib.import_module("matplotlib")
    matplotlib.use("Agg")
    return importlib.import_module("matplotlib.pyplot")


def plot_cumulative(
    logs: Sequence[Sequence[Mapping]],
    path: str | Path,
    *,
    title: str,
    optimum: Sequence[float] | None = None,
) -> Path:
    """Cumulative reward per agent against episode (the report's Figures 4 to 8) as a PNG.

    ``logs`` are the ``episodes.csv`` rows of one or more runs (seeds) of the
    same case: each agent's line is the mean over the runs, shaded between the
    lowest and highest run. ``optimum`` (per agent) adds the dashed line of an
    agent that earns its optimum every episode.
    """
    if not logs:
        raise ValueError("plot_cumulative needs at least one run's episode log")
    plt = pyplot()
    curves = [cumulative_returns(rows) for rows in logs]
    agents = list(curves[0])
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for agent in agents:
        length = min(len(c[agent]) for c in curves)
        stack = np.stack([c[agent][:length] for c in curves])
        episodes = np.arange(1, length + 1)
        line = ax.plot(episodes, stack.mean(axis=0), label=agent)[0]
        if len(curves) > 1:
            ax.fill_between(episodes, stack.min(axis=0), stack.max(axis=0), color=line.get_color(), alpha=0.2)
    if optimum is not None:
        length = min(len(c[agents[0]]) for c in curves)
        episodes = np.arange(1, length + 1)
        for best in sorted(set(round(float(b), 6) for b in optimum)):
            ax.plot(episodes, best * episodes, "k--", linewidth=1, label=f"optimum ({best:g} per episode)")
    ax.set_xlabel("episode")
    ax.set_ylabel("cumulative reward")
    runs = f" (mean of {len(logs)} seeds, band: min to max)" if len(logs) > 1 else ""
    ax.set_title(title + runs, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return finish_figure(fig, path)


def finish_figure(fig, path: str | Path) -> Path:
    """Lay out a figure, write it as a PNG at ``path`` (making its folder) and close it."""
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path)
    pyplot().close(fig)
    return path
