"""What the shared policy sees and may do, for one ``"channels"`` observation, and the shaping potential.

The training adapter (:mod:`warehouse_rl.shared.vec_env`) asks the batch
core for these on the batch state directly; the functions here read a single
``"channels"`` observation (as the AEC env gives it to ``predict``) into a
board of one (:func:`warehouse_env.batch.features.boards_from_channels`) and
call the same core functions, so acting and training see the same features.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from warehouse_env.batch import features as core
from warehouse_env.batch.features import Distances
from warehouse_env.geometry import N_ACTIONS

_ONE = (np.zeros(1, dtype=np.intp), np.zeros(1, dtype=np.intp))


def feature_space(rows: int, cols: int, distances: Distances) -> spaces.Box:
    """The SB3 observation space of the policy's feature vectors on a ``rows`` x ``cols`` grid."""
    return spaces.Box(-1.0, 1.0, (core.feature_size(rows, cols, distances),), dtype=np.float32)


def policy_features(observations: np.ndarray, distances: Distances) -> np.ndarray:
    """float32: the policy's input for a ``"channels"`` observation ``(4, rows, cols)``, ``(feature_size,)``,
    or for a batch of them ``(M, 4, rows, cols)``, ``(M, feature_size)`` (``warehouse_env.batch.features``).

    Each row is the same whether its observation comes alone or in a batch.
    """
    batch, single = _batch(observations)
    m, _, rows, cols = batch.shape
    out = np.empty((m, core.feature_size(rows, cols, distances)), dtype=np.float32)
    live = batch[:, 1].reshape(m, -1).any(axis=1)
    out[~live] = core.idle_features(rows, cols, distances)
    if live.any():
        robots = np.empty((np.count_nonzero(live), out.shape[1]), dtype=np.float32)
        core.features(core.boards_from_channels(batch[live]), *_boards_of_one(live), distances, robots)
        out[live] = robots
    return out[0] if single else out


def free_moves(observations: np.ndarray, wait_action: bool = False) -> np.ndarray:
    """bool ``(4,)``: the moves of a ``"channels"`` observation's robot that nothing blocks (``(5,)`` with
    ``wait_action``, the wait always free; ``(M, 4)`` or ``(M, 5)`` for a batch ``(M, 4, rows, cols)``).

    A move is blocked where it would leave the grid or enter a shelf (plane
    0) or another robot's cell (plane 2), the test the env's move makes. In
    the AEC env robots move one at a time, so what the observation shows is
    what the move meets. A robot boxed in on all four sides gets all four
    (it must act, and every move is then a collision); an observation
    without a robot (an idle slot) gets all four too.
    """
    batch, single = _batch(observations)
    m = batch.shape[0]
    out = np.ones((m, N_ACTIONS + wait_action), dtype=bool)
    live = batch[:, 1].reshape(m, -1).any(axis=1)
    if live.any():
        out[live, :N_ACTIONS] = core.free_moves(core.boards_from_channels(batch[live]), *_boards_of_one(live))
    return out[0] if single else out


def _batch(observations) -> tuple[np.ndarray, bool]:
    """``(M, 4, rows, cols)`` observations, and whether one ``(4, rows, cols)`` came alone."""
    observations = np.asarray(observations)
    single = observations.ndim == 3
    return (observations[None] if single else observations), single


def _boards_of_one(live: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``ks, robots`` of :func:`~warehouse_env.batch.features.boards_from_channels`' boards: robot 0 of each."""
    count = int(np.count_nonzero(live))
    return np.arange(count, dtype=np.intp), np.zeros(count, dtype=np.intp)


class DeliveryPotential:
    """``phi = -scale * moves from the robot to its delivery point`` around the shelves (other robots ignored).

    Called on a ``"channels"`` observation it reads plane 0 (shelves), 1 (the
    robot) and 3 (its delivery point); :meth:`of_boards` gives the same for
    robots of a batch state.
    """

    def __init__(self, scale: float):
        if not scale >= 0:
            raise ValueError(f"need scale >= 0, got scale={scale!r}")
        self.scale = float(scale)

    def __call__(self, observation: np.ndarray) -> float:
        return float(self.of_boards(core.boards_from_channels(np.asarray(observation)[None]), *_ONE)[0])

    def of_boards(self, boards: core.Boards, ks: np.ndarray, robots: np.ndarray) -> np.ndarray:
        """float64 ``(M,)``: phi of robot ``robots[j]`` of warehouse ``ks[j]``."""
        moves = core.goal_moves(boards, ks, robots)
        if (moves < 0).any():
            raise ValueError("a robot cannot reach its delivery point on this map: no potential to shape with")
        return -self.scale * moves
