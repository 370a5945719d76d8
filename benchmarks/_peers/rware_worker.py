"""Random-action throughput of rware (a worker of benchmarks/env_throughput.py).

It runs inside the rware virtual environment and answers measurement requests
on stdin (see ``steprate.serve``).

Each case gives a registered id and keyword overrides for ``gymnasium.make``.
One ``env.step`` moves all N agents, so it counts as N agent-steps; the
episode is reset when it is done or truncated (resets are timed too).
"""

from __future__ import annotations

import gymnasium
import rware  # noqa: F401  (registers the rware ids)
from steprate import action_rows, serve, timed_rate, versions

N_ACTIONS = 5


def steps(env, rows: list[tuple[int, ...]], seed: int):
    """Endless driver: step with pre-generated action tuples, yield N per step."""
    env.reset(seed=seed)
    n = env.unwrapped.n_agents
    mask = len(rows) - 1
    k = 0
    while True:
        _, _, done, truncated, _ = env.step(rows[k & mask])
        k += 1
        if done or truncated:
            env.reset()
        yield n


def measure(case: dict, seconds: float, warmup: float, seed: int) -> list[dict]:
    """Time one case; report the grid actually built (rows x cols) with the rate."""
    env = gymnasium.make(case["id"], **case.get("overrides", {}))
    n = env.unwrapped.n_agents
    rows = action_rows(seed, N_ACTIONS, n)
    result = timed_rate(steps(env, rows, seed), seconds, warmup)
    height, width = env.unwrapped.grid_size
    result.update(case=case["name"], column="rware", detail=f"{case['id']} {height}x{width}, {n} agents "
                  f"({versions('rware', 'gymnasium', 'numpy')})")
    env.close()
    return [result]


if __name__ == "__main__":
    serve(measure)
