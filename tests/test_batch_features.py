"""The batch core's policy features: the same from the batch state, from ``"channels"`` observations and with both of
the features' backends (numba kernels and plain numpy)."""

import numpy as np
import pytest

import warehouse_env
from warehouse_env.batch import features as F
from warehouse_env.config import WarehouseConfig
from warehouse_env.core import shortest_distances

BACKENDS = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(
    __import__("importlib").util.find_spec("numba") is None, reason="numba not installed"))]


def played(config: WarehouseConfig, cycles: int = 25, num_envs: int = 12):
    """Yield ``(boards, ks, robots, observations)`` of the live robots after each random cycle."""
    vector = warehouse_env.vector_env(config, num_envs=num_envs, seed=0)
    obs, _ = vector.reset()
    live = np.ones((num_envs, config.n_robots), dtype=bool)
    rng = np.random.default_rng(1)
    for _ in range(cycles):
        ks, robots = np.nonzero(live)
        yield vector.boards, ks, robots, obs[ks, robots]
        obs, _, terminations, truncations, infos = vector.step(rng.integers(0, 4, (num_envs, config.n_robots)))
        live &= ~(terminations | truncations)
        live[infos["episode_end"]] = True


CONFIGS = [
    WarehouseConfig.random(8, 8, 4, 0.2, seed=0, random_maps=0.2, max_cycles=12, observation="channels"),
    WarehouseConfig.random(5, 9, 6, 0.25, seed=1, random_maps=0.25, max_cycles=10, observation="channels",
                           finished="remove"),
]


@pytest.mark.parametrize("config", CONFIGS, ids=["8x8x4-park", "5x9x6-remove"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_features_from_the_state_equal_those_from_the_observations_and_numpy_s(config, backend):
    for boards, ks, robots, obs in played(config):
        ones = np.arange(ks.size), np.zeros(ks.size, dtype=np.intp)
        decoded = F.boards_from_channels(obs, backend)
        plain = F.Boards(*(np.copy(a) for a in (boards.grid, boards.positions, boards.goals)), boards.rows,
                         boards.cols, boards.pad, "numpy")
        for distances in F.DISTANCES:
            size = F.feature_size(config.rows, config.cols, distances)
            out = [np.full((ks.size, size), np.nan, dtype=np.float32) for _ in range(3)]
            F.features(boards, ks, robots, distances, out[0])
            F.features(decoded, *ones, distances, out[1])
            F.features(plain, ks, robots, distances, out[2])
            np.testing.assert_array_equal(out[0], out[1])
            np.testing.assert_array_equal(out[0], out[2])
        np.testing.assert_array_equal(F.free_moves(boards, ks, robots), F.free_moves(decoded, *ones))
        np.testing.assert_array_equal(F.goal_moves(boards, ks, robots), F.goal_moves(plain, ks, robots))


@pytest.mark.parametrize("backend", BACKENDS)
def test_goal_moves_are_the_envs_shortest_distances_around_the_shelves(backend):
    configs = [WarehouseConfig.random(7, 9, 1, 0.35, seed=j, observation="channels") for j in range(20)]
    observations = np.stack([warehouse_env.parallel_env(c).reset(seed=0)[0]["robot_0"] for c in configs])
    boards = F.boards_from_channels(observations, backend)
    moved = []
    for r in range(7):  # put the robot on every open cell in turn
        for c in range(9):
            boards.positions[:, 0] = (r + 1) * 11 + c + 1
            moved.append(F.goal_moves(boards, np.arange(20), np.zeros(20, dtype=np.intp)))
    moved = np.array(moved).T.reshape(20, 7, 9)
    expected = np.array([shortest_distances(c.obstacle_mask(), c.goals[0]) for c in configs])
    open_cells = ~np.array([c.obstacle_mask() for c in configs])
    assert (expected[open_cells] < 0).any()  # walled-off cells are in the batch
    np.testing.assert_array_equal(moved[open_cells], expected[open_cells])


def test_idle_features_and_bad_input():
    idle = F.idle_features(2, 3, "shelves")
    window = idle[: 4 * 3 * 5].reshape(3, 5, 4)
    assert window[0, :, 0].all() and window[:, :2, 0].all() and not window[1:, 2:, 0].any()
    assert window[..., 3].all() and not idle[-8:].any()
    with pytest.raises(ValueError, match="distances must be one of"):
        F.feature_size(2, 3, "robots")
    with pytest.raises(ValueError, match="'channels' observations"):
        F.boards_from_channels(np.zeros((4, 2, 3)))
