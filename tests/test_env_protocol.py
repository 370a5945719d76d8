"""Calls out of protocol order, and grids too big to build, fail with a clear error.

Before ``reset()`` every method that needs an episode raises
``RuntimeError("call reset() before <method>()")`` in both forms (never an
``AttributeError`` from deep inside, nor a silent empty result); once every robot
is done, ``step`` (both forms) and ``last`` raise ``RuntimeError("the episode is
over ...")``. A grid over ``MAX_CELLS`` cells is refused before anything is
allocated.
"""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.utils import parallel_to_aec

import warehouse_env
from warehouse_env import WarehouseConfig, config, paper_case

AEC_FACTORIES = [warehouse_env.env, warehouse_env.raw_env]
ALL_FACTORIES = [*AEC_FACTORIES, warehouse_env.parallel_env]
ONE_MOVE = "A a"
"""1 x 2: robot_0 delivers with its first move (0, right)."""


def _first_agent(env):
    return next(iter(env.agent_iter()))


# name, the call; each must raise "call reset() before <name>()"
AEC_CALLS = [
    ("last", lambda env: env.last()),
    ("last", lambda env: env.last(observe=False)),
    ("agent_iter", _first_agent),
    ("step", lambda env: env.step(0)),
    ("observe", lambda env: env.observe("robot_0")),
    ("state", lambda env: env.state()),
    ("render", lambda env: env.render()),
    ("episode_summary", lambda env: env.episode_summary()),
]
PARALLEL_CALLS = [
    ("step", lambda env: env.step({"robot_0": 0})),
    ("observe", lambda env: env.observe("robot_0")),
    ("state", lambda env: env.state()),
    ("render", lambda env: env.render()),
    ("episode_summary", lambda env: env.episode_summary()),
]


@pytest.mark.parametrize("factory", AEC_FACTORIES)
@pytest.mark.parametrize(("name", "call"), AEC_CALLS, ids=[f"{c[0]}-{k}" for k, c in enumerate(AEC_CALLS)])
def test_aec_call_before_reset(factory, name, call):
    env = factory(paper_case(1), render_mode="ansi")
    with pytest.raises(RuntimeError, match=rf"^call reset\(\) before {name}\(\)$"):
        call(env)
    env.reset(seed=0)
    call(env)  # the same call works once the env is reset


@pytest.mark.parametrize(("name", "call"), PARALLEL_CALLS, ids=[c[0] for c in PARALLEL_CALLS])
def test_parallel_call_before_reset(name, call):
    env = warehouse_env.parallel_env(paper_case(1), render_mode="ansi")
    with pytest.raises(RuntimeError, match=rf"^call reset\(\) before {name}\(\)$"):
        call(env)
    env.reset(seed=0)
    call(env)


@pytest.mark.parametrize("factory", ALL_FACTORIES)
def test_what_needs_no_episode_works_before_reset(factory):
    env = factory(paper_case(2))
    assert env.agents == [] and env.num_agents == 0 and env.max_num_agents == 2
    assert env.observation_space("robot_1").shape == (10, 10)
    assert env.action_space("robot_1").n == 4
    env.close()


def test_agent_iter_made_before_reset_is_iterated_after_it():
    env = warehouse_env.env(WarehouseConfig.from_ascii(ONE_MOVE))
    agents = env.agent_iter()
    env.reset(seed=0)
    seen = []
    for agent in agents:
        seen.append(agent)
        _, _, terminated, truncated, _ = env.last()
        env.step(None if terminated or truncated else 0)
    assert seen == ["robot_0", "robot_0"]


# --- after the episode ---------------------------------------------------------------------------

EPISODE_OVER = r"^the episode is over \(env\.agents is empty\): call reset\(\)$"


def _finish_aec(env):
    for _ in env.agent_iter():
        _, _, terminated, truncated, _ = env.last()
        env.step(None if terminated or truncated else 0)
    assert env.agents == []


def _finish_parallel(env):
    while env.agents:
        env.step(dict.fromkeys(env.agents, 0))


# with action 0 (right) for every robot: robot_0 delivers on ONE_MOVE; on the preset none gets near its goal
ENDINGS = {
    "delivered": WarehouseConfig.from_ascii(ONE_MOVE),
    "truncated": paper_case(2, max_cycles=3),
    "fixed agents": paper_case(2, max_cycles=3, fixed_agents=True),
}


@pytest.mark.parametrize("factory", AEC_FACTORIES)
@pytest.mark.parametrize("ending", ENDINGS.values(), ids=ENDINGS)
def test_aec_step_and_last_after_the_episode(factory, ending):
    env = factory(ending)
    env.reset(seed=0)
    _finish_aec(env)
    for call in (lambda: env.step(0), lambda: env.step(None), env.last, lambda: env.last(observe=False)):
        with pytest.raises(RuntimeError, match=EPISODE_OVER):
            call()
    assert list(env.agent_iter()) == []
    env.reset(seed=0)
    assert env.agents == ending.agents and env.last()[2:4] == (False, False)


@pytest.mark.parametrize("ending", ENDINGS.values(), ids=ENDINGS)
def test_parallel_step_after_the_episode(ending):
    """A step with actions is refused; an empty one (SuperSuit's black_death sends it) returns empty dicts."""
    env = warehouse_env.parallel_env(ending)
    env.reset(seed=0)
    _finish_parallel(env)
    state = env.state().copy()
    summary, cycle = env.episode_summary(), env.cycle
    for actions in (dict.fromkeys(ending.agents, 0), {"robot_0": 0}, {"robot_9": 0}, None, []):
        with pytest.raises(RuntimeError, match=EPISODE_OVER):
            env.step(actions)
    for _ in range(2):
        assert env.step({}) == ({}, {}, {}, {}, {})
    assert env.agents == [] and env.cycle == cycle
    np.testing.assert_array_equal(env.state(), state)
    assert env.episode_summary() == summary, "neither the refused steps nor the empty ones changed anything"
    observations, _ = env.reset(seed=0)
    assert env.agents == ending.agents and set(observations) == set(ending.agents)


@pytest.mark.parametrize("ending", ENDINGS.values(), ids=ENDINGS)
def test_parallel_to_aec_never_steps_the_finished_env(ending):
    """PettingZoo's conversion retires the robots with None steps of its own, so it never meets the error."""
    env = parallel_to_aec(warehouse_env.parallel_env(ending))
    env.reset(seed=0)
    _finish_aec(env)
    assert env.unwrapped.agents == []


# --- grid size -----------------------------------------------------------------------------------

TOO_BIG = (
    r"a grid of rows=1000000 x cols=1000000 has 1,000,000,000,000 cells, more than the 1,000,000 "
    r"of warehouse_env\.config\.MAX_CELLS \(1000 x 1000 for example\): use fewer rows or cols, "
    r"so that rows \* cols <= 1,000,000"
)

HUGE_GRIDS = [
    ("config", lambda: WarehouseConfig(rows=10**6, cols=10**6, obstacles=(), spawns=[(0, 0)], goals=[(9, 9)])),
    ("config with the default map", lambda: WarehouseConfig(rows=10**6, cols=10**6)),
    ("random", lambda: WarehouseConfig.random(10**6, 10**6, 4, seed=0)),
    ("random with numpy ints", lambda: WarehouseConfig.random(np.int64(10**6), np.int64(10**6), 4, seed=0)),
    ("paper_case", lambda: paper_case(5, rows=10**6, cols=10**6)),
    ("env", lambda: warehouse_env.env(rows=10**6, cols=10**6)),
    ("parallel_env", lambda: warehouse_env.parallel_env(rows=10**6, cols=10**6)),
]


@pytest.fixture
def nothing_allocated(monkeypatch):
    """Fail where a config would allocate a grid over ``MAX_CELLS``: the random draw or the obstacle mask."""
    draw, mask = config.random_map, WarehouseConfig.obstacle_mask

    def checked_draw(rows, cols, *args):
        assert rows * cols <= config.MAX_CELLS, f"a {rows}x{cols} map was drawn before the size check"
        return draw(rows, cols, *args)

    def checked_mask(self):
        assert self.rows * self.cols <= config.MAX_CELLS, f"a {self.rows}x{self.cols} mask was built before the size check"
        return mask(self)

    monkeypatch.setattr(config, "random_map", checked_draw)
    monkeypatch.setattr(WarehouseConfig, "obstacle_mask", checked_mask)


@pytest.mark.parametrize("build", [g[1] for g in HUGE_GRIDS], ids=[g[0] for g in HUGE_GRIDS])
def test_a_huge_grid_is_refused_before_anything_is_allocated(build, nothing_allocated):
    with pytest.raises(ValueError, match=TOO_BIG):
        build()


@pytest.mark.parametrize(("rows", "cols"), [(3, 5), (1, 13), (13, 1), (4, 4)])
def test_the_limit_counts_cells_not_sides(rows, cols, monkeypatch, nothing_allocated):
    monkeypatch.setattr(config, "MAX_CELLS", 12)
    message = rf"rows={rows} x cols={cols} has {rows * cols} cells, more than the 12 .* rows \* cols <= 12"
    with pytest.raises(ValueError, match=message):
        WarehouseConfig(rows=rows, cols=cols, obstacles=(), spawns=[(0, 0)], goals=[(0, 0)])
    with pytest.raises(ValueError, match=message):
        WarehouseConfig.random(rows, cols, 1, seed=0)


@pytest.mark.parametrize(("rows", "cols"), [(3, 4), (1, 12), (12, 1)])
def test_grids_of_max_cells_are_built(rows, cols, monkeypatch):
    monkeypatch.setattr(config, "MAX_CELLS", 12)
    last = (rows - 1, cols - 1)
    assert WarehouseConfig(rows=rows, cols=cols, obstacles=(), spawns=[(0, 0)], goals=[last]).rows == rows
    assert WarehouseConfig.random(rows, cols, 2, seed=0).cols == cols


def test_the_default_limit_builds_a_1000_by_1000_warehouse():
    assert config.MAX_CELLS == 1_000_000
    big = WarehouseConfig(rows=1000, cols=1000, obstacles=((500, 500),), spawns=[(0, 0)], goals=[(999, 999)],
                          max_cycles=2)
    env = warehouse_env.parallel_env(big)
    observations, _ = env.reset(seed=0)
    assert observations["robot_0"].shape == (1000, 1000)
    with pytest.raises(ValueError, match=r"rows=1000 x cols=1001 has 1,001,000 cells"):
        WarehouseConfig(rows=1000, cols=1001, obstacles=(), spawns=[(0, 0)], goals=[(999, 999)])
