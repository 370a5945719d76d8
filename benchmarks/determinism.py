"""What each determinism setting costs in training speed, and whether it changes this CPU's bits.

Each workload trains a learner for a fixed number of steps in a fresh Python
process under each setting: ``fast`` (this CPU's own kernels, the default),
MKL's conditional numerical reproducibility alone (``MKL_CBWR=COMPATIBLE``),
torch's kernels without vector extensions alone
(``ATEN_CPU_CAPABILITY=default``), and both together, the ``portable`` mode
(``WAREHOUSE_RL_DETERMINISM=portable``). The table gives the median training
time per 1000 robot steps (imports and set-up not counted: runs of another
setting take other trajectories, so their episodes differ in length), its
ratio to ``fast`` measured in the same run, and whether the trained
parameters differ from ``fast``'s.
Measurements alternate between the settings, so that a shared machine's load
falls on all of them.

    python benchmarks/determinism.py [--repeats 3] [--scale 1.0]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time

SETTINGS = {
    "fast": {},
    "MKL_CBWR=COMPATIBLE": {"MKL_CBWR": "COMPATIBLE"},
    "ATEN_CPU_CAPABILITY=default": {"ATEN_CPU_CAPABILITY": "default"},
    "portable (both)": {"WAREHOUSE_RL_DETERMINISM": "portable"},
}
"""Setting name -> the environment variables its worker process starts with."""

WORKLOADS = {
    "dqn-case3": "independent DQN, case 3 (2 robots), tuned, 60 episodes",
    "dqn-case5": "independent DQN, case 5 (4 robots), tuned, 40 episodes",
    "ppo-shared-case5": "shared PPO (SB3), case 5, 8 copies, 8192 robot steps",
    "q-case2": "tabular Q-learning, case 2, tuned, 300 episodes",
}
"""Workload name -> what it trains (at --scale 1)."""


def _digest(arrays) -> str:
    digest = hashlib.sha256()
    for array in arrays:
        digest.update(array.tobytes())
    return digest.hexdigest()[:12]


def train(workload: str, scale: float) -> dict:
    """Train one workload here; its training seconds and a digest of what it learned."""
    import warehouse_env
    from warehouse_rl.experiments.presets import learner_config

    if workload.startswith(("dqn", "q-")):
        from warehouse_rl.experiments.registry import learner_class

        algo, case, episodes = {"dqn-case3": ("dqn", 3, 60), "dqn-case5": ("dqn", 5, 40),
                                "q-case2": ("q", 2, 300)}[workload]
        learner = learner_class(algo)(warehouse_env.env(warehouse_env.paper_case(case)),
                                      learner_config("tuned", algo), seed=0)
        start = time.perf_counter()
        learner.learn(max(1, round(episodes * scale)), progress=False)
        seconds = time.perf_counter() - start
        steps = int(learner.steps.sum())
        if algo == "dqn":
            arrays = [learner.nets.state_dict()["params"].numpy()]
        else:
            arrays = [row for table in learner.tables for row in table.values()]
        return {"seconds": seconds, "steps": steps, "digest": _digest(arrays)}
    from warehouse_rl.shared import SharedPPOConfig, SharedPPOLearner

    learner = SharedPPOLearner(warehouse_env.paper_case(5), SharedPPOConfig(n_envs=8, n_steps=64, batch_size=256),
                               seed=0)
    start = time.perf_counter()
    learner.learn(timesteps=max(512, round(8192 * scale)), progress=False)
    seconds = time.perf_counter() - start
    return {"seconds": seconds, "steps": learner.timesteps_done, "digest": _digest(v.numpy() for v in learner.model.policy.state_dict().values())}


def measure(workload: str, setting: str, scale: float) -> dict:
    """One worker process: ``workload`` under ``setting``."""
    env = {k: v for k, v in os.environ.items() if k not in ("MKL_CBWR", "ATEN_CPU_CAPABILITY",
                                                              "WAREHOUSE_RL_DETERMINISM")}
    done = subprocess.run([sys.executable, __file__, "--worker", workload, "--scale", str(scale)],
                          env={**env, **SETTINGS[setting]}, capture_output=True, text=True, check=False)
    if done.returncode:
        raise SystemExit(f"determinism: {workload} under {setting} failed: {done.stderr.strip().splitlines()[-1]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="measurements per workload and setting "
                        "(default: %(default)s)")
    parser.add_argument("--scale", type=float, default=1.0, help="multiplies each workload's length "
                        "(default: %(default)s)")
    parser.add_argument("--workloads", default=",".join(WORKLOADS),
                        help=f"comma-separated, of {', '.join(WORKLOADS)} (default: all)")
    parser.add_argument("--worker", choices=WORKLOADS, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.repeats < 1 or not 0 < args.scale <= 100:
        parser.error("--repeats must be >= 1 and --scale in (0, 100]")
    if args.worker:
        print(json.dumps(train(args.worker, args.scale)))
        return
    workloads = args.workloads.split(",")
    unknown = sorted(set(workloads) - set(WORKLOADS))
    if unknown:
        parser.error(f"unknown workloads {unknown}: choose from {', '.join(WORKLOADS)}")
    from tqdm.auto import tqdm

    from warehouse_rl import determinism

    runs = {(w, s): [] for w in workloads for s in SETTINGS}
    with tqdm(total=args.repeats * len(runs), desc="measuring", unit="run") as bar:
        for _ in range(args.repeats):
            for key in runs:
                runs[key].append(measure(*key, args.scale))
                bar.update(1)
    print(f"\nmachine: {determinism.describe()} (the parent process)")
    print(f"training ms per 1000 robot steps, median of {args.repeats} (--scale {args.scale:g}); ratio to fast in "
          "the same run; bits: the parameters against fast's\n")
    print("| workload | setting | ms / 1000 steps | x fast | bits |")
    print("|---|---|---|---|---|")
    for workload in workloads:
        fast = statistics.median(1000 * r["seconds"] / r["steps"] for r in runs[workload, "fast"])
        for setting in SETTINGS:
            seconds = statistics.median(1000 * r["seconds"] / r["steps"] for r in runs[workload, setting])
            digests = {r["digest"] for r in runs[workload, setting]}
            same = digests == {r["digest"] for r in runs[workload, "fast"]}
            bits = "vary between runs" if len(digests) > 1 else ("as fast" if same else "differ")
            print(f"| {WORKLOADS[workload]} | {setting} | {1000 * seconds:.1f} | {seconds / fast:.2f} | "
                  f"{'-' if setting == 'fast' else bits} |")


if __name__ == "__main__":
    main()
