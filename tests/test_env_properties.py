"""Properties of the warehouse over random small maps and random action sequences.

Hypothesis draws the map (``WarehouseConfig.random``), the options and the
actions; the examples are derandomised, so every run checks the same cases.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import warehouse_env
from warehouse_env import WarehouseConfig
from warehouse_env.core import shortest_distances
from warehouse_env.layouts import to_ascii

PROPERTY_SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


@st.composite
def configs(draw, **fixed):
    """A random solvable map of at most 5 x 6 with 1-3 robots, and random options."""
    rows = draw(st.integers(2, 5))
    cols = draw(st.integers(2, 6))
    n = draw(st.integers(1, min(3, rows * cols // 3)))
    fields = {
        "finished": draw(st.sampled_from(["park", "remove"])),
        "fixed_agents": draw(st.booleans()),
        "observation": draw(st.sampled_from(["paper", "channels", "local"])),
        "max_cycles": draw(st.integers(1, 30)),
        "random_maps": draw(st.sampled_from([None, None, 0.0, 0.2])),
        **fixed,
    }
    density = draw(st.sampled_from([0.0, 0.1, 0.25]))
    return WarehouseConfig.random(rows, cols, n, density, seed=draw(st.integers(0, 2**16)), **fields)


actions = st.lists(st.integers(0, 3), min_size=1, max_size=120)


def rollout(env, moves):
    """Play a reset AEC env to its end with ``moves`` (cycled) for the acting robots.

    Yields ``(agent, reward from last())`` after each step.
    """
    k = 0
    for agent in env.agent_iter():
        _, reward, terminated, truncated, _ = env.last()
        if terminated or truncated:
            env.step(None)
        else:
            env.step(moves[k % len(moves)])
            k += 1
        yield agent, reward


@PROPERTY_SETTINGS
@given(config=configs(), moves=actions, seed=st.integers(0, 1000))
def test_robots_stay_on_free_cells_and_never_share_one(config, moves, seed):
    env = warehouse_env.env(config)
    env.reset(seed=seed)
    n = config.n_robots
    for _ in rollout(env, moves):
        state = env.state()
        obstacles = state == n + 1
        codes, counts = np.unique(state[(state > 0) & ~obstacles], return_counts=True)
        assert (counts == 1).all(), "two robots share a cell"
        assert set(codes.tolist()) <= set(range(1, n + 1))
        for agent, info in env.infos.items():
            r, c = info["position"]
            assert 0 <= r < config.rows and 0 <= c < config.cols, f"{agent} left the grid"
            assert not obstacles[r, c], f"{agent} stands on an obstacle"
            i = env.possible_agents.index(agent)
            on_grid = not (info["delivered"] and config.finished == "remove")
            assert (state[r, c] == i + 1) == on_grid


@PROPERTY_SETTINGS
@given(
    config=configs(),
    table=st.tuples(*[st.sampled_from([-3.0, -0.5, 0.0, 1.0, 7.0])] * 3),
    closer=st.sampled_from([0.0, 0.0, 0.5]),
    moves=actions,
    seed=st.integers(0, 1000),
)
def test_return_is_the_outcome_counts_times_the_reward_table(config, table, closer, moves, seed):
    move, blocked, delivered = table
    config = dataclasses.replace(
        config, reward_move=move, reward_blocked=blocked, reward_delivered=delivered, reward_closer=closer
    )
    env = warehouse_env.env(config)
    env.reset(seed=seed)
    obstacles = env.state() == config.n_robots + 1
    start = {a: info["position"] for a, info in env.infos.items()}
    final = {}
    returns = dict.fromkeys(env.possible_agents, 0.0)
    for agent, reward in rollout(env, moves):
        returns[agent] += reward
        final.update(env.infos)
    for agent, ret in returns.items():
        info = final[agent]
        n_moved = info["moves"] - info["collisions"] - int(info["delivered"])
        expected = n_moved * move + info["collisions"] * blocked + int(info["delivered"]) * delivered
        if closer:  # the shaping telescopes: closer * (distance at the spawn - distance at the end)
            dist = shortest_distances(obstacles, info["delivery_point"])
            expected += closer * (dist[start[agent]] - dist[info["position"]])
        assert ret == pytest.approx(expected, abs=1e-9), "the rewards last() reported"
        assert env.episode_summary()["returns"][agent] == pytest.approx(expected, abs=1e-9)


def _aec_cycle(env, actions):
    """One cycle of the AEC env with ``actions`` for the robots acting in it, then the None steps."""
    acting = list(env.agents)
    rewards = {}
    for agent in acting:
        assert env.agent_selection == agent
        env.step(actions[agent])
        rewards[agent] = env.rewards[agent]
    result = (
        {a: env.observe(a) for a in acting},
        rewards,
        {a: env.terminations[a] for a in acting},
        {a: env.truncations[a] for a in acting},
        {a: dict(env.infos[a]) for a in acting},
    )
    while env.agents and (env.terminations[env.agent_selection] or env.truncations[env.agent_selection]):
        env.step(None)
    return result


@PROPERTY_SETTINGS
@given(config=configs(), moves=actions, seed=st.integers(0, 1000))
def test_aec_and_parallel_forms_give_the_same_trajectory(config, moves, seed):
    aec = warehouse_env.env(config)
    par = warehouse_env.parallel_env(config)
    aec.reset(seed=seed)
    obs, infos = par.reset(seed=seed)
    assert data_equivalence(obs, {a: aec.observe(a) for a in aec.agents})
    assert data_equivalence(infos, aec.infos)
    k = 0
    while par.agents:
        assert aec.agents == par.agents
        actions = {}
        for agent in par.agents:
            actions[agent] = moves[k % len(moves)]
            k += 1
        expected = _aec_cycle(aec, actions)
        got = par.step(actions)
        for name, a, b in zip(("observations", "rewards", "terminations", "truncations", "infos"), expected, got):
            assert data_equivalence(a, b), f"{name} differ in cycle {par.cycle}"
    assert aec.agents == []


@PROPERTY_SETTINGS
@given(
    rows=st.integers(1, 8),
    cols=st.integers(1, 8),
    n=st.integers(1, 4),
    density=st.sampled_from([0.0, 0.2, 0.4, 0.6, 0.8]),
    seed=st.integers(0, 2**32 - 1),
)
def test_random_maps_are_solvable(rows, cols, n, density, seed):
    try:
        config = WarehouseConfig.random(rows, cols, n, density, seed=seed)
    except ValueError as err:  # the only refusals: too few cells, or no solvable draw
        assert "distinct spawn and delivery cells" in str(err) or "could not draw" in str(err)
        return
    assert config == WarehouseConfig.random(rows, cols, n, density, seed=seed), "same seed, same map"
    assert len(set(config.spawns) | set(config.goals)) == 2 * n
    obstacles = config.obstacle_mask()
    for spawn, goal in zip(config.spawns, config.goals):
        assert shortest_distances(obstacles, goal)[spawn] > 0


@PROPERTY_SETTINGS
@given(config=configs())
def test_a_drawn_map_reads_back_as_the_same_config(config):
    text = to_ascii(config.rows, config.cols, config.obstacles, config.spawns, config.goals)
    fields = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    for name in ("rows", "cols", "obstacles", "spawns", "goals"):
        del fields[name]
    assert WarehouseConfig.from_ascii(text, **fields) == config


@PROPERTY_SETTINGS
@given(config=configs(random_maps=0.3), seed=st.integers(0, 1000))
def test_maps_drawn_at_reset_are_solvable(config, seed):
    env = warehouse_env.env(config)
    env.reset(seed=seed)
    for _ in range(3):
        state = env.state()
        obstacles = state == config.n_robots + 1
        for i, agent in enumerate(env.possible_agents):
            spawn = env.infos[agent]["position"]
            assert state[spawn] == i + 1
            assert shortest_distances(obstacles, env.infos[agent]["delivery_point"])[spawn] > 0
        env.reset()
