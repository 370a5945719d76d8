"""Several presets beside the report: the side-by-side Table IV and Figures 4 to 8 of ``reproduce``.

Works on the case summaries that ``warehouse-rl reproduce`` builds per preset
(see :func:`warehouse_rl.experiments.analysis.table_iv_markdown`), so the table and the
figures can be rebuilt from files without training again.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from warehouse_rl.experiments.analysis import (
    METRIC_TITLES,
    METRICS,
    REPORT_TABLE_IV,
    cumulative_returns,
    finish_figure,
    pyplot,
    report_case,
)

PRESET_TITLES = {
    "paper": "Table II as printed",
    "report": "closest reading",
    "tuned": "tuned",
}
"""How the side-by-side table heads each preset's column."""


def _cell(spread: Mapping[str, float], digits: int) -> str:
    """``mean ± sd`` over seeds (``mean`` alone for one seed)."""
    if spread["n"] > 1:
        return f"{spread['mean']:.{digits}f} ± {spread['sd']:.{digits}f}"
    return f"{spread['mean']:.{digits}f}"


def by_case(summaries: Mapping[str, Sequence[Mapping]]) -> dict[tuple[int, str], dict[str, Mapping]]:
    """(case, trainer) -> preset -> its case summary, in the order the presets first give the cases; a
    preset without runs of a case (``--tables-only`` on an unfinished call) has no entry there."""
    table: dict[tuple[int, str], dict[str, Mapping]] = {}
    for preset, cases in summaries.items():
        for case in cases:
            table.setdefault((case["case"], case["algorithm"]), {})[preset] = case
    return table


def side_by_side_markdown(summaries: Mapping[str, Sequence[Mapping]], metric: str = "return") -> str:
    """One metric of Table IV per case and agent: the report's value, then each preset's, then the optimum.

    ``summaries`` maps a preset name to its case summaries. Each preset's
    column gives the mean ± the sample sd over its seeds ("-" where it has no
    finished run of the case); the ``seeds`` column gives how many seeds each
    preset ran, in column order.
    """
    presets = list(summaries)
    digits = 2 if metric == "return" else 1
    head = ["case", "trainer", "agent", "report", *(f"{p}: {PRESET_TITLES.get(p, p)}" for p in presets)]
    if metric == "return":
        head.append("optimum")
    head.append("seeds")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (case, algorithm), ours in by_case(summaries).items():
        first = next(iter(ours.values()))
        theirs = REPORT_TABLE_IV.get(report_case(case, algorithm), {}).get(metric, ())
        for a, agent in enumerate(first["agents"]):
            cells = [str(case), algorithm, str(a + 1), f"{theirs[a]:.{digits}f}" if a < len(theirs) else "-"]
            cells += [_cell(ours[p]["last"][agent][metric], digits) if p in ours else "-" for p in presets]
            if metric == "return":
                cells.append(f"{first['optimum'][a]:.2f}")
            seeds = " / ".join(str(ours[p]["last"][agent][metric]["n"]) if p in ours else "0" for p in presets)
            cells.append(seeds if a == 0 else "")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def comparison_markdown(summaries: Mapping[str, Sequence[Mapping]], *, episodes: int, window: int) -> str:
    """``table4.md`` of a side-by-side run: reward, moves and collisions, each as one table."""
    presets = ", ".join(f"`{p}` ({PRESET_TITLES.get(p, p)})" for p in summaries)
    parts = [
        "# Table IV: the report beside our readings of it\n\n"
        f"Presets {presets}; {episodes} episodes per run. Each cell: per agent, the mean over the last "
        f"{window} training episodes (exploration included), as mean ± sd over seeds; the report's is its "
        "one run.\n"
    ]
    for metric in METRICS:
        parts.append(f"\n## {METRIC_TITLES[metric].capitalize()}\n\n{side_by_side_markdown(summaries, metric)}")
    parts.append(f"\n## Per seed\n\n{per_seed_markdown(summaries)}")
    return "".join(parts)


def per_seed_markdown(summaries: Mapping[str, Sequence[Mapping]]) -> str:
    """Each run's mean reward per agent over the last episodes, one row per preset, case and seed."""
    lines = ["| preset | case | trainer | seed | reward per agent | moves per agent |", "|---|---|---|---|---|---|"]
    for preset, cases in summaries.items():
        for case in cases:
            for run in case["per_run"]:
                rewards = ", ".join(f"{run['last'][a]['return']:.2f}" for a in case["agents"])
                moves = ", ".join(f"{run['last'][a]['moves']:.1f}" for a in case["agents"])
                lines.append(f"| {preset} | {case['case']} | {case['algorithm']} | {run['seed']} | {rewards} "
                             f"| {moves} |")
    return "\n".join(lines) + "\n"


def plot_side_by_side(logs: Mapping[str, Sequence[Sequence[Mapping]]], path: str | Path, *, title: str,
                      report: Sequence[float] = (), window: int = 100) -> Path:
    """One of the report's Figures 4 to 8 per preset, side by side: cumulative reward per agent.

    ``logs`` maps a preset to the ``episodes.csv`` rows of its runs (seeds);
    each agent's line is the mean over the runs. ``report`` holds the
    report's last-``window`` mean reward per agent: drawn as a dotted line of
    that slope over the last ``window`` episodes, from our curve, and named
    in the legend, so that a curve ending steeper or flatter than the
    report's shows at a glance.
    """
    plt = pyplot()
    fig, axes = plt.subplots(1, len(logs), figsize=(4.2 * len(logs), 3.6), squeeze=False)
    for ax, (preset, runs) in zip(axes[0], logs.items()):
        curves = [cumulative_returns(rows) for rows in runs]
        for k, agent in enumerate(curves[0]):
            length = min(len(c[agent]) for c in curves)
            mean = np.mean([c[agent][:length] for c in curves], axis=0)
            line = ax.plot(np.arange(1, length + 1), mean, label=agent)[0]
            if k < len(report) and length > window:
                start = length - window
                ends = np.array([start, length])
                ax.plot(ends, mean[start - 1] + report[k] * (ends - start), ":", color=line.get_color(),
                        linewidth=2.5, label=f"report, {agent}: {report[k]:g}/episode")
        seeds = f", {len(runs)} seed{'s' * (len(runs) > 1)}"
        ax.set_title(f"{preset}: {PRESET_TITLES.get(preset, preset)}{seeds}", fontsize=9)
        ax.set_xlabel("Episode")
        ax.set_ylabel("Cumulative reward")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    fig.suptitle(title, fontsize=10)
    return finish_figure(fig, path)
