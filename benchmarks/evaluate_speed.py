"""How fast evaluation plays: turn by turn through ``act``, and one batched ``predict`` per cycle, against the
per-robot loop of before, all in the same run.

For each learner (``q``, ``dqn`` with its stacked and torch backends), trained
``--train`` episodes on the report's case 5, three ways of playing
``--episodes`` greedy episodes from seed 0 are timed, in CPU seconds of this
process (``time.process_time``: the machine is shared), best of ``--repeats``:

* ``loop``: the baseline, the AEC loop that evaluation ran before ``predict``
  was batched: the learner's own one-robot greedy step (``_greedy``) at each turn;
* ``aec``: ``learner.evaluate()``, the AEC env, ``act`` (a batch of one) at
  each turn: the same rows as ``loop``, which the script checks;
* ``parallel``: ``learner.evaluate(parallel=True)``, the parallel env, one
  ``predict`` for all live robots per cycle (other episodes: every robot
  decides from the cycle's first observation).

The figure is robot-steps per second and each way's ratio to ``loop``.

    python benchmarks/evaluate_speed.py [--episodes 20] [--train 30] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import warehouse_env
from warehouse_rl.algorithms.dqn import DQNConfig, DQNLearner
from warehouse_rl.algorithms.tabular_q import QLearner
from warehouse_rl.common import play_episode

LEARNERS = {
    "q": lambda env: QLearner(env, seed=0),
    "dqn (stacked)": lambda env: DQNLearner(env, DQNConfig(backend="stacked"), seed=0),
    "dqn (torch)": lambda env: DQNLearner(env, DQNConfig(backend="torch"), seed=0),
}


def loop_evaluate(learner, episodes: int) -> list[dict]:
    """The AEC evaluation of before: one ``_greedy`` per turn, no batch (the baseline)."""
    import numpy as np

    learner._eval_rng = np.random.default_rng(learner._eval_seed)
    index, starts, rows = learner._index, learner._action_start, []
    for episode in range(episodes):
        def choose(agent, obs, info):
            i = index[agent]
            return learner._greedy(i, obs, learner._eval_rng) + starts[i]
        rows.extend(play_episode(learner.env, choose, seed=0 if episode == 0 else None).rows(episode))
    return rows


def timed(play, repeats: int) -> tuple[float, list[dict]]:
    """Best CPU seconds of ``repeats`` calls of ``play()``, and its rows."""
    best, rows = float("inf"), []
    for _ in range(repeats):
        start = time.process_time()
        rows = play()
        best = min(best, time.process_time() - start)
    return best, rows


def measure(name: str, episodes: int, train: int, repeats: int) -> dict:
    """Robot-steps per CPU second of ``loop``, ``aec`` and ``parallel`` for one learner."""
    learner = LEARNERS[name](warehouse_env.env(warehouse_env.paper_case(5)))
    learner.learn(train, progress=False)
    ways = {"loop": lambda: loop_evaluate(learner, episodes),
            "aec": lambda: learner.evaluate(episodes, seed=0),
            "parallel": lambda: learner.evaluate(episodes, seed=0, parallel=True)}
    result = {}
    for way, play in ways.items():
        seconds, rows = timed(play, repeats)
        result[way] = {"seconds": seconds, "steps": sum(r["moves"] for r in rows), "rows": rows}
        result[way]["rate"] = result[way]["steps"] / seconds
    if result["aec"]["rows"] != result["loop"]["rows"]:
        raise AssertionError(f"{name}: evaluate() gave other rows than the per-robot loop")
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=20, help="greedy episodes per way (default: %(default)s)")
    parser.add_argument("--train", type=int, default=30, help="training episodes first (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=3, help="timings per way, the best kept (default: %(default)s)")
    args = parser.parse_args(argv)
    for option in ("episodes", "train", "repeats"):
        if getattr(args, option) < 1:
            parser.error(f"--{option} must be >= 1")
    print(f"case 5, {args.episodes} greedy episodes from seed 0 after {args.train} training episodes; "
          f"robot-steps per CPU second (best of {args.repeats}), ratio to loop")
    print(f"{'learner':<15}{'way':<10}{'steps':>8}{'steps/s':>12}{'ratio':>8}")
    for name in LEARNERS:
        result = measure(name, args.episodes, args.train, args.repeats)
        for way, figures in result.items():
            ratio = figures["rate"] / result["loop"]["rate"]
            print(f"{name:<15}{way:<10}{figures['steps']:>8}{figures['rate']:>12,.0f}{ratio:>8.2f}")
    print("aec gives the rows of loop (checked); parallel plays other episodes (cycle-start observations)")


if __name__ == "__main__":
    main()
