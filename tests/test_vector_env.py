"""The batch simulator against the envs: identical trajectories, clear errors, the docs' example.

Random episodes over a grid of configs (every observation mode, flatten and
the mask in the observation, park and remove, fixed_agents, action_mask,
random_maps, reward_closer, non-square maps, 64 robots) are played through
``vector_env`` and, side by side, through one ``parallel_env`` (for ``step``)
or one AEC ``env`` (for ``step_turn``) per warehouse; observations, rewards,
flags, positions, infos and episode summaries must be identical: the compiled
kernels against the core, the two executions of the rules.

The test plays a few hundred episodes; ``python tests/test_vector_env.py
--episodes 5000`` plays more (per config and batch size) through the same checks.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

import warehouse_env
from warehouse_env import WarehouseConfig, paper_case, vector, vector_buffers
from warehouse_env.batch import state as batch_state

DOCS = Path(__file__).resolve().parents[1] / "docs" / "vector_env.md"

CONFIGS = {
    "paper-case5": paper_case(5, max_cycles=25),
    "channels-remove-closer-3x5": WarehouseConfig.from_ascii(
        "A . # . a\n. B . . .\n. . b . #", observation="channels", finished="remove", reward_closer=0.5,
        max_cycles=30,
    ),
    "local1-fixed-mask-random-4x7": WarehouseConfig.random(
        4, 7, 3, 0.2, seed=1, observation="local", view_radius=1, fixed_agents=True, action_mask=True,
        random_maps=0.2, max_cycles=30,
    ),
    "local3-flat-masked-remove-random-closer-5x3": WarehouseConfig.random(
        5, 3, 2, 0.1, seed=2, observation="local", view_radius=3, flatten=True, mask_in_observation=True,
        finished="remove", fixed_agents=True, random_maps=0.1, reward_closer=1.0, max_cycles=25,
    ),
    "channels-masked-fixed-2x6": WarehouseConfig.from_ascii(
        "A B . . . .\n. . c b a C", observation="channels", mask_in_observation=True, fixed_agents=True,
        max_cycles=30,
    ),
    "paper-flat-64-robots-random-12x16": WarehouseConfig.random(
        12, 16, 64, 0.1, seed=3, flatten=True, action_mask=True, random_maps=0.1, max_cycles=6,
    ),
    "lifelong-wait-channels-masked-3x4": WarehouseConfig.from_ascii(
        "A . . .\n. # . a\nB . b .", tasks="lifelong", wait_action=True, observation="channels",
        mask_in_observation=True, max_cycles=40,
    ),
    "lifelong-local-mask-fixed-random-5x6": WarehouseConfig.random(
        5, 6, 3, 0.2, seed=4, tasks="lifelong", observation="local", view_radius=1, action_mask=True,
        fixed_agents=True, random_maps=0.2, max_cycles=30,
    ),
    "lifelong-wait-tasks-flat-4x4": WarehouseConfig.from_ascii(
        "A . . b\n. . # .\n. . . .\na . . B", tasks="lifelong", wait_action=True, observation="channels",
        flatten=True, task_cells=[(0, 0), (0, 3), (3, 0), (3, 3), (2, 1)], max_cycles=35,
    ),
    "oneshot-wait-paper-mask": paper_case(3, wait_action=True, action_mask=True, max_cycles=25),
}
LONG = {  # lifelong episodes of 2,000 cycles on small maps: hundreds of delivery points drawn in each
    "lifelong-wait-2000-cycles": WarehouseConfig.from_ascii(
        "A . .\n. # b\nB a .", tasks="lifelong", wait_action=True, observation="channels", max_cycles=2000,
    ),
    "lifelong-random-2000-cycles": WarehouseConfig.random(
        4, 4, 3, 0.1, seed=6, tasks="lifelong", wait_action=True, observation="local", random_maps=0.1,
        max_cycles=2000,
    ),
}


def assert_same(got, expected, what: str) -> None:
    """Equal values and dtypes (dict observations key by key)."""
    if isinstance(expected, dict):
        assert set(got) == set(expected), what
        for key in expected:
            assert_same(got[key], expected[key], f"{what}[{key}]")
        return
    expected = np.asarray(expected)
    assert got.dtype == expected.dtype, f"{what}: dtype {got.dtype} != {expected.dtype}"
    assert np.array_equal(got, expected), f"{what}: {got} != {expected}"


def row(observations, k: int):
    """Warehouse ``k``'s entry of a (possibly dict) batched observation."""
    return {key: value[k] for key, value in observations.items()} if isinstance(observations, dict) else observations[k]


def stacked(env) -> object:
    """Every robot's observation of ``env`` stacked in robot order (a dict of stacks for dict observations)."""
    observations = [env.observe(a) for a in env.possible_agents]
    if isinstance(observations[0], dict):
        return {key: np.stack([o[key] for o in observations]) for key in observations[0]}
    return np.stack(observations)


def check_live(vec, infos, k: int, env, step_infos: dict) -> None:
    """Warehouse ``k`` mid-episode: positions, the listed robots' infos, the summary."""
    assert_same(infos["position"][k], np.array(env.world.positions, dtype=np.int64), f"positions of {k}")
    for a, info in step_infos.items():
        i = env.possible_agents.index(a)
        for key, value in info.items():
            assert_same(infos[key][k, i], np.asarray(value, dtype=infos[key].dtype), f"info {key} of {a} in {k}")
    assert vec.episode_summary(k) == env.episode_summary()


DELIVERIES: list[int] = []
"""The deliveries of every episode the checks below saw end (the long lifelong test reads them)."""


def check_final(infos, k: int, env) -> None:
    """Warehouse ``k`` just ended: the final observations and the episode summary."""
    assert infos["episode_end"][k]
    final = infos["final_observation"][k]
    if "final_action_mask" in infos:
        final = {"observation": final, "action_mask": infos["final_action_mask"][k]}
    assert_same(final, stacked(env), f"final observations of {k}")
    summary = env.episode_summary()
    DELIVERIES.append(sum(summary["deliveries"].values()))
    agents = env.possible_agents
    for key, name in (("returns", "return"), ("moves", "moves"), ("collisions", "collisions"),
                      ("delivered", "delivered"), ("deliveries", "deliveries")):
        assert infos[f"final_{name}"][k].tolist() == [summary[key][a] for a in agents], key
    for key in ("success", "cycles", "makespan", "sum_of_costs", "throughput"):
        value = summary[key]
        assert infos[f"final_{key}"][k] == (-1 if value is None else value), key


def play_parallel(config, num_envs: int, seed: int, episodes: int) -> int:
    """Play until ``episodes`` episodes have ended in all; return how many did."""
    vec = warehouse_env.vector_env(config, num_envs=num_envs, seed=seed)
    envs = [warehouse_env.parallel_env(config) for _ in range(num_envs)]
    observations, infos = vec.reset()
    for k, env in enumerate(envs):
        _, step_infos = env.reset(seed=seed + k)
        assert_same(row(observations, k), stacked(env), f"first observations of {k}")
        check_live(vec, infos, k, env, step_infos)
    rng = np.random.default_rng(seed)
    ended = 0
    while ended < episodes:
        actions = rng.integers(0, config.n_actions, (num_envs, config.n_robots))
        observations, rewards, terminations, truncations, infos = vec.step(actions)
        for k, env in enumerate(envs):
            agents = list(env.agents)
            assert infos["active"][k].tolist() == [a in agents for a in env.possible_agents]
            _, rew, term, trunc, step_infos = env.step({a: int(actions[k, env.possible_agents.index(a)])
                                                        for a in agents})
            for got, expected in ((rewards, rew), (terminations, term), (truncations, trunc)):
                assert got[k].tolist() == [expected.get(a, got.dtype.type(0)) for a in env.possible_agents]
            if env.agents:
                assert not infos["episode_end"][k]
                check_live(vec, infos, k, env, step_infos)
            else:
                check_final(infos, k, env)
                ended += 1
                _, step_infos = env.reset()
            assert_same(row(observations, k), stacked(env), f"observations of {k}")
    return ended


def play_turns(config, num_envs: int, seed: int, episodes: int) -> int:
    """Turn by turn against one AEC env per warehouse; return how many episodes ended."""
    vec = warehouse_env.vector_env(config, num_envs=num_envs, seed=seed)
    envs = [warehouse_env.env(config) for _ in range(num_envs)]
    vec.reset()
    for k, env in enumerate(envs):
        env.reset(seed=seed + k)
    rng = np.random.default_rng(seed)
    ended = 0
    while ended < episodes:
        actions = rng.integers(0, config.n_actions, num_envs)
        expected = []
        for k, env in enumerate(envs):
            assert vec._state.turn[k] == env.possible_agents.index(env.agent_selection)
            env.step(int(actions[k]))
            expected.append((dict(env.rewards), dict(env.terminations), dict(env.truncations), dict(env.infos)))
            while env.agents and (env.terminations[env.agent_selection] or env.truncations[env.agent_selection]):
                env.step(None)
        observations, rewards, terminations, truncations, infos = vec.step_turn(actions)
        for k, (env, (rew, term, trunc, step_infos)) in enumerate(zip(envs, expected)):
            for got, want in ((rewards, rew), (terminations, term), (truncations, trunc)):
                assert got[k].tolist() == [want.get(a, got.dtype.type(0)) for a in env.possible_agents]
            if env.agents:
                check_live(vec, infos, k, env, step_infos)
            else:
                check_final(infos, k, env)
                ended += 1
                env.reset()
            assert infos["agent"][k] == env.possible_agents.index(env.agent_selection)
            assert_same(row(observations, k), env.observe(env.agent_selection), f"turn observation of {k}")
    return ended


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize(
    ("play", "num_envs", "episodes"),
    [(play_parallel, 1, 40), (play_parallel, 37, 40), (play_turns, 1, 12), (play_turns, 5, 12)],
    ids=["step-K1", "step-K37", "step_turn-K1", "step_turn-K5"],
)
def test_the_simulator_follows_the_envs(name, play, num_envs, episodes):
    """``step`` against parallel envs, ``step_turn`` against AEC envs (64 robots: fewer, longer episodes)."""
    config = CONFIGS[name]
    episodes = max(1, episodes // 13) if config.n_robots > 8 else episodes
    assert play(config, num_envs, seed=11, episodes=episodes) >= episodes


@pytest.mark.parametrize("name", sorted(LONG))
@pytest.mark.parametrize(("play", "num_envs"), [(play_parallel, 1), (play_parallel, 37), (play_turns, 1),
                                                (play_turns, 5)], ids=["step-K1", "step-K37", "step_turn-K1",
                                                                       "step_turn-K5"])
def test_long_lifelong_episodes_draw_the_envs_delivery_points(name, play, num_envs):
    """2,000-cycle lifelong episodes, 50 to hundreds of deliveries each: the same delivery points drawn."""
    DELIVERIES.clear()
    assert play(LONG[name], num_envs, seed=11, episodes=num_envs) >= num_envs
    assert len(DELIVERIES) >= num_envs and min(DELIVERIES) >= 50, DELIVERIES


def outputs(result) -> list:
    """A step's returned arrays in a fixed order (dicts key by key), copied."""
    return [a.copy() for item in result for a in ([item[k] for k in sorted(item)] if isinstance(item, dict) else [item])]


def test_the_backend_is_numba_and_the_retired_numpy_backend_is_explained():
    assert warehouse_env.vector_env(num_envs=1).backend == "numba"
    assert warehouse_env.vector_env(num_envs=1, backend="numba").backend == "numba"
    for retired in ("numpy", "jax"):
        with pytest.raises(ValueError, match="backend must be None or 'numba' .*the numpy backend was retired"):
            warehouse_env.vector_env(num_envs=1, backend=retired)


def test_reset_seed_reproduces_the_maps_and_none_goes_on():
    vec = warehouse_env.vector_env(CONFIGS["local1-fixed-mask-random-4x7"], num_envs=4, seed=3)
    first = vec.reset()[0].copy()
    assert not np.array_equal(first[0], first[1]), "warehouses must draw different maps"
    assert not np.array_equal(vec.reset()[0], first), "reset() without a seed must go on with the generators"
    assert np.array_equal(vec.reset(seed=3)[0], first)


def test_step_and_step_turn_mix_only_at_cycle_boundaries():
    vec = warehouse_env.vector_env(paper_case(3), num_envs=2, seed=0)
    vec.reset()
    vec.step_turn(np.zeros(2, dtype=np.int64))
    with pytest.raises(RuntimeError, match="finish it with step_turn"):
        vec.step(np.zeros((2, 2), dtype=np.int64))
    vec.step_turn(np.zeros(2, dtype=np.int64))
    vec.step(np.zeros((2, 2), dtype=np.int64))


@pytest.mark.parametrize(
    ("actions", "error", "match"),
    [
        (np.zeros((3, 4)), TypeError, "must be ints 0..3"),
        (np.zeros((3, 3), dtype=np.int64), ValueError, r"shape \(3, 4\)"),
        (np.full((3, 4), 4), ValueError, r"got 4 at index \(0, 0\)"),
        (np.array([[0, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 0]]), ValueError, r"got -1 at index \(1, 1\)"),
    ],
)
def test_bad_actions_fail_before_anything_changes(actions, error, match):
    vec = warehouse_env.vector_env(num_envs=3, seed=0)
    vec.reset()
    before = vec._state.positions.copy()
    with pytest.raises(error, match=match):
        vec.step(actions)
    assert np.array_equal(vec._state.positions, before) and not vec._state.moves.any()


def test_bad_arguments_and_calls_say_what_to_do():
    with pytest.raises(ValueError, match="num_envs must be an int >= 1"):
        warehouse_env.vector_env(num_envs=0)
    with pytest.raises(ValueError, match="seed must be None or an int >= 0"):
        warehouse_env.vector_env(num_envs=1, seed=-1)
    with pytest.raises(ValueError, match="does not render"):
        warehouse_env.vector_env(num_envs=1, render_mode="ansi")
    with pytest.raises(TypeError, match="unknown warehouse option"):
        warehouse_env.vector_env(num_envs=1, rows_=3)
    with pytest.raises(TypeError, match=r"copy must be True \(return copies\) or False"):
        warehouse_env.vector_env(num_envs=1, copy="no")
    vec = warehouse_env.vector_env(num_envs=1)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step_turn"):
        vec.step_turn(np.zeros(1, dtype=np.int64))
    vec.reset()
    with pytest.raises(ValueError, match=r"shape \(1,\)"):
        vec.step_turn(np.zeros((1, 4), dtype=np.int64))


def test_bytes_per_warehouse_grow_with_the_batch_not_per_warehouse():
    small = warehouse_env.vector_env(num_envs=2).nbytes_per_env
    assert small == warehouse_env.vector_env(num_envs=64).nbytes_per_env
    assert 4 * 100 < small < 20_000  # four robots' 10 x 10 int8 observations, three times, and the state


def leaves(item) -> list:
    """The arrays of a call's result in a fixed order (dicts key by key)."""
    return [a for x in item for a in ([x[k] for k in sorted(x)] if isinstance(x, dict) else [x])]


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_spaces_are_the_parallel_envs_batched(name):
    config = CONFIGS[name]
    vec, env = warehouse_env.vector_env(config, num_envs=3), warehouse_env.parallel_env(config)
    agent = env.possible_agents[-1]
    assert vec.single_observation_space == env.observation_space(agent)
    assert vec.single_action_space == env.action_space(agent) == spaces.Discrete(4 + config.wait_action)
    assert vec.action_space == spaces.MultiDiscrete(np.full((3, config.n_robots), 4 + config.wait_action))
    single, batched = vec.single_observation_space, vec.observation_space
    pairs = [(single[k], batched[k]) for k in single] if isinstance(single, spaces.Dict) else [(single, batched)]
    assert isinstance(batched, type(single)) and pairs
    for one, many in pairs:
        assert many.shape == (3, config.n_robots, *one.shape) and many.dtype == one.dtype
        assert (many.low == one.low).all() and (many.high == one.high).all()


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_returned_observations_and_actions_are_in_the_spaces(name):
    config = CONFIGS[name]
    vec = warehouse_env.vector_env(config, num_envs=4, seed=2)
    vec.action_space.seed(2)
    turn_space = batch_space(vec.single_observation_space, 4)
    observations, _ = vec.reset()
    assert vec.observation_space.contains(observations)
    for _ in range(30):  # episodes of 25 to 30 cycles: auto-resets included
        actions = vec.action_space.sample()
        observations, *_, infos = vec.step(actions)
        assert vec.observation_space.contains(observations)
    assert vec.observation_space.contains(vec.observation_space.sample())
    assert not vec.observation_space.contains(row(observations, slice(0, 3)))  # a batch of 3, not 4
    assert turn_space.contains(vec.step_turn(np.zeros(4, dtype=np.int64))[0])


def test_kept_arrays_survive_with_copy_and_are_overwritten_without():
    config = paper_case(5, max_cycles=4, action_mask=True)
    pair = {copy: warehouse_env.vector_env(config, num_envs=6, seed=1, copy=copy)
            for copy in (True, False)}
    rng = np.random.default_rng(1)
    kept = {copy: [vec.reset()] for copy, vec in pair.items()}
    for _ in range(9):  # two auto-resets: every final_* array is written
        actions = rng.integers(0, 4, (6, 4))
        for copy, vec in pair.items():
            kept[copy].append(vec.step(actions))
    kept[True].append(pair[True].step_turn(actions[:, 0]))
    kept[False].append(pair[False].step_turn(actions[:, 0]))
    snapshots = [[a.copy() for a in leaves(result)] for result in kept[True]]
    pair[True].step_turn(actions[:, 1])
    for result, snapshot in zip(kept[True], snapshots):
        assert all(np.array_equal(a, b) for a, b in zip(leaves(result), snapshot))
    for first, second in zip(kept[True], kept[True][1:]):
        assert first[-1] is not second[-1]
        assert not any(np.shares_memory(a, b) for a in leaves(first) for b in leaves(second))
    first, second = kept[False][1], kept[False][2]
    assert first[-1] is second[-1] and all(a is b for a, b in zip(leaves(first), leaves(second)))
    assert not np.array_equal(first[0], snapshots[1][0]), "copy=False: the next calls overwrite the buffers"


def test_copy_changes_no_value_but_the_final_rows_not_valid():
    """Both settings give the same arrays; with copy=True, the final_* rows where no episode ended are zero."""
    config = CONFIGS["local3-flat-masked-remove-random-closer-5x3"]
    pair = [warehouse_env.vector_env(config, num_envs=7, seed=4, copy=copy) for copy in (True, False)]
    results = [vec.reset() for vec in pair]
    rng = np.random.default_rng(4)
    ended = 0
    for _ in range(60):
        copied, buffers = results
        assert sorted(copied[-1]) == sorted(buffers[-1])
        for got, expected in zip(copied[:-1], buffers[:-1]):
            assert_same(got, expected, "outputs")
        over = copied[-1]["episode_end"]
        ended += int(over.sum())
        for key, value in copied[-1].items():
            if key.startswith("final_"):
                assert_same(value[over], buffers[-1][key][over], key)
                assert not value[~over].any(), key
            else:
                assert_same(value, buffers[-1][key], key)
        actions = rng.integers(0, 4, (7, config.n_robots))
        results = [vec.step(actions) for vec in pair]
    assert ended >= 5


def test_close_and_the_context_manager():
    with warehouse_env.vector_env(num_envs=2, seed=0) as vec:
        observations, _ = vec.reset()
        assert not vec.closed
    assert vec.closed and observations.shape == (2, 4, 10, 10)  # what was returned stays
    vec.close()  # again: nothing
    for call in (lambda: vec.step(np.zeros((2, 4), dtype=np.int64)), lambda: vec.step_turn(np.zeros(2, dtype=int)),
                 vec.reset, lambda: vec.episode_summary(0), lambda: vec.boards):
        with pytest.raises(RuntimeError, match=r"on a closed vector_env: .*make a new one"):
            call()
    with pytest.raises(RuntimeError, match=r"^step\(\) on a closed"):
        vec.step(np.zeros((2, 4), dtype=np.int64))
    assert vec.observation_space.shape == (2, 4, 10, 10) and vec.num_envs == 2  # spaces outlive close
    with pytest.raises(KeyError), warehouse_env.vector_env(num_envs=1) as other:
        raise KeyError("an error inside the block")
    assert other.closed


def test_metadata_is_the_envs_without_rendering():
    vec = warehouse_env.vector_env(num_envs=1)
    assert vec.metadata["name"] == warehouse_env.parallel_env().metadata["name"]
    assert vec.metadata["render_modes"] == [] and vec.render_mode is None


def test_a_batch_that_cannot_fit_is_refused_before_anything_is_allocated(monkeypatch):
    per_env = warehouse_env.vector_env(num_envs=1).nbytes_per_env
    monkeypatch.setattr(vector_buffers, "memory_limit", lambda: (10 * per_env, "a test's limit"))
    assert warehouse_env.vector_env(num_envs=10).nbytes_per_env == per_env

    def allocates(*args):
        raise AssertionError("allocated before the refusal")

    monkeypatch.setattr(vector.batch, "new_state", allocates)
    monkeypatch.setattr(vector, "new_buffers", allocates)
    need = f"{11 * per_env:,}"
    with pytest.raises(ValueError, match=rf"^num_envs=11 needs {need} bytes .*{per_env:,} per warehouse.* of a "
                                         r"test's limit: pass a smaller num_envs \(at most 10\)"):
        warehouse_env.vector_env(num_envs=11)
    monkeypatch.undo()
    with pytest.raises(ValueError, match=r"^num_envs=1,000,000,000 needs [\d,]+ bytes .*smaller num_envs"):
        warehouse_env.vector_env(num_envs=10**9)


def test_the_memory_limit_is_physical_memory_else_a_fixed_cap(monkeypatch):
    limit, what = vector_buffers.memory_limit()
    assert limit > 2**28 and what == "this machine's physical memory"

    def no_sysconf(name):
        raise ValueError(f"unrecognized configuration name {name}")

    monkeypatch.setattr(vector_buffers.os, "sysconf", no_sysconf)
    assert vector_buffers.memory_limit()[0] == vector_buffers.FALLBACK_LIMIT == 2**40


def test_k1_benchmark_times_every_way_of_running_the_rules(load_benchmark, capsys):
    assert load_benchmark("batch_k1").main(["--turns", "50", "--repeats", "1"]) == 0
    rows = capsys.readouterr().out.splitlines()[2:]
    names = [row.split("  ")[1].strip() for row in rows]
    assert names == ["core play_turn", "batch kernel, one turn", "batch kernel interpreted", "vector_env step_turn",
                     "env() step"]
    assert rows[0].endswith("1.00x")


def test_docs_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", DOCS.read_text(), flags=re.S)
    assert blocks, "docs/vector_env.md must hold a python example"
    for block in blocks:
        exec(compile(block, str(DOCS), "exec"), {})


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000, help="episodes per config and batch size")
    args = parser.parse_args()
    total = 0
    for config_name, cfg in CONFIGS.items():
        for k_envs in (1, 37):
            total += play_parallel(cfg, k_envs, seed=k_envs, episodes=args.episodes)
        total += play_turns(cfg, 1, seed=0, episodes=args.episodes)
        print(f"{config_name}: identical so far ({total} episodes in all)", flush=True)


def test_a_record_whose_fields_changed_is_refused_until_the_kernels_file_follows():
    from typing import NamedTuple

    from warehouse_env.batch import compiled, kernels

    compiled.check_layouts((batch_state.State, compiled.Params, compiled.Outputs, compiled.Finals))
    Finals = NamedTuple("Finals", [(name, object) for name in reversed(kernels.LAYOUTS["Finals"])])
    with pytest.raises(ImportError, match="update LAYOUTS in warehouse_env/batch/kernels.py"):
        compiled.check_layouts((Finals,))
