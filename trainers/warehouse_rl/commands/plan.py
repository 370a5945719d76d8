"""``warehouse-rl plan``: the best achievable return on a map, its plan, and a rendering of it.

Prints the optimum (proven, or labelled as not proven when the node budget
runs out), each robot's return, the sum-of-shortest-paths bound and the
prioritised plan beside it, the env's replay of the plan, and the plan itself:
an ASCII grid per cycle, an animated GIF with --gif, or an HTML replay with --html.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from warehouse_env import WarehouseConfig, paper_case
from warehouse_env.aec import WarehouseEnv
from warehouse_env.config import FINISHED_MODES
from warehouse_env.core import ACTION_NAMES
from warehouse_env.planning import Plan, feasible_plan, optimal_plan, replay, upper_bound
from warehouse_env.report import CASE_NUMBERS
from warehouse_rl.commands.helpers import check_new_file, plural


def register(subparsers) -> None:
    """Add the ``plan`` sub-command to the ``warehouse-rl`` parser."""
    parser = subparsers.add_parser(
        "plan",
        help="the optimal plan of a map and its return (exact A* search)",
        description=__doc__.split("\n\n")[1].replace("\n", " "),
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--case", type=int, choices=CASE_NUMBERS, metavar="K",
                        help=f"the report's case K ({CASE_NUMBERS[0]}..{CASE_NUMBERS[-1]})")
    source.add_argument(
        "--map", type=Path, metavar="FILE",
        help="an ASCII map file ('.' free, '#' obstacle, 'A'.. spawns, 'a'.. delivery points)",
    )
    parser.add_argument(
        "--goals", metavar="R,C;R,C...",
        help="delivery points in robot order, for a map without lower-case letters, e.g. '9,9;9,0'",
    )
    parser.add_argument("--finished", choices=FINISHED_MODES, help="what a robot does once delivered")
    parser.add_argument("--max-cycles", type=int, metavar="N", help="truncate episodes after N cycles")
    parser.add_argument(
        "--max-nodes", type=int, metavar="N",
        help="node budget of the exact search (default: warehouse_env.planning.DEFAULT_MAX_NODES)",
    )
    parser.add_argument("--gif", type=Path, metavar="PATH", help="write the plan as an animated GIF (needs Pillow)")
    parser.add_argument("--html", type=Path, metavar="PATH",
                        help="write the plan as one self-contained HTML page: play, pause, step, scrub")
    parser.add_argument("--force", action="store_true", help="replace the --gif or --html file if it exists")
    parser.add_argument("--no-frames", action="store_true", help="do not print the ASCII grid of every cycle")
    parser.set_defaults(func=run)


def parse_goals(text: str) -> list[tuple[int, int]]:
    """``"9,9;9,0"`` -> ``[(9, 9), (9, 0)]``."""
    goals = []
    for part in text.split(";"):
        pieces = part.split(",")
        if len(pieces) != 2 or not all(p.strip().lstrip("-").isdigit() for p in pieces):
            raise ValueError(f"--goals: {part!r} is not a 'row,col' pair; write e.g. --goals '9,9;9,0'")
        goals.append((int(pieces[0]), int(pieces[1])))
    return goals


def load_config(args: argparse.Namespace) -> tuple[WarehouseConfig, str]:
    """The config the arguments describe, and a name for it."""
    fields = {}
    if args.finished is not None:
        fields["finished"] = args.finished
    if args.max_cycles is not None:
        fields["max_cycles"] = args.max_cycles
    if args.case is not None:
        if args.goals is not None:
            raise ValueError("--goals goes with --map; a paper case has its own delivery points")
        return paper_case(args.case, **fields), f"paper case {args.case}"
    if args.goals is not None:
        fields["goals"] = parse_goals(args.goals)
    if not args.map.is_file():
        what = "a folder" if args.map.is_dir() else "missing"
        raise ValueError(f"--map {args.map} is {what}: give the path of an ASCII map file")
    try:
        text = args.map.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"--map {args.map} is not a text file: give an ASCII map ('.', '#', letters)") from None
    try:
        return WarehouseConfig.from_ascii(text, **fields), str(args.map)
    except ValueError as err:
        raise ValueError(f"--map {args.map}: {err}") from None


def describe(plan: Plan) -> str:
    """How far a plan's return can be trusted, in words."""
    if plan.optimal:
        return "proven optimal"
    if plan.kind == "budget-exhausted":
        return f"NOT proven optimal: the node budget ran out; the optimum is at most {plan.bound:.2f}"
    return plan.kind


def run(args: argparse.Namespace) -> int:
    """Plan the map the arguments name, replay the plan through the env, and print both."""
    for option, path, suffix in (("--gif", args.gif, ".gif"), ("--html", args.html, ".html")):
        check_new_file(option, path, suffix, force=args.force)
    config, name = load_config(args)
    config = dataclasses.replace(config, render_mode=None)
    print(
        f"map: {name} ({config.rows}x{config.cols}, {plural(config.n_robots, 'robot')}, "
        f"finished={config.finished}, max_cycles={config.max_cycles})"
    )
    start = time.perf_counter()
    plan = optimal_plan(config, max_nodes=args.max_nodes)
    seconds = time.perf_counter() - start
    label = "optimum" if plan.optimal else "best plan found"
    print(f"{label}: {plan.total_return:.2f} ({describe(plan)}; {plan.nodes} nodes, {seconds:.2f} s)")
    for agent, value in plan.returns.items():
        state = "delivers" if plan.delivered[agent] else "does not deliver"
        print(f"  {agent}: {value:.2f} ({state}, {plural(plan.collisions[agent], 'collision')})")
    print(f"bound (sum of single-robot shortest paths): {upper_bound(config).total_return:.2f}")
    if plan.kind == "budget-exhausted":
        print("feasible plan (prioritised planning): the plan above")
    else:
        try:
            print(f"feasible plan (prioritised planning): {feasible_plan(config).total_return:.2f}")
        except ValueError as err:
            print(f"feasible plan (prioritised planning): none ({err})")
    ascii_env = WarehouseEnv(config, render_mode="ansi")
    metrics = replay(ascii_env, plan, record=not args.no_frames)
    collisions = sum(metrics["collisions"].values())
    delivered = sum(metrics["delivered"].values())
    print(
        f"replay through the env: return {metrics['total_return']:.2f}, {plural(collisions, 'collision')}, "
        f"{delivered}/{config.n_robots} delivered, {plural(metrics['cycles'], 'cycle')}"
    )
    if not plan.success and plan.optimal:
        print(
            f"no plan delivers every robot within max_cycles={config.max_cycles}: "
            "the best plan leaves some robots undelivered until truncation"
        )
    elif not plan.success:
        print("the best plan found leaves some robots undelivered (not proven that they cannot deliver)")
    if not args.no_frames:
        moves = [""] + [", ".join(f"{agent} {ACTION_NAMES[a]}" for agent, a in cycle)
                        for cycle in metrics["cycle_moves"]]
        for cycle, (frame, moved) in enumerate(zip(metrics["frames"], moves)):
            print(f"cycle {cycle}{': ' + moved if moved else ' (start)'}\n{frame}")
    if args.gif is not None or args.html is not None:
        write_replays(config, plan, args)
    return 0


def write_replays(config: WarehouseConfig, plan: Plan, args: argparse.Namespace) -> None:
    """The plan played through the env, one frame per cycle: as an animated GIF and/or an HTML replay."""
    from warehouse_rl.commands.animation import episode_frames, write_episode_gif
    from warehouse_rl.commands.replay_html import write_episode_html

    actions = iter(plan.actions)
    records = episode_frames(WarehouseEnv(config, render_mode="rgb_array"), lambda agent, obs: next(actions),
                             seed=None)
    if args.gif is not None:
        write_episode_gif(records, args.gif, list(config.agents))
        print(f"wrote {args.gif}")
    if args.html is not None:
        write_episode_html(records, args.html, config=config, title=f"plan: {plan.total_return:.2f} ({describe(plan)})")
        print(f"wrote {args.html}")
