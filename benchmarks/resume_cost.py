"""What resuming an independent learner costs: replaying the env's resets, against training the same episodes.

A resumed learner puts the env's stream where training left it through the
AEC API only (``reset(seed=seed)``, then ``reset()`` until ``episodes_done``
resets are done; see ``warehouse_rl.algorithms.independent``). This script trains a
learner ``--episodes`` episodes on the report's case 5 with a new random map
every episode (``random_maps=0.2``, the case that draws from the env's stream
at every reset), saves it, loads it on a fresh env, and times the replay
against the training of the same episodes, measured in the same run. Times
are CPU seconds of this process (``time.process_time``: the machine is
shared).

    python benchmarks/resume_cost.py [--episodes 1000] [--algo q]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import warehouse_env
from warehouse_rl.experiments.registry import ALGORITHMS, learner_class


def measure(algo: str, episodes: int, seed: int = 0) -> dict:
    """CPU seconds of training ``episodes`` episodes and of replaying their resets after a load."""
    cls = learner_class(algo)
    make_env = lambda: warehouse_env.env(warehouse_env.paper_case(5, random_maps=0.2))  # noqa: E731
    learner = cls(make_env(), seed=seed)
    start = time.process_time()
    learner.learn(episodes, progress=False)
    train = time.process_time() - start
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"checkpoint{cls.checkpoint_suffix}"
        learner.save(path)
        resumed = cls.load(path, make_env())
    start = time.process_time()
    resumed.learn(0, progress=False)  # replays the resets, trains nothing
    replay = time.process_time() - start
    return {"train": train, "replay": replay, "ratio": replay / train}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=1000, help="episodes trained, then replayed (default: %(default)s)")
    parser.add_argument("--algo", choices=sorted(ALGORITHMS), default="q", help="learner (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    result = measure(args.algo, args.episodes)
    print(f"{args.algo}, case 5 with random maps, {args.episodes} episodes (CPU seconds)")
    print(f"training   {result['train']:8.2f} s")
    print(f"replay     {result['replay']:8.2f} s   {100 * result['ratio']:.1f}% of training")


if __name__ == "__main__":
    main()
