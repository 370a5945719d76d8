"""Does one shared policy generalise to warehouses it never saw?

Trains the shared PPO policy (``warehouse_rl.shared``) on random maps, a new
map drawn at every episode (default 10x10, 4 robots, obstacle density 0.1,
the report's size and robot count),
then plays greedy episodes on held-out random maps of the same kind, made with
``WarehouseConfig.random(..., seed=HELD_OUT_SEED + j)`` (training maps come from
the env copies' own generators, seeded ``seed + k``), and on the report's
preset (case 5: the 10x10 map with 4 robots; on a larger training grid it is
embedded in the top-left corner with every other cell a shelf, so the
policy's observation shape is kept and the task is unchanged).

Each map is played once with greedy actions and once with actions drawn from
the policy (PPO's own way of acting; the learner's torch generator seeded
with ``SAMPLING_SEED`` before each map set). For each map set and way of acting it
prints the success rate (every robot delivered), the
optimality fraction (sum of the robots' returns over the map's optimum bound,
the sum of single-robot optima from ``warehouse_env.planning.upper_bound``,
averaged over maps) and collisions per robot per episode. An untrained policy
with the same seed is the baseline row of each map set, measured in the same
run. No independent learner can do this: its networks are tied to robots and
to the map they trained on.

``--failures`` adds one line per robot that greedy actions left undelivered
on a held-out map: the cells it moved between at the end, and its moves left
to the delivery point around the shelves and around the robots parked on
their delivery points.

Training runs on the batch simulator (``warehouse_rl.shared``), with a PPO
recipe of bigger rollouts and fewer passes than ``SharedPPOConfig``'s
defaults (``RECIPE``); ``--n-envs 8 --n-steps 128 --batch-size 256
--n-epochs 10`` trains with those defaults. ``--reference DIR`` first times
the training of an earlier version of this project checked out in ``DIR``
(its own ``benchmarks/generalisation.py``, same seed and budget, run in a
subprocess that imports that checkout) and prints both training times and
their ratio. ``--profile`` prints where the training time went: the
simulator, the batch core's features, masks and potentials, the policy's
forward passes while collecting rollouts, and PPO's updates.

Run: ``python benchmarks/generalisation.py [--timesteps N] [--maps M] [--seed S]
[--distances WHAT] [--no-mask-blocked] [--n-envs N --n-steps N --batch-size N --n-epochs N]
[--save PATH | --load PATH] [--failures] [--no-baseline] [--reference DIR] [--profile] [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import warehouse_env
from warehouse_env.config import WarehouseConfig
from warehouse_env.core import shortest_distances
from warehouse_env.planning import upper_bound
from warehouse_rl.common import play_episode
from warehouse_rl.shared import (
    DISTANCES,
    SharedPolicyLearner,
    SharedPPOConfig,
    SharedPPOLearner,
    evaluate_policy,
)

HELD_OUT_SEED = 1_000_000
"""Held-out map ``j`` is ``WarehouseConfig.random(..., seed=HELD_OUT_SEED + j)``."""
SAMPLING_SEED = 0
"""Seeds torch's generator before each map set is played with sampled actions."""
RECIPE = {"n_envs": 16, "n_steps": 128, "batch_size": 1024, "n_epochs": 4}
"""The PPO fields this benchmark trains with unless told otherwise (the rest are ``SharedPPOConfig``'s defaults)."""


def embedded_preset(rows: int, cols: int, max_cycles: int) -> WarehouseConfig:
    """The report's case 5 in the top-left of a ``rows`` x ``cols`` grid, every other cell a shelf."""
    case = warehouse_env.paper_case(5)
    if rows < case.rows or cols < case.cols:
        raise ValueError(f"the preset is {case.rows}x{case.cols}; it does not fit in {rows}x{cols}")
    outside = [(r, c) for r in range(rows) for c in range(cols) if r >= case.rows or c >= case.cols]
    return WarehouseConfig(
        rows=rows, cols=cols, obstacles=(*case.obstacles, *outside), spawns=case.spawns,
        goals=case.goals, max_cycles=max_cycles, observation="channels",
    )


def score(learner: SharedPolicyLearner, configs: list[WarehouseConfig], deterministic: bool = True) -> dict:
    """One episode on each map, greedy or with sampled actions: success rate, optimality fraction, collisions."""
    successes, fractions, collisions = [], [], []
    learner.seed_sampling(SAMPLING_SEED)
    for config in configs:
        rows = evaluate_policy(learner, warehouse_env.env(config), 1, seed=0, deterministic=deterministic)
        successes.append(all(r["delivered"] for r in rows))
        fractions.append(sum(r["return"] for r in rows) / upper_bound(config).total_return)
        collisions.append(np.mean([r["collisions"] for r in rows]))
    return {
        "maps": len(configs),
        "success": float(np.mean(successes)),
        "optimality": float(np.mean(fractions)),
        "collisions": float(np.mean(collisions)),
    }


def explain_failures(learner: SharedPolicyLearner, configs: list[WarehouseConfig], last: int = 12) -> list[str]:
    """One line per robot that a greedy episode left undelivered: where it ended up and what blocked it.

    For each such robot: its map's index, the cells of its last ``last``
    moves, its moves left from where it ended to the delivery point around the
    shelves, and the same around the robots parked on their delivery points
    (with ``finished="park"``, the default; delivered robots leave the grid with
    ``"remove"``, and then nothing is parked).
    """
    lines = []
    for j, config in enumerate(configs):
        env = warehouse_env.env(config)
        cells = {agent: [] for agent in env.possible_agents}

        def choose(agent, observation, info, cells=cells):
            cells[agent].append(divmod(int(observation[1].argmax()), observation.shape[2]))
            return learner.act(agent, observation)

        play_episode(env, choose, seed=0)
        delivered = env.episode_summary()["delivered"]
        parked = [config.goals[i] for i, agent in enumerate(env.possible_agents)
                  if delivered[agent] and config.finished == "park"]
        shelves_mask = config.obstacle_mask()
        around_parked = shelves_mask.copy()
        for cell in parked:
            around_parked[cell] = True
        for i, agent in enumerate(env.possible_agents):
            if delivered[agent]:
                continue
            here = env.unwrapped.world.positions[i]
            shelves = shortest_distances(shelves_mask, config.goals[i])[here]
            robots = shortest_distances(around_parked, config.goals[i])[here]
            lines.append(
                f"map {j}, {agent}: last {last} moves between {sorted(set(cells[agent][-last:]))}; "
                f"{shelves} moves from {config.goals[i]} around the shelves, "
                f"{'unreachable' if robots < 0 else robots} around the parked robots {parked}"
            )
    return lines


def reference_seconds(checkout: str, args: argparse.Namespace) -> tuple[float, float]:
    """Training seconds of the earlier version in ``checkout``, as its own generalisation benchmark reports them,
    and the CPU seconds of its whole subprocess.

    Runs ``checkout/benchmarks/generalisation.py`` with this run's map size,
    robots, density, seed and budget on one held-out map, in a subprocess
    whose ``warehouse_env`` and ``warehouse_rl`` are the checkout's. The CPU
    seconds (user and system, from ``resource.getrusage``) count the
    subprocess's imports and its one held-out map too.
    """
    script = Path(checkout) / "benchmarks" / "generalisation.py"
    trainers = Path(checkout, "trainers", "warehouse_rl")
    if not trainers.is_dir():
        trainers = Path(checkout, "trainers")  # before the folder took its import name
    if not script.is_file() or not trainers.is_dir():
        raise SystemExit(f"--reference {checkout}: not a checkout of this project (no benchmarks/generalisation.py "
                         "and trainers/ in it)")
    with tempfile.TemporaryDirectory() as packages:
        os.symlink(Path(checkout, "warehouse_env").resolve(), Path(packages, "warehouse_env"))
        os.symlink(trainers.resolve(), Path(packages, "warehouse_rl"))
        command = [sys.executable, str(script), "--rows", str(args.rows), "--cols", str(args.cols), "--robots",
                   str(args.robots), "--density", str(args.density), "--max-cycles", str(args.max_cycles),
                   "--timesteps", str(args.timesteps), "--seed", str(args.seed), "--maps", "1", "--no-baseline"]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        done = subprocess.run(command, env={**os.environ, "PYTHONPATH": packages}, capture_output=True, text=True,
                              check=False)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    found = re.search(r"trained \d+ robot steps, \d+ episodes, (\d+) s", done.stdout)
    if done.returncode or found is None:
        last = next((line.strip() for line in reversed((done.stdout + done.stderr).splitlines()) if line.strip()),
                    "no output")
        raise SystemExit(f"--reference {checkout}: its benchmark failed (exit {done.returncode}): {last[-300:]}; "
                         f"run {script} {' '.join(command[2:])} there to see all of it")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return float(found.group(1)), cpu


class Profile:
    """Seconds spent, during ``learn``, in the simulator, the batch core's features, rollout forwards and updates."""

    def __init__(self, learner: SharedPPOLearner):
        from warehouse_env.batch import features

        self.seconds = dict.fromkeys(("simulator", "features, masks, potentials", "policy forward (rollouts)",
                                      "PPO update"), 0.0)
        vector, model = learner.venv.vector, learner.model
        vector.step = self._timed("simulator", vector.step)
        model.policy.forward = self._timed("policy forward (rollouts)", model.policy.forward)
        model.train = self._timed("PPO update", model.train)
        for name in ("features", "free_moves", "goal_moves"):
            setattr(features, name, self._timed("features, masks, potentials", getattr(features, name)))

    def _timed(self, key: str, function):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds[key] += time.perf_counter() - start
        return timed

    def table(self, total: float) -> str:
        rows = [*self.seconds.items(), ("the rest (SB3's rollout buffer, the adapter's bookkeeping)",
                                        total - sum(self.seconds.values()))]
        return "\n".join(["| part | seconds | share |", "|---|---|---|"] +
                         [f"| {name} | {seconds:.1f} | {seconds / total:.0%} |" for name, seconds in rows])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=10, help="grid rows of every map (default: %(default)s)")
    parser.add_argument("--cols", type=int, default=10, help="grid columns of every map (default: %(default)s)")
    parser.add_argument("--robots", type=int, default=4, help="robots on every map (default: %(default)s)")
    parser.add_argument("--density", type=float, default=0.1,
                        help="share of the cells that are shelves on the random maps (default: %(default)s)")
    parser.add_argument("--max-cycles", type=int, default=100, help="episode limit, training and evaluation (default: %(default)s)")
    parser.add_argument("--timesteps", type=int, default=600_000, help="training budget in robot steps (default: %(default)s)")
    parser.add_argument("--maps", type=int, default=200, help="held-out maps to evaluate on (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seeds the policy and the training maps; held-out maps never depend on it "
                             "(default: %(default)s)")
    parser.add_argument("--distances", choices=DISTANCES, default=None,
                        help="give the policy the moves to its delivery point around the shelves, or around "
                             "the shelves and the other robots (SharedConfig.distances; none: it finds its own "
                             "paths) (default: shelves+robots; a loaded policy keeps its own)")
    parser.add_argument("--mask-blocked", action=argparse.BooleanOptionalAction, default=None,
                        help="never choose a move into a shelf, the edge or another robot "
                             "(SharedConfig.mask_blocked, sb3-contrib's MaskablePPO) (default: on; a loaded "
                             "policy keeps its own)")
    for name, default in RECIPE.items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=int, default=default,
                            help=f"SharedPPOConfig.{name} (default: %(default)s)")
    parser.add_argument("--save", help="write the trained policy here")
    parser.add_argument("--load", help="evaluate this saved policy instead of training one")
    parser.add_argument("--failures", action="store_true",
                        help="after the table, one line per robot that greedy actions left undelivered "
                             "on the held-out maps: where it ended up and what was in its way")
    parser.add_argument("--no-baseline", action="store_true",
                        help="leave out the untrained policy's rows (the slowest to play: it never delivers), "
                             "for example to score a --load-ed policy again")
    parser.add_argument("--reference", metavar="DIR",
                        help="first time the training of the earlier version checked out in DIR (same seed and "
                             "budget, its own benchmark) and print both training times and their ratio")
    parser.add_argument("--profile", action="store_true",
                        help="print where the training time went (simulator, features, forward passes, updates)")
    parser.add_argument("--quick", action="store_true", help="2 robots, 20k steps, 10 maps: a smoke run")
    args = parser.parse_args(argv)
    if args.quick:
        args.robots, args.timesteps, args.maps = 2, 20_000, 10

    train_config = WarehouseConfig.random(
        args.rows, args.cols, args.robots, args.density, seed=args.seed,
        random_maps=args.density, max_cycles=args.max_cycles, observation="channels",
    )
    held_out = [
        WarehouseConfig.random(
            args.rows, args.cols, args.robots, args.density, seed=HELD_OUT_SEED + j,
            max_cycles=args.max_cycles, observation="channels",
        )
        for j in range(args.maps)
    ]
    map_sets = {"held-out random": held_out, "report preset (case 5)": [
        embedded_preset(args.rows, args.cols, args.max_cycles)
    ]}

    if args.load and (args.distances is not None or args.mask_blocked is not None):
        parser.error("--distances and --mask-blocked choose how to train; a --load-ed policy keeps the ones it "
                     "was trained with (see the header line)")
    if args.load and (args.reference or args.profile):
        parser.error("--reference and --profile time the training: leave out --load")
    load_start = os.getloadavg()[0]
    reference = reference_seconds(args.reference, args) if args.reference else None
    profile = None
    if args.load:
        learner = SharedPPOLearner.load(args.load)
        how = f"loaded from {args.load}"
    else:
        start, cpu_start = time.perf_counter(), time.process_time()
        config = SharedPPOConfig(distances=args.distances or "shelves+robots",
                                 mask_blocked=args.mask_blocked is not False,
                                 **{name: getattr(args, name) for name in RECIPE})
        learner = SharedPPOLearner(train_config, config, seed=args.seed)
        profile = Profile(learner) if args.profile else None
        learn_start = time.perf_counter()
        learner.learn(timesteps=args.timesteps, progress=True)
        learn_seconds = time.perf_counter() - learn_start
        seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - cpu_start
        recipe = ", ".join(f"{name}={getattr(config, name)}" for name in RECIPE)
        how = (f"trained {learner.timesteps_done} robot steps ({recipe}), {learner.episodes_done} episodes, "
               f"{seconds:.0f} s")
        if args.save:
            learner.save(args.save)
    untrained = SharedPPOLearner(train_config, learner.config, seed=learner.seed)
    features = (f"distances={learner.config.distances}, mask_blocked={learner.config.mask_blocked}, "
                f"shaping={learner.config.shaping}")
    print(f"shared PPO policy ({features}) on {args.rows}x{args.cols}, {args.robots} robots, density {args.density}, "
          f"a new map every episode, episodes of at most {args.max_cycles} cycles, seed {learner.seed}: {how}")
    if reference is not None:
        reference_wall, reference_cpu = reference
        print(f"training time: {seconds:.1f} s here, {reference_wall:.0f} s for the version in {args.reference}: "
              f"{reference_wall / seconds:.1f}x faster")
        print(f"CPU time: {cpu_seconds:.1f} s here (training), {reference_cpu:.1f} s for the version in "
              f"{args.reference} (its whole run): {reference_cpu / cpu_seconds:.1f}x less; 1-minute load average "
              f"{load_start:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")
    if profile is not None:
        print(f"\nwhere the {learn_seconds:.0f} s of learn() went:\n{profile.table(learn_seconds)}")
    print()
    print("| maps | policy | actions | n | success rate | optimality fraction | collisions / robot |")
    print("|---|---|---|---|---|---|---|")
    for name, configs in map_sets.items():
        policies = (("trained", learner),) if args.no_baseline else (("untrained", untrained), ("trained", learner))
        for label, policy in policies:
            for actions, deterministic in (("greedy", True), ("sampled", False)):
                s = score(policy, configs, deterministic)
                print(f"| {name} | {label} | {actions} | {s['maps']} | {s['success']:.1%} | "
                      f"{s['optimality']:.3f} | {s['collisions']:.2f} |", flush=True)
    if args.failures:
        lines = explain_failures(learner, held_out)
        print(f"\nrobots left undelivered by greedy actions on the held-out maps: {len(lines)}")
        print("\n".join(lines))


if __name__ == "__main__":
    main()
