"""Random-action throughput of POGEMA (a worker of benchmarks/env_throughput.py).

It runs inside the POGEMA virtual environment and answers measurement
requests on stdin (see ``steprate.serve``).

Two paths per case: the PettingZoo parallel integration
(``GridConfig(integration="PettingZoo")``, counting the live agents of each
step) and the native multi-agent env (one step = N agent-steps). Everything
else is POGEMA's default: obstacle density 0.3, obs_radius 5, on_target
"finish", 64-step horizon. Episodes are reset when they end (timed too).
"""

from __future__ import annotations

from pogema import GridConfig, pogema_v0
from steprate import action_rows, serve, timed_rate, versions

N_ACTIONS = 5


def pettingzoo_steps(env, rows: list[tuple[int, ...]]):
    """Endless driver for the parallel env: one dict of actions for the live agents per step."""
    mask = len(rows) - 1
    k = 0
    while True:
        env.reset()
        while env.agents:
            live = len(env.agents)
            env.step(dict(zip(env.agents, rows[k & mask])))
            k += 1
            yield live


def native_steps(env, rows: list[tuple[int, ...]]):
    """Endless driver for the native env: a list of N actions per step."""
    n = env.grid_config.num_agents
    mask = len(rows) - 1
    k = 0
    env.reset()
    while True:
        _, _, terminated, truncated, _ = env.step(list(rows[k & mask]))
        k += 1
        if all(terminated) or all(truncated):
            env.reset()
        yield n


def measure(case: dict, seconds: float, warmup: float, seed: int) -> list[dict]:
    """Time both paths of one case (POGEMA is seeded through its GridConfig)."""
    size, n = case["size"], case["num_agents"]
    rows = action_rows(seed, N_ACTIONS, n)
    detail = (f"size {size}, {n} agents, density 0.3, horizon 64 "
              f"({versions('pogema', 'pettingzoo', 'gymnasium', 'numpy')})")
    results = []
    for column, integration, driver in (
        ("pogema-pettingzoo", "PettingZoo", pettingzoo_steps),
        ("pogema-native", None, native_steps),
    ):
        env = pogema_v0(GridConfig(size=size, num_agents=n, seed=seed, integration=integration))
        result = timed_rate(driver(env, rows), seconds, warmup)
        result.update(case=case["name"], column=column, detail=detail)
        results.append(result)
    return results


if __name__ == "__main__":
    serve(measure)
