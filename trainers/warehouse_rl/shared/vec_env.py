"""The SB3 side of the shared policy: a ``VecEnv`` of ``n_envs x robots`` slots over the batch simulator.

One policy acts for every robot (parameter sharing). Slot ``k * n + i`` is
robot ``i`` of warehouse ``k`` of one :func:`warehouse_env.vector_env`; each
``step`` is one cycle of every warehouse (the simulator's ``step``: every
live robot decides at the start of the cycle and the robots move in turn
order, the parallel env's semantics).

What a slot sees is the policy's feature vector
(:func:`warehouse_env.batch.features.features`: the egocentric window, the
offset to the delivery point and, with ``distances``, the distance plane
and flags), computed by the batch core from the simulator's state, as are
the masks and the shaping potential.

Episode boundaries, per slot:

* A robot whose episode ends (it delivered, or the warehouse hit
  ``max_cycles``) reports ``done=True`` at that very step, with
  ``info["terminal_observation"]`` (the features of its last state) and
  ``info["TimeLimit.truncated"]`` (True for a time limit, so SB3 bootstraps
  the value there), and ``info["episode"] = {"r": return, "l": moves,
  "deliveries": deliveries}``.
* Under lifelong tasks (``tasks="lifelong"``) no robot delivers for good:
  each delivery draws the robot's next delivery point, which its features
  show at once, and every robot of a warehouse ends together at
  ``max_cycles``, a truncation (``delivered`` stays False in the records;
  ``deliveries`` counts them). With the wait action (``wait_action=True``)
  the action space is ``Discrete(5)`` and the masks have a fifth column,
  the wait, always True.
* Robots of the same warehouse finish at different times. A finished robot's
  slot then idles until the warehouse's episode is over: it sees
  :func:`~warehouse_env.batch.features.idle_features`, gets reward 0, its
  actions are ignored, and it reports ``done=True`` (a terminal, never a
  truncation) when the warehouse resets; idle steps carry ``info["idle"]``.
* A warehouse resets (the simulator's auto-reset) when none of its robots
  is left; the slots' returned observations are then the first of the new
  episode, as SB3 expects.

Shaping (optional): with a ``potential`` (:class:`DeliveryPotential`) the
rewards SB3 sees are ``r + (gamma * phi(s') - phi(s))``, with ``phi = 0``
after a one-shot delivery (a lifelong one measures ``phi(s')`` to the new
delivery point); the episode records keep the env's own rewards. With the
learner's discount as ``gamma`` this is potential-based shaping (Ng, Harada
and Russell 1999); with the default ``gamma=1`` the plain difference.

Seeding: ``seed(s)`` (SB3 calls it from ``seed=``) makes warehouse ``k``
reset with seed ``s + k`` at the next :meth:`reset`; later resets continue
each warehouse's own generator, so one seed fixes every map, start and
trajectory. Every finished warehouse episode is kept as a list of
:class:`~warehouse_rl.common.AgentEpisode` in :attr:`finished` (oldest first,
warehouses in order) for the caller to drain.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

import warehouse_env
from warehouse_env.batch import features as core
from warehouse_env.config import WarehouseConfig
from warehouse_env.geometry import N_ACTIONS
from warehouse_rl.common import AgentEpisode
from warehouse_rl.shared.features import DeliveryPotential, feature_space


class SharedPolicyVecEnv(VecEnv):
    """``n_envs`` warehouses of the batch simulator, seen by SB3 as ``n_envs * robots`` envs.

    Arguments:
        config: the warehouse (its ``"channels"`` form is simulated; robots
            leave the episode as they deliver, whatever ``fixed_agents`` says).
        n_envs: warehouses stepped together.
        seed: optional seed, as for :meth:`seed`.
        distances: the policy's distance features (``"none"``, ``"shelves"``,
            ``"shelves+robots"``; see :mod:`warehouse_env.batch.features`).
        potential: optional :class:`DeliveryPotential` for reward shaping
            (module docstring); None: the env's rewards.
        gamma: the discount of the shaping term (1: the plain difference).
        masks: give the ``action_masks()`` that sb3-contrib's ``MaskablePPO``
            asks for: the moves not into a shelf, the edge or another robot.
        backend: the simulator's and the features' backend (``vector_env``'s).
    """

    def __init__(self, config: WarehouseConfig, n_envs: int = 4, *, seed: int | None = None,
                 distances: core.Distances = "none", potential: DeliveryPotential | None = None,
                 gamma: float = 1.0, masks: bool = False, backend: str | None = None):
        if not isinstance(config, WarehouseConfig):
            raise TypeError(f"config must be a WarehouseConfig, got {type(config).__name__}")
        if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
            raise ValueError(f"n_envs must be an int >= 1 (the number of warehouses), got {n_envs!r}")
        if potential is not None and not isinstance(potential, DeliveryPotential):
            raise TypeError(f"potential must be a DeliveryPotential or None, got {potential!r}")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise TypeError(f"seed must be an int or None, got {seed!r}")
        if not isinstance(masks, bool):
            raise TypeError(f"masks must be True or False, got {masks!r}")
        feature_space(config.rows, config.cols, distances)  # a clear error for bad distances, before building
        config = dataclasses.replace(config, observation="channels", fixed_agents=False, flatten=False,
                                     mask_in_observation=False, action_mask=False, render_mode=None)
        self.vector = warehouse_env.vector_env(config, num_envs=n_envs, backend=backend, copy=False)
        """The batch simulator behind the slots (``copy=False``: ``step_wait`` copies what it keeps)."""
        self.config, self.distances, self.potential, self.gamma = config, distances, potential, float(gamma)
        self.masks = masks
        self.possible_agents = list(config.agents)
        self.n_robots, self.n_copies = config.n_robots, n_envs
        self.render_mode = None
        super().__init__(n_envs * self.n_robots, feature_space(config.rows, config.cols, distances),
                         spaces.Discrete(config.n_actions))
        self._copy_seeds: int | None = None
        if seed is not None:
            self.seed(seed)
        self._idle = core.idle_features(config.rows, config.cols, distances)
        self._obs = np.zeros((n_envs, self.n_robots, self._idle.size), dtype=np.float32)
        self._live = np.zeros((n_envs, self.n_robots), dtype=bool)
        self._phi = np.zeros((n_envs, self.n_robots))
        """phi of each slot's current state (with a ``potential``)."""
        self._actions: np.ndarray | None = None
        self._records: list[list[AgentEpisode | None]] = [[None] * self.n_robots for _ in range(n_envs)]
        """Each warehouse's records of its current episode, filled as its robots end."""
        self.finished: list[list[AgentEpisode]] = []

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Make warehouse ``k`` reset with seed ``seed + k`` at the next :meth:`reset` (None: unseeded)."""
        self._copy_seeds = None if seed is None else int(seed)
        return [None if seed is None else int(seed) + k for k in range(self.n_copies) for _ in range(self.n_robots)]

    def reset(self) -> np.ndarray:
        self.vector.reset(seed=self._copy_seeds)
        self._copy_seeds = None
        self._reset_options()
        self._live[:] = True
        self._records = [[None] * self.n_robots for _ in range(self.n_copies)]
        everyone = np.ones(self.n_copies, dtype=bool)
        self._started(everyone)
        self._observe()
        return self._obs.reshape(self.num_envs, -1).copy()

    def _started(self, warehouses: np.ndarray) -> None:
        """Warehouses ``warehouses`` (bool ``(n_envs,)``) began an episode: their potentials and reset infos."""
        if self.potential is not None:
            ks, robots = np.nonzero(np.repeat(warehouses[:, None], self.n_robots, axis=1))
            self._phi[ks, robots] = self.potential.of_boards(self.vector.boards, ks, robots)
        for s in np.flatnonzero(np.repeat(warehouses, self.n_robots)):
            self.reset_infos[s] = {}

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape[:1] != (self.num_envs,):
            raise ValueError(f"expected one action per slot ({self.num_envs}), got shape {actions.shape}")
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("call step_async(actions) before step_wait()")
        actions, self._actions = self._actions, None
        k, n = self.n_copies, self.n_robots
        _, rewards, terminations, truncations, live_infos = self.vector.step(
            np.asarray(actions, dtype=np.int64).reshape(k, n))
        acted, over = self._live.copy(), live_infos["episode_end"].copy()
        ended = acted & (terminations | truncations)
        rewards = np.where(acted, rewards, 0.0)
        if self.potential is not None:
            after = self._potential_after(acted & ~terminations, over, live_infos)
            rewards = np.where(acted, rewards + (self.gamma * after - self._phi), 0.0)
            self._phi = np.where(acted, after, self._phi)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        dones = ended.copy()
        for s in np.flatnonzero(~acted):
            infos[s]["idle"] = True
        if ended.any():
            self._record_ends(ended, terminations, over, live_infos, infos)
        self._live = acted & ~ended
        if over.any():
            for s in np.flatnonzero(np.repeat(over, n) & ~dones.ravel()):
                infos[s]["terminal_observation"] = self._idle.copy()
                infos[s]["TimeLimit.truncated"] = False
            dones[over] = True
            self._live[over] = True
            self._started(over)
        self._observe()
        return self._obs.reshape(self.num_envs, -1).copy(), rewards.astype(np.float32).ravel(), dones.ravel(), infos

    def _potential_after(self, still: np.ndarray, over: np.ndarray, live_infos: dict) -> np.ndarray:
        """phi after the step where ``still`` (acted and not delivered); 0 elsewhere."""
        after = np.zeros((self.n_copies, self.n_robots))
        ks, robots = np.nonzero(still & ~over[:, None])
        after[ks, robots] = self.potential.of_boards(self.vector.boards, ks, robots)
        ks, robots = np.nonzero(still & over[:, None])
        if ks.size:
            final = core.boards_from_channels(live_infos["final_observation"][ks, robots], self.vector.backend)
            after[ks, robots] = self.potential.of_boards(final, np.arange(ks.size), np.zeros(ks.size, dtype=np.intp))
        return after

    def _record_ends(self, ended, terminations, over, live_infos, infos) -> None:
        """The infos and records of the robots whose episode ended; the records of the warehouses that are over."""
        n = self.n_robots
        terminal = np.empty((self.n_copies, n, self._idle.size), dtype=np.float32)
        ks, robots = np.nonzero(ended & ~over[:, None])
        terminal[ks, robots] = self._features(self.vector.boards, ks, robots)
        ks, robots = np.nonzero(ended & over[:, None])
        if ks.size:
            final = core.boards_from_channels(live_infos["final_observation"][ks, robots], self.vector.backend)
            terminal[ks, robots] = self._features(final, np.arange(ks.size), np.zeros(ks.size, dtype=np.intp))
        for k, i in zip(*np.nonzero(ended)):
            key = "final_" if over[k] else ""
            record = AgentEpisode(self.possible_agents[i], ret=float(live_infos[f"{key}return"][k, i]),
                                  moves=int(live_infos[f"{key}moves"][k, i]),
                                  collisions=int(live_infos[f"{key}collisions"][k, i]),
                                  delivered=bool(terminations[k, i]), truncated=not terminations[k, i])
            self._records[k][i] = record
            infos[k * n + i].update({"terminal_observation": terminal[k, i], "TimeLimit.truncated": record.truncated,
                                     "episode": {"r": record.ret, "l": record.moves,
                                                 "deliveries": int(live_infos[f"{key}deliveries"][k, i])}})
        for k in np.flatnonzero(over):
            self.finished.append(self._records[k])
            self._records[k] = [None] * n

    def _features(self, boards: core.Boards, ks: np.ndarray, robots: np.ndarray) -> np.ndarray:
        """float32 ``(len(ks), features)``: the feature vectors of robot ``robots[j]`` of board ``ks[j]``."""
        out = np.empty((ks.size, self._idle.size), dtype=np.float32)
        core.features(boards, ks, robots, self.distances, out)
        return out

    def _observe(self) -> None:
        """The features of every live slot from the simulator's state; the idle features elsewhere."""
        ks, robots = np.nonzero(self._live)
        self._obs[:] = self._idle
        self._obs[ks, robots] = self._features(self.vector.boards, ks, robots)

    def action_masks(self) -> np.ndarray:
        """``(num_envs, n_actions)`` bool: the free moves of each live slot's robot (the wait, with
        ``wait_action``, always free); idle slots may take any action."""
        if not self.masks:
            raise AttributeError("this adapter was built without masks=True, so it has no action masks")
        out = np.ones((self.n_copies, self.n_robots, self.config.n_actions), dtype=bool)
        ks, robots = np.nonzero(self._live)
        out[ks, robots, :N_ACTIONS] = core.free_moves(self.vector.boards, ks, robots)
        return out.reshape(self.num_envs, self.config.n_actions)

    def close(self) -> None:
        """Close the simulator (it lets go of its arrays)."""
        self.vector.close()

    def _slots(self, indices) -> range | list:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list:
        """An attribute of the simulator, once per slot (``render_mode``: None, it does not render)."""
        value = None if attr_name == "render_mode" else getattr(self.vector, attr_name)
        return [value for _ in self._slots(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        """Set an attribute of the simulator (every slot shares it)."""
        setattr(self.vector, attr_name, value)

    def has_attr(self, attr_name: str) -> bool:
        """Whether the simulator has ``attr_name``; ``"action_masks"``: whether the adapter has masks."""
        if attr_name == "action_masks":
            return self.masks
        return attr_name == "render_mode" or hasattr(self.vector, attr_name)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        """``"action_masks"`` per slot (sb3-contrib asks a VecEnv for masks this way); the only per-slot method."""
        if method_name != "action_masks":
            raise AttributeError(f"the slots share one batch simulator: call {method_name} on venv.vector itself")
        masks = self.action_masks()
        return [masks[s] for s in self._slots(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        """The simulator is never gymnasium-wrapped: False for every slot."""
        return [False for _ in self._slots(indices)]
