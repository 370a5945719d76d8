"""Random-action throughput of jumanji's RobotWarehouse, K warehouses at once (a worker of
benchmarks/batch_throughput.py).

It runs inside the jumanji virtual environment, on the CPU, and answers
measurement requests on stdin (see ``steprate.serve``).

A case gives the layout of jumanji's ``RandomGenerator`` (shelf rows and
columns, column height, agents, request queue; sensor range 1) and
``num_envs``, the K of the batch. The env is
``jumanji.make("RobotWarehouse-v0", generator=...)`` (500-step horizon) wrapped
in jumanji's ``VmapAutoResetWrapper`` (``jax.vmap`` over the K warehouses, each
reset when its episode ends). One call of the timed function is a
``jax.lax.scan`` over ``length`` steps of all K warehouses, compiled ahead of
time with ``jax.jit(...).lower(...).compile()``; the observation of the last
step is returned, so XLA builds every step's observation. Compilation is timed
apart (``compile_seconds``, wall clock) and is not in the rate. Every agent
acts at every step, so one step is K x N agent-steps. The actions are eight
pre-drawn blocks of uniform actions in 0..4, cycled through.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402
import jumanji  # noqa: E402
from jumanji.environments.routing.robot_warehouse.generator import RandomGenerator  # noqa: E402
from jumanji.wrappers import VmapAutoResetWrapper  # noqa: E402
from steprate import serve, timed_rate, versions  # noqa: E402

N_ACTIONS = 5
BLOCKS = 8
STEPS_PER_CALL = 4096
"""Agent-steps one call aims at: small batches scan over more steps (up to 256) per call."""


def scan_length(num_envs: int, n_agents: int) -> int:
    """Steps of all K warehouses per call: about ``STEPS_PER_CALL`` agent-steps, 1 to 256."""
    return max(1, min(256, STEPS_PER_CALL // (num_envs * n_agents)))


def make_env(case: dict):
    """jumanji's RobotWarehouse with the case's layout, vmapped and auto-reset."""
    generator = RandomGenerator(
        shelf_rows=case["shelf_rows"], shelf_columns=case["shelf_columns"], column_height=case["column_height"],
        num_agents=case["num_agents"], sensor_range=1, request_queue_size=case["request_queue_size"],
    )
    return VmapAutoResetWrapper(jumanji.make("RobotWarehouse-v0", generator=generator))


def compiled_play(env, state, observation, block):
    """The scan of one call, compiled for these shapes: ``(state, observation) -> (state, observation)``."""
    def one(carry, action):
        state, timestep = env.step(carry[0], action)
        return (state, timestep.observation.agents_view), None

    def play(state, observation, block):
        return jax.lax.scan(one, (state, observation), block)[0]

    return jax.jit(play).lower(state, observation, block).compile()


def steps(play, state, observation, blocks, per_call: int):
    """Endless driver: one compiled call per yield, waited for, ``per_call`` agent-steps each."""
    k = 0
    while True:
        state, observation = play(state, observation, blocks[k % BLOCKS])
        jax.block_until_ready(observation)
        k += 1
        yield per_call


def measure(case: dict, seconds: float, warmup: float, seed: int) -> list[dict]:
    """Compile, then time one case; report the grid built, the scan length and the compile time."""
    num_envs, n_agents = case["num_envs"], case["num_agents"]
    env = make_env(case)
    length = scan_length(num_envs, n_agents)
    start = time.perf_counter()
    reset = jax.jit(env.reset).lower(jax.random.split(jax.random.PRNGKey(seed), num_envs)).compile()
    state, timestep = reset(jax.random.split(jax.random.PRNGKey(seed), num_envs))
    blocks = jax.random.randint(jax.random.PRNGKey(seed + 1), (BLOCKS, length, num_envs, n_agents), 0, N_ACTIONS)
    play = compiled_play(env, state, timestep.observation.agents_view, blocks[0])
    compile_seconds = time.perf_counter() - start
    driver = steps(play, state, timestep.observation.agents_view, blocks, length * num_envs * n_agents)
    result = timed_rate(driver, seconds, warmup)
    height, width = env.unwrapped.grid_size
    view = timestep.observation.agents_view
    result.update(
        case=case["name"], column="jumanji", compile_seconds=compile_seconds, grid=[height, width],
        obs_bytes=view.dtype.itemsize * view.shape[-1],
        detail=f"RobotWarehouse {height}x{width}, {n_agents} agents, K = {num_envs}, scan of {length} "
               f"step(s) per call ({versions('jumanji', 'jax', 'jaxlib')}, {jax.default_backend()})",
    )
    return [result]


if __name__ == "__main__":
    serve(measure)
