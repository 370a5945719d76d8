"""The warehouse's rules, written as ASCII maps with their expected outcomes.

Every test drives the env through the public API (``warehouse_env.env``,
``parallel_env``, ``WarehouseConfig.from_ascii``). Maps are non-square where a
row/column mix-up could hide. Actions: 0 right, 1 left, 2 up, 3 down.
"""

from __future__ import annotations

import copy
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

import warehouse_env
from warehouse_env import WarehouseConfig, paper_case
from warehouse_env.core import BLOCKED, DELTAS, Warehouse, open_moves, shortest_distances
from warehouse_env.render import CELL_PIXELS, PALETTE

RIGHT, LEFT, UP, DOWN = 0, 1, 2, 3
DOCS = Path(__file__).resolve().parents[1] / "docs" / "environment.md"


def make(text: str, **fields) -> warehouse_env.WarehouseEnv:
    """An AEC env on an ASCII map, reset with seed 0."""
    env = warehouse_env.env(WarehouseConfig.from_ascii(text, **fields))
    env.reset(seed=0)
    return env


def play(env, actions) -> list[tuple[str, float]]:
    """Step ``actions`` for the acting robots in turn (None for finished ones).

    Returns ``(agent, reward)`` per action, the reward read from ``env.rewards``
    right after the step. Stops when the actions run out or the episode ends.
    """
    log = []
    pending = list(actions)
    for agent in env.agent_iter():
        _, _, terminated, truncated, _ = env.last()
        if terminated or truncated:
            env.step(None)
            continue
        if not pending:
            break
        env.step(pending.pop(0))
        log.append((agent, env.rewards[agent]))
    assert not pending, f"the episode ended with actions {pending} left"
    return log


def cells(env) -> list:
    """Each robot's cell read from ``state()`` (code i + 1), None once removed from the grid."""
    state = env.state()
    found = [np.argwhere(state == i + 1) for i in range(len(env.possible_agents))]
    return [tuple(int(x) for x in where[0]) if len(where) else None for where in found]


# --- single moves ------------------------------------------------------------------------------

MOVES = [
    # name, map, robot_0's action, its position afterwards, reward, collisions, delivered
    ("moves right", "A . .\n. . a", RIGHT, (0, 1), -0.1, 0, False),
    ("moves left", ". A .\n. . a", LEFT, (0, 0), -0.1, 0, False),
    ("moves up", ". . .\nA . a", UP, (0, 0), -0.1, 0, False),
    ("moves down", "A . .\n. . a", DOWN, (1, 0), -0.1, 0, False),
    ("blocked by the left wall", "A . .\n. . a", LEFT, (0, 0), -2.0, 1, False),
    ("blocked by the top wall", "A . .\n. . a", UP, (0, 0), -2.0, 1, False),
    ("blocked by the right wall", ". . A\na . .", RIGHT, (0, 2), -2.0, 1, False),
    ("blocked by the bottom wall", "a . .\n. . A", DOWN, (1, 2), -2.0, 1, False),
    ("blocked by an obstacle", "A # .\n. . a", RIGHT, (0, 0), -2.0, 1, False),
    ("blocked by an obstacle below", "A . .\n# . a", DOWN, (0, 0), -2.0, 1, False),
    ("blocked by a robot", "A B .\n. a b", RIGHT, (0, 0), -2.0, 1, False),
    ("delivers", "A a .\n. . .", RIGHT, (0, 1), 10.0, 0, True),
]


@pytest.mark.parametrize(
    ("text", "action", "expected", "reward", "collisions", "delivered"),
    [case[1:] for case in MOVES],
    ids=[case[0] for case in MOVES],
)
def test_single_move(text, action, expected, reward, collisions, delivered):
    env = make(text)
    env.step(action)
    info = env.infos["robot_0"]
    assert info["position"] == expected
    assert env.rewards["robot_0"] == pytest.approx(reward)
    assert (info["collisions"], info["moves"], info["delivered"]) == (collisions, 1, delivered)


# --- whole cycles: the order of the robots is part of the dynamics -------------------------------

CYCLES = [
    # name, map, fields, actions of one cycle in turn order, positions afterwards, rewards
    (
        "the first robot takes a contested cell",
        "A . B\n. a .\nb . .", {}, [RIGHT, LEFT], [(0, 1), (0, 2)], [-0.1, -2.0],
    ),
    (
        "a later robot enters a cell vacated earlier in the cycle",
        "A B . .\n. . a b", {}, [DOWN, LEFT], [(1, 0), (0, 0)], [-0.1, -0.1],
    ),
    (
        "an earlier robot is blocked by one that moves away later",
        "A B .\n. a b", {}, [RIGHT, RIGHT], [(0, 0), (0, 2)], [-2.0, -0.1],
    ),
    (
        "two robots cannot swap",
        "A B .\n. b a", {}, [RIGHT, LEFT], [(0, 0), (0, 1)], [-2.0, -2.0],
    ),
    (
        "a parked robot blocks its delivery point",
        "A a B\n. . b", {}, [RIGHT, LEFT], [(0, 1), (0, 2)], [10.0, -2.0],
    ),
    (
        "a removed robot frees its delivery point",
        "A a B\n. . b", {"finished": "remove"}, [RIGHT, LEFT], [None, (0, 1)], [10.0, -0.1],
    ),
]


@pytest.mark.parametrize(
    ("text", "fields", "actions", "positions", "rewards"),
    [case[1:] for case in CYCLES],
    ids=[case[0] for case in CYCLES],
)
def test_one_cycle(text, fields, actions, positions, rewards):
    env = make(text, **fields)
    log = play(env, actions)
    assert [r for _, r in log] == pytest.approx(rewards)
    assert cells(env) == positions


@pytest.mark.parametrize(("finished", "drawn"), [("park", ". a B\n. . b\n"), ("remove", ". . B\n. . b\n")])
def test_a_finished_robot_parks_or_leaves_the_grid(finished, drawn):
    env = make("A a B\n. . b", finished=finished, render_mode="ansi")
    env.step(RIGHT)
    assert env.render() == drawn
    assert env.state()[0, 1] == (1 if finished == "park" else 0)


def test_a_later_robot_observes_an_earlier_robots_new_position():
    env = make("A . .\nB . .\n. a b")
    env.step(RIGHT)
    assert env.agent_selection == "robot_1"
    obs = env.last()[0]
    expected = np.array([[0, 2, 0], [1, 0, 0], [0, 0, 0]], dtype=np.int8)
    np.testing.assert_array_equal(obs, expected)


# --- rewards -------------------------------------------------------------------------------------

REWARD_TABLES = [
    # fields, rewards of (move, blocked, delivered)
    ({}, (-0.1, -2.0, 10.0)),
    ({"reward_move": -1, "reward_blocked": -5, "reward_delivered": 3}, (-1.0, -5.0, 3.0)),
    ({"reward_move": 0.25, "reward_blocked": 0, "reward_delivered": 100}, (0.25, 0.0, 100.0)),
]


@pytest.mark.parametrize(("fields", "table"), REWARD_TABLES)
def test_reward_table(fields, table):
    env = make("A . a\n. . .", **fields)
    log = play(env, [UP, RIGHT, RIGHT])
    assert [r for _, r in log] == pytest.approx([table[1], table[0], table[2]])
    assert env.episode_summary()["returns"]["robot_0"] == pytest.approx(sum(table))


SHAPING = [
    # name, map, action, expected reward with reward_closer=0.5
    ("closer", ". A . a", RIGHT, -0.1 + 0.5),
    ("further", ". A . a", LEFT, -0.1 - 0.5),
    ("blocked: no shaping", "A . . a", LEFT, -2.0),
    ("delivery", ". . A a", RIGHT, 10.0 + 0.5),
    # Around the obstacle the path distance falls from 4 to 3 although the
    # straight-line distance grows: the shaping uses path distances.
    ("around an obstacle", "A # a\n. . .", DOWN, -0.1 + 0.5),
]


@pytest.mark.parametrize(("text", "action", "reward"), [c[1:] for c in SHAPING], ids=[c[0] for c in SHAPING])
def test_reward_closer_shaping(text, action, reward):
    env = make(text, reward_closer=0.5)
    env.step(action)
    assert env.rewards["robot_0"] == pytest.approx(reward)


def test_best_return_of_one_robot_on_paper_case_1_is_8_3_in_18_moves():
    config = paper_case(1)
    obstacles = np.zeros((config.rows, config.cols), dtype=bool)
    for cell in config.obstacles:
        obstacles[cell] = True
    dist = shortest_distances(obstacles, config.goals[0])
    assert dist[config.spawns[0]] == 18
    env = warehouse_env.env(config)
    env.reset(seed=0)
    total, moves = 0.0, 0
    for _ in env.agent_iter():
        _, reward, terminated, truncated, info = env.last()
        total += reward
        if terminated or truncated:
            assert terminated and not truncated
            assert "episode" not in info and info["return"] == pytest.approx(total)
            summary = env.episode_summary()
            env.step(None)
            continue
        r, c = info["position"]
        action = next(
            a for a, (dr, dc) in enumerate(DELTAS)
            if 0 <= r + dr < config.rows and 0 <= c + dc < config.cols and dist[r + dr, c + dc] == dist[r, c] - 1
        )
        env.step(action)
        moves += 1
    assert total == pytest.approx(8.3)
    assert moves == 18
    assert summary["success"] is True
    assert (summary["makespan"], summary["sum_of_costs"], summary["cycles"]) == (18, 18, 18)
    assert summary["returns"]["robot_0"] == pytest.approx(8.3)
    assert summary["collisions"]["robot_0"] == 0
    assert env.agents == []


# --- episode end ---------------------------------------------------------------------------------

def test_a_robot_arriving_mid_cycle_is_terminated_at_the_end_of_the_cycle():
    env = make("A a .\n. B b")
    env.step(RIGHT)  # robot_0 delivers on the first turn of the cycle
    assert env.agent_selection == "robot_1"
    assert env.terminations["robot_0"] is False, "flagged only at the end of the cycle"
    env.step(UP)
    assert env.agent_selection == "robot_0"
    obs, reward, terminated, truncated, info = env.last()
    assert (reward, terminated, truncated, info["delivered"]) == (10.0, True, False, True)
    assert "episode" not in info, "robot_1 is still acting: the episode is not over"
    env.step(None)
    assert env.agents == ["robot_1"]
    assert "robot_0" not in env.terminations and "robot_0" not in env.infos
    assert env.agent_selection == "robot_1"
    env.step(DOWN)
    assert env.agent_selection == "robot_1", "robot_1 is now alone in the cycle"


def test_termination_when_all_delivered():
    env = make("A a\nB b")
    log = play(env, [RIGHT, RIGHT])
    assert log == [("robot_0", 10.0), ("robot_1", 10.0)]
    assert env.agents == []
    summary = env.episode_summary()
    assert summary["success"] is True and summary["makespan"] == 1 and summary["sum_of_costs"] == 2
    assert summary["delivered"] == {"robot_0": True, "robot_1": True}


@pytest.mark.parametrize("fixed_agents", [False, True])
def test_truncation_at_max_cycles_is_never_termination(fixed_agents):
    env = make("A . . a\n. B . b", max_cycles=3, fixed_agents=fixed_agents)
    flags = {}
    for agent in env.agent_iter():
        _, _, terminated, truncated, info = env.last()
        if terminated or truncated:
            flags[agent] = (terminated, truncated, env.episode_summary())
            env.step(None)
        else:
            env.step(LEFT if agent == "robot_0" else DOWN)  # both into a wall
    assert set(flags) == {"robot_0", "robot_1"}
    for terminated, truncated, summary in flags.values():
        assert (terminated, truncated) == (False, True)
        assert summary["success"] is False and summary["makespan"] is None and summary["sum_of_costs"] is None
        assert summary["cycles"] == 3 and summary["collisions"] == {"robot_0": 3, "robot_1": 3}


def test_truncation_in_the_parallel_form():
    env = warehouse_env.parallel_env(WarehouseConfig.from_ascii("A . . a\n. B . b", max_cycles=2))
    env.reset(seed=0)
    for cycle in (1, 2):
        _, _, terminations, truncations, infos = env.step({a: LEFT for a in env.agents})
        assert terminations == {"robot_0": False, "robot_1": False}
        assert truncations == dict.fromkeys(terminations, cycle == 2)
    assert env.agents == [] and env.episode_summary()["success"] is False
    assert all(set(info) == {"position", "delivery_point", "collisions", "moves", "delivered", "deliveries", "return"}
               for info in infos.values())


def test_the_parallel_form_ignores_actions_for_robots_that_have_left():
    """TorchRL's parallel wrapper sends an action for every robot, finished or not."""
    env = warehouse_env.parallel_env(WarehouseConfig.from_ascii("A a .\n. B b"))
    env.reset(seed=0)
    _, rewards, terminations, _, _ = env.step({"robot_0": RIGHT, "robot_1": DOWN})
    assert terminations == {"robot_0": True, "robot_1": False} and env.agents == ["robot_1"]
    _, rewards, terminations, _, _ = env.step({"robot_0": LEFT, "robot_1": RIGHT})
    assert rewards == {"robot_1": 10.0} and terminations == {"robot_1": True}
    assert env.state()[0, 1] == 1, "robot_0's action was ignored: it stays parked"


def test_a_robot_done_before_the_time_limit_is_terminated_not_truncated():
    env = make("A a .\n. . B\n. . b", max_cycles=2)
    flags = {}
    for agent in env.agent_iter():
        _, _, terminated, truncated, _ = env.last()
        if terminated or truncated:
            flags[agent] = (terminated, truncated)
            env.step(None)
        else:
            env.step(RIGHT)
    assert flags == {"robot_0": (True, False), "robot_1": (False, True)}


def test_fixed_agents_keep_finished_robots_as_no_ops():
    env = make("A a .\n. . B\n. . b", fixed_agents=True)
    log = play(env, [RIGHT, RIGHT, LEFT, LEFT, DOWN])
    assert [a for a, _ in log] == ["robot_0", "robot_1"] * 2 + ["robot_0"]
    assert [r for _, r in log] == pytest.approx([10.0, -2.0, 0.0, -0.1, 0.0])
    assert env.agents == ["robot_0", "robot_1"]
    assert env.terminations == {"robot_0": False, "robot_1": False}
    info = env.infos["robot_0"]
    assert (info["position"], info["moves"], info["delivered"]) == ((0, 1), 1, True)
    assert cells(env) == [(0, 1), (1, 1)]
    play(env, [DOWN, UP, RIGHT])  # robot_1 delivers at (2, 2): now everyone ends together
    assert env.agents == []
    summary = env.episode_summary()
    assert summary["moves"] == {"robot_0": 1, "robot_1": 4}
    assert summary["returns"]["robot_0"] == pytest.approx(10.0)
    assert summary["makespan"] == 4


def test_fixed_agents_end_together():
    env = make("A a .\n. . B\n. . b", fixed_agents=True)
    play(env, [RIGHT, RIGHT, UP])
    assert env.agent_selection == "robot_1" and env.terminations == {"robot_0": False, "robot_1": False}
    env.step(DOWN)  # robot_1 delivers at (2, 2)
    assert env.terminations == {"robot_0": True, "robot_1": True}
    assert env.episode_summary()["success"] is True


# --- infos ---------------------------------------------------------------------------------------

NONSQUARE = """
A . # . .
. . B . .
b # . . a
"""
"""3 x 5: robot_0 at (0, 0) delivers to (2, 4), robot_1 at (1, 2) to (2, 0)."""


@pytest.mark.parametrize("action_mask", [False, True])
def test_infos_per_robot(action_mask):
    env = make(NONSQUARE, action_mask=action_mask)
    keys = {"position", "delivery_point", "collisions", "moves", "delivered", "deliveries", "return"}
    if action_mask:
        keys.add("action_mask")
    assert all(set(info) == keys for info in env.infos.values())
    assert env.infos["robot_0"]["position"] == (0, 0)
    assert env.infos["robot_0"]["delivery_point"] == (2, 4)
    assert env.infos["robot_1"]["delivery_point"] == (2, 0)
    env.step(UP)  # blocked by the wall
    env.step(LEFT)
    info0, info1 = env.infos["robot_0"], env.infos["robot_1"]
    assert (info0["collisions"], info0["moves"], info0["position"]) == (1, 1, (0, 0))
    assert (info1["collisions"], info1["moves"], info1["position"]) == (0, 1, (1, 1))
    assert (info0["return"], info1["return"]) == (pytest.approx(-2.0), pytest.approx(-0.1))
    if action_mask:
        # order right, left, up, down; walls and obstacles count, robots do not
        assert info0["action_mask"].dtype == np.int8
        np.testing.assert_array_equal(info0["action_mask"], [1, 0, 0, 1])
        np.testing.assert_array_equal(info1["action_mask"], [1, 1, 1, 0])


# --- observations --------------------------------------------------------------------------------

def _planes(*cells_per_plane, shape):
    obs = np.zeros((len(cells_per_plane), *shape), dtype=np.float32)
    for k, cells in enumerate(cells_per_plane):
        for cell in cells:
            obs[(k, *cell)] = 1.0
    return obs


def test_paper_observation():
    env = make(NONSQUARE)
    expected = {
        "robot_0": [[1, 0, 3, 0, 0], [0, 0, 2, 0, 0], [0, 3, 0, 0, 0]],
        "robot_1": [[2, 0, 3, 0, 0], [0, 0, 1, 0, 0], [0, 3, 0, 0, 0]],
    }
    for agent, grid in expected.items():
        obs = env.observe(agent)
        assert obs.dtype == np.int8 and obs.shape == (3, 5)
        np.testing.assert_array_equal(obs, np.array(grid, dtype=np.int8))
        assert env.observation_space(agent).contains(obs)


def test_channels_observation():
    env = make(NONSQUARE, observation="channels")
    obstacles = [(0, 2), (2, 1)]
    expected = {
        "robot_0": _planes(obstacles, [(0, 0)], [(1, 2)], [(2, 4)], shape=(3, 5)),
        "robot_1": _planes(obstacles, [(1, 2)], [(0, 0)], [(2, 0)], shape=(3, 5)),
    }
    for agent, planes in expected.items():
        obs = env.observe(agent)
        assert obs.dtype == np.float32 and obs.shape == (4, 3, 5)
        np.testing.assert_array_equal(obs, planes)


def test_local_observation_blocks_outside_and_projects_the_goal():
    env = make(NONSQUARE, observation="local", view_radius=2)
    # robot_0 at (0, 0): window rows -2..2, cols -2..2; window index = cell + 2
    blocked0 = np.ones((5, 5), dtype=np.float32)
    blocked0[2:, 2:] = [[0, 0, 1], [0, 0, 0], [0, 1, 0]]
    local0 = np.stack([blocked0, _planes([(3, 4)], shape=(5, 5))[0], _planes([(4, 4)], shape=(5, 5))[0]])
    # robot_1 at (1, 2): window rows -1..3, cols 0..4; its goal (2, 0) lies inside
    blocked1 = np.array(
        [[1, 1, 1, 1, 1], [0, 0, 1, 0, 0], [0, 0, 0, 0, 0], [0, 1, 0, 0, 0], [1, 1, 1, 1, 1]], dtype=np.float32
    )
    local1 = np.stack([blocked1, _planes([(1, 0)], shape=(5, 5))[0], _planes([(3, 0)], shape=(5, 5))[0]])
    for agent, planes in {"robot_0": local0, "robot_1": local1}.items():
        obs = env.observe(agent)
        assert obs.dtype == np.float32 and obs.shape == (3, 5, 5)
        np.testing.assert_array_equal(obs, planes)


@pytest.mark.parametrize(
    ("start", "goal", "expected"),
    [
        ("A . . . . . .", (0, 6), (1, 2)),  # far right: on the right border
        (". . . . . . A", (0, 0), (1, 0)),  # far left
        (". . . A . . .", (0, 4), (1, 2)),  # next to it: inside the window
    ],
)
def test_local_view_goal_projection(start, goal, expected):
    env = make(start, goals=[goal], observation="local", view_radius=1)
    plane = env.observe("robot_0")[2]
    assert plane.sum() == 1.0 and plane[expected] == 1.0


# --- rendering -----------------------------------------------------------------------------------

def test_render_ansi():
    env = make(NONSQUARE, render_mode="ansi")
    assert env.render() == "A . # . .\n. . B . .\nb # . . a\n"
    env.step(RIGHT)
    assert env.render() == ". A # . .\n. . B . .\nb # . . a\n"


def test_render_rgb_array():
    env = make(NONSQUARE, render_mode="rgb_array")
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (3 * CELL_PIXELS, 5 * CELL_PIXELS, 3)

    def centre(f, r, c):
        return tuple(f[r * CELL_PIXELS + CELL_PIXELS // 2, c * CELL_PIXELS + CELL_PIXELS // 2])

    robot0, robot1, shelf, empty = centre(frame, 0, 0), centre(frame, 1, 2), centre(frame, 0, 2), centre(frame, 0, 1)
    assert len({robot0, robot1, shelf, empty}) == 4
    env.step(RIGHT)
    moved = env.render()
    assert centre(moved, 0, 1) == robot0 and centre(moved, 0, 0) == empty


def test_lifelong_renders_count_each_robots_deliveries():
    from warehouse_env.render import PIP

    fields = {"tasks": "lifelong", "task_cells": [(0, 1), (0, 3), (2, 1), (2, 3)], "observation": "channels"}
    text = make("A a . .\n. . . .\nB . b .", **fields, render_mode="ansi")
    image = make("A a . .\n. . . .\nB . b .", **fields, render_mode="rgb_array")
    assert text.render().endswith("\ndeliveries: A 0, B 0\n")
    pip = (CELL_PIXELS // 4 + 1 + 12, CELL_PIXELS + CELL_PIXELS // 4 + 1)  # robot_0's first pip, on (0, 1)
    colour = tuple(image.render()[pip])
    for env in (text, image):
        env.step(RIGHT)  # robot_0 delivers and gets a new delivery point at once
    world = text.unwrapped.world
    assert world.deliveries == [1, 0] and world.goals[0] != (0, 1)
    r, c = world.goals[0]
    drawn = text.render().splitlines()
    assert drawn[-1] == "deliveries: A 1, B 0" and drawn[r].split()[c] == "a"
    frame = image.render()
    assert tuple(frame[pip]) == PIP != colour
    assert tuple(frame[pip[0], pip[1] + 3]) == tuple(PALETTE[0])  # one pip: the next one's place is robot colour


# --- presets -------------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("case", "fields", "expected"),
    [
        (1, {"goals": [(5, 5)]}, {"goals": ((5, 5),), "obstacles": ((0, 4), (4, 9), (5, 0), (9, 5))}),
        (4, {"obstacles": [(3, 3)]}, {"obstacles": ((3, 3),), "spawns": ((0, 0), (0, 9), (9, 0), (9, 9))}),
        (2, {"max_cycles": 7}, {"max_cycles": 7, "goals": ((9, 9), (9, 0))}),
    ],
)
def test_paper_case_fields_override_the_preset(case, fields, expected):
    config = paper_case(case, **fields)
    assert {name: getattr(config, name) for name in expected} == expected


# --- copies -------------------------------------------------------------------------------------

@pytest.mark.parametrize("clone", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))], ids=["deepcopy", "pickle"])
@pytest.mark.parametrize("observation", ["paper", "channels", "local"])
def test_a_copied_env_plays_on_like_the_original(clone, observation):
    """Vector-env libraries clone envs (SuperSuit cloudpickles them); a clone must be independent and equal."""
    env = make(NONSQUARE, observation=observation)
    env.step(DOWN)
    twin = clone(env)
    for action in (RIGHT, DOWN, RIGHT, RIGHT, UP, RIGHT):
        agent = env.agent_selection
        env.step(action)
        twin.step(action)
        np.testing.assert_array_equal(twin.observe(agent), env.observe(agent))
        np.testing.assert_array_equal(twin.state(), env.state())
        assert twin.rewards == env.rewards
    twin.step(LEFT)
    assert twin.state().tolist() != env.state().tolist(), "the clone shares no state with the original"


# --- random maps ---------------------------------------------------------------------------------

def _map_of(env):
    return env.state().copy(), tuple(env.infos[a]["delivery_point"] for a in env.agents)


def test_random_maps_are_drawn_per_reset_reproducibly():
    def maps(seed, n):
        env = warehouse_env.env(paper_case(2), random_maps=0.2)
        env.reset(seed=seed)
        drawn = [_map_of(env)]
        for _ in range(n - 1):
            env.reset()
            drawn.append(_map_of(env))
        return drawn

    first, again, other = maps(7, 4), maps(7, 4), maps(8, 4)
    for (state_a, goals_a), (state_b, goals_b) in zip(first, again):
        np.testing.assert_array_equal(state_a, state_b)
        assert goals_a == goals_b
    assert len({m[0].tobytes() for m in first}) == 4, "each reset draws a new map"
    assert first[0][0].tobytes() != other[0][0].tobytes()
    for state, goals in first:
        obstacles = state == 3  # n_robots + 1 marks obstacles in state()
        for i, goal in enumerate(goals):
            spawn = tuple(int(x) for x in np.argwhere(state == i + 1)[0])
            assert shortest_distances(obstacles, goal)[spawn] > 0


# --- edge cases ---------------------------------------------------------------------------------

def _mask_from_state(state: np.ndarray, cell) -> list[int]:
    """The moves from ``cell`` that stay on the grid and off the obstacles of ``state()``."""
    rows, cols = state.shape
    obstacle = state.max()  # n_robots + 1 marks obstacles (every map below has some)
    mask = []
    for dr, dc in DELTAS:
        r, c = cell[0] + dr, cell[1] + dc
        mask.append(int(0 <= r < rows and 0 <= c < cols and state[r, c] != obstacle))
    return mask


def test_action_masks_follow_the_map_drawn_at_each_reset():
    env = warehouse_env.env(paper_case(5), random_maps=0.3, action_mask=True)
    for seed in (0, 1, None, None):
        env.reset(seed=seed)
        state = env.state()
        for _ in range(8):  # one cycle in, two robots per cycle move
            agent = env.agent_selection
            info = env.infos[agent]
            assert info["action_mask"].tolist() == _mask_from_state(state, info["position"]), (seed, agent)
            env.step(int(np.flatnonzero(info["action_mask"])[0]))
            state = env.state()


def test_action_mask_agrees_with_the_core_move_on_every_cell():
    """A move the mask allows is never blocked by the map; a move it forbids always is."""
    obstacles = WarehouseConfig.from_ascii("A . # . .\n# . . . #\n. . # a .").obstacle_mask()
    masks = open_moves(obstacles)
    assert masks.dtype == np.int8 and masks.shape == (3, 5, 4)
    for r, c in zip(*np.nonzero(~obstacles)):
        goal = (2, 3) if (r, c) != (2, 3) else (0, 0)
        for action in range(4):
            world = Warehouse(obstacles, [(int(r), int(c))], [goal])
            world.reset()
            outcome, _ = world.move(0, action)
            assert masks[r, c, action] == (outcome != BLOCKED), ((r, c), action)


def test_a_one_row_corridor_with_a_view_wider_than_the_grid():
    env = make("A . . a", observation="local", view_radius=5)
    blocked, robots, goal = env.observe("robot_0")
    assert blocked.shape == (11, 11)
    expected = np.ones((11, 11), dtype=np.float32)
    expected[5, 5:9] = 0.0  # the corridor's 4 cells, the robot at the centre
    np.testing.assert_array_equal(blocked, expected)
    assert not robots.any() and goal[5, 8] == 1.0 and goal.sum() == 1.0
    log = play(env, [RIGHT, RIGHT, RIGHT])
    assert [r for _, r in log] == pytest.approx([-0.1, -0.1, 10.0])
    assert env.agents == [] and env.episode_summary()["makespan"] == 3


def test_one_cycle_episode_truncates_every_robot():
    env = warehouse_env.env(paper_case(5), max_cycles=1)
    env.reset(seed=0)
    ends = {}
    for agent in env.agent_iter():
        _, _, terminated, truncated, info = env.last()
        if terminated or truncated:
            ends[agent] = (terminated, truncated, env.episode_summary()["cycles"])
            env.step(None)
        else:
            env.step(DOWN if agent in ("robot_0", "robot_1") else UP)
    assert ends == dict.fromkeys(env.possible_agents, (False, True, 1))


def test_removed_robots_with_fixed_agents():
    """finished="remove" with fixed_agents=True: the robot leaves the grid but stays in agents as a no-op."""
    env = make(". A a . B\n. . . . b", finished="remove", fixed_agents=True)
    play(env, [RIGHT, LEFT])  # robot_0 delivers at (0, 2) and leaves the grid; robot_1 moves to (0, 3)
    assert env.agents == ["robot_0", "robot_1"] and cells(env) == [None, (0, 3)]
    assert env.observe("robot_0").tolist() == [[0, 0, 1, 2, 0], [0, 0, 0, 0, 0]]  # itself on its delivery point
    log = play(env, [UP, LEFT])  # robot_0's action is ignored; robot_1 walks through the freed cell
    assert log == [("robot_0", 0.0), ("robot_1", pytest.approx(-0.1))]
    assert cells(env) == [None, (0, 2)] and env.infos["robot_0"]["moves"] == 1
    play(env, [RIGHT, DOWN, RIGHT, RIGHT, RIGHT, RIGHT])  # robot_1: (1, 2), (1, 3), (1, 4) = b
    assert env.agents == []
    summary = env.episode_summary()
    assert summary["success"] and summary["moves"] == {"robot_0": 1, "robot_1": 5}


# --- the docstring and docs/environment.md must not drift ----------------------------------------

SECTIONS = ("Description", "Actions", "Observations", "Rewards", "Episode end", "Arguments")


def _docstring_sections(doc: str) -> dict[str, str]:
    lines = doc.splitlines()
    found, current = {}, None
    for line in lines:
        heading = line.strip().rstrip(":")
        if line.strip().endswith(":") and heading in SECTIONS:
            current = heading
            found[current] = []
        elif current is not None:
            found[current].append(line)
    return {name: " ".join(" ".join(body).split()) for name, body in found.items()}


def test_docs_embed_the_docstring_sections():
    sections = _docstring_sections(warehouse_env.WarehouseEnv.__doc__)
    assert set(sections) == set(SECTIONS)
    docs = " ".join(DOCS.read_text().split())
    for name, text in sections.items():
        assert text, f"docstring section {name} is empty"
        assert text in docs, f"docs/environment.md does not contain the docstring's {name} section verbatim"
        assert re.search(rf"#+ {name}\b", DOCS.read_text()), f"docs/environment.md has no heading {name}"


# --- observation formats for other libraries -------------------------------------------------------
@pytest.mark.parametrize("observation", ["paper", "channels", "local"])
def test_flatten_gives_the_mode_as_a_float32_vector(observation):
    plain, flat = (make(NONSQUARE, observation=observation, flatten=f) for f in (False, True))
    space = flat.observation_space("robot_0")
    assert space.dtype == np.float32 and space.shape == (int(np.prod(plain.observation_space("robot_0").shape)),)
    for action in (RIGHT, DOWN, LEFT, UP):
        for agent in plain.agents:
            obs = flat.observe(agent)
            assert obs.dtype == np.float32 and space.contains(obs)
            np.testing.assert_array_equal(obs, plain.observe(agent).astype(np.float32).ravel())
        plain.step(action)
        flat.step(action)


def test_mask_in_observation_is_pettingzoos_classic_dict():
    env = make(NONSQUARE, mask_in_observation=True, observation="channels")
    plain = make(NONSQUARE, observation="channels", action_mask=True)
    assert set(env.observation_space("robot_0").spaces) == {"observation", "action_mask"}
    assert "action_mask" not in env.infos["robot_0"], "the info mask is its own option"
    env.step(UP)
    plain.step(UP)
    obs = env.observe("robot_0")
    assert env.observation_space("robot_0").contains(obs)
    np.testing.assert_array_equal(obs["action_mask"], [1, 0, 0, 1])
    np.testing.assert_array_equal(obs["action_mask"], plain.infos["robot_0"]["action_mask"])
    np.testing.assert_array_equal(obs["observation"], plain.observe("robot_0"))
    obs["action_mask"][:] = 0
    np.testing.assert_array_equal(env.observe("robot_0")["action_mask"], [1, 0, 0, 1])  # a fresh copy
