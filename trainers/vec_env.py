"""The SB3 side of the shared policy: a ``VecEnv`` over copies of a PettingZoo
parallel env (one slot per robot per copy), and the policy's features extractor.

With the adapter one policy acts for every robot (parameter sharing). Slot ``k * n + i``
is robot ``possible_agents[i]`` of copy ``k``. Within a copy every live robot
acts once per ``step``, in the env's turn order, as the parallel API defines.

Episode boundaries, per slot:

* A robot whose episode ends (it delivered, or the copy hit ``max_cycles``)
  reports ``done=True`` at that very step, with ``info["terminal_observation"]``
  and ``info["TimeLimit.truncated"]`` (True for a time limit, so SB3
  bootstraps the value there), and ``info["episode"] = {"r": return, "l":
  moves}`` for SB3's logger.
* Robots of the same copy finish at different times. A finished robot's slot
  then idles until the copy's episode is over: it sees all-zero observations,
  gets reward 0, its actions are ignored, and it reports ``done=True`` (a
  terminal, never a truncation) when the copy resets. Its value target there
  is therefore 0, and idle steps carry ``info["idle"] = True``.
* A copy resets when no robot is left in its ``agents``; the slots' returned
  observations are then the first of the new episode, as SB3 expects.

Shaping (optional): with a ``potential`` function ``phi(observation)`` the
rewards SB3 sees are ``r + gamma * phi(s') - phi(s)``, with ``phi = 0``
after a delivery; the episode records keep the env's own rewards. With the
learner's discount as ``gamma`` this is potential-based shaping (Ng, Harada
and Russell 1999), which leaves the optimal policy unchanged; with the
default ``gamma=1`` it is the plain difference of potentials.
:class:`DeliveryPotential` is the warehouse's: minus the moves to the
delivery point around the shelves.

Seeding: ``seed(s)`` (SB3 calls it from ``seed=``) makes copy ``k`` reset with
seed ``s + k`` at the next :meth:`reset`; later resets continue each copy's own
generator, so one seed fixes every map, start and trajectory.

Every finished copy episode is kept as a list of
:class:`~warehouse_rl.common.AgentEpisode` in :attr:`finished` (oldest first) for
the caller to drain, in copy order, so episode logs are deterministic too.

:class:`EgocentricExtractor` is the policy's SB3 features extractor for the
``"channels"`` observation (see its docstring).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnv

from warehouse_env.core import DELTAS, open_moves, shortest_distances
from warehouse_rl.common import AgentEpisode
from warehouse_rl.sb3_shared import DISTANCES


class SharedPolicyVecEnv(VecEnv):
    """``n_envs`` copies of a parallel env, seen by SB3 as ``n_envs * n_robots`` envs.

    Arguments:
        make_env: zero-argument callable returning a PettingZoo ``ParallelEnv``
            whose robots all share one observation and one action space
            (for the warehouse: ``lambda: warehouse_env.parallel_env(config,
            observation="channels")``).
        n_envs: number of env copies stepped together.
        seed: optional seed, as for :meth:`seed`.
        potential: optional ``phi(observation) -> float`` for potential-based
            reward shaping (see the module docstring); None: the env's rewards.
        gamma: the discount of the shaping term (1: the plain difference).
        action_mask: optional ``mask(observation) -> bool array (n_actions,)``
            of the actions a slot may take; with it the adapter has the
            ``action_masks()`` that sb3-contrib's ``MaskablePPO`` asks for
            (:func:`free_moves` is the warehouse's).
    """

    def __init__(self, make_env: Callable[[], object], n_envs: int = 4, *, seed: int | None = None,
                 potential: Callable[[np.ndarray], float] | None = None, gamma: float = 1.0,
                 action_mask: Callable[[np.ndarray], np.ndarray] | None = None):
        if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
            raise ValueError(f"n_envs must be an int >= 1 (the number of env copies), got {n_envs!r}")
        if potential is not None and not callable(potential):
            raise TypeError(f"potential must be a callable phi(observation) -> float or None, got {potential!r}")
        if action_mask is not None and not callable(action_mask):
            raise TypeError(f"action_mask must be a callable mask(observation) -> bool array or None, got {action_mask!r}")
        self.potential, self.gamma, self.action_mask = potential, float(gamma), action_mask
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
            raise TypeError(f"seed must be an int or None, got {seed!r}")
        self.envs = [make_env() for _ in range(n_envs)]
        first = self.envs[0]
        self.possible_agents = list(first.possible_agents)
        obs_space = first.observation_space(self.possible_agents[0])
        act_space = first.action_space(self.possible_agents[0])
        for env in self.envs:
            if list(env.possible_agents) != self.possible_agents:
                raise ValueError("make_env must return envs with the same possible_agents every time")
            for agent in self.possible_agents:
                if env.observation_space(agent) != obs_space or env.action_space(agent) != act_space:
                    raise ValueError(
                        f"{agent} has its own observation or action space: a shared policy needs "
                        "every robot to share one (use observation='channels' or 'local')"
                    )
        self.n_robots = len(self.possible_agents)
        self.n_copies = n_envs
        self.render_mode = getattr(first, "render_mode", None)
        super().__init__(n_envs * self.n_robots, obs_space, act_space)
        self._copy_seeds: list[int | None] = [None] * n_envs
        if seed is not None:
            self.seed(seed)
        self._obs = np.zeros((self.num_envs, *obs_space.shape), dtype=obs_space.dtype)
        self._phi = np.zeros(self.num_envs)
        """phi of each slot's current observation (with a ``potential``), computed once per observation."""
        self._actions: np.ndarray | None = None
        self._records: list[list[AgentEpisode]] = [[] for _ in range(n_envs)]
        self.finished: list[list[AgentEpisode]] = []

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Make copy ``k`` reset with seed ``seed + k`` at the next :meth:`reset` (None: unseeded)."""
        self._copy_seeds = [None if seed is None else int(seed) + k for k in range(self.n_copies)]
        return [s for s in self._copy_seeds for _ in range(self.n_robots)]

    def reset(self) -> np.ndarray:
        for k in range(self.n_copies):
            self._reset_copy(k, self._copy_seeds[k])
        self._copy_seeds = [None] * self.n_copies
        self._reset_options()
        return self._obs.copy()

    def _reset_copy(self, k: int, seed: int | None) -> None:
        observations, _ = self.envs[k].reset(seed=seed)
        base = k * self.n_robots
        for i, agent in enumerate(self.possible_agents):
            self._obs[base + i] = observations[agent]
            if self.potential is not None:
                self._phi[base + i] = self.potential(observations[agent])
            self.reset_infos[base + i] = {}
        self._records[k] = [AgentEpisode(agent) for agent in self.possible_agents]

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape[:1] != (self.num_envs,):
            raise ValueError(f"expected one action per slot ({self.num_envs}), got shape {actions.shape}")
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("call step_async(actions) before step_wait()")
        actions, self._actions = self._actions, None
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        for k, env in enumerate(self.envs):
            self._step_copy(k, env, actions, rewards, dones, infos)
        return self._obs.copy(), rewards, dones, infos

    def _step_copy(self, k, env, actions, rewards, dones, infos) -> None:
        base = k * self.n_robots
        slot = {agent: base + i for i, agent in enumerate(self.possible_agents)}
        live = list(env.agents)
        observations, step_rewards, terminations, truncations, step_infos = env.step(
            {agent: int(actions[slot[agent]]) for agent in live}
        )
        records = self._records[k]
        for i, agent in enumerate(self.possible_agents):
            s = base + i
            if agent not in step_rewards:
                self._obs[s] = 0
                infos[s]["idle"] = True
                continue
            record = records[i]
            reward = float(step_rewards[agent])
            record.ret += reward
            record.moves += 1
            info = step_infos.get(agent, {})
            if "collisions" in info:
                record.collisions = info["collisions"]
            if self.potential is not None:
                after = 0.0 if terminations[agent] else self.potential(observations[agent])
                reward += self.gamma * after - self._phi[s]
                self._phi[s] = after
            rewards[s] = reward
            if terminations[agent] or truncations[agent]:
                record.delivered = bool(terminations[agent])
                record.truncated = bool(truncations[agent]) and not record.delivered
                dones[s] = True
                infos[s]["terminal_observation"] = observations[agent]
                infos[s]["TimeLimit.truncated"] = record.truncated
                infos[s]["episode"] = {"r": record.ret, "l": record.moves}
                self._obs[s] = 0
            else:
                self._obs[s] = observations[agent]
        if not env.agents:
            for i in range(self.n_robots):
                s = base + i
                if not dones[s]:
                    dones[s] = True
                    infos[s]["terminal_observation"] = np.zeros_like(self._obs[s])
                    infos[s]["TimeLimit.truncated"] = False
            self.finished.append(records)
            self._reset_copy(k, None)

    def action_masks(self) -> np.ndarray:
        """``(num_envs, n_actions)`` bool: what ``action_mask`` allows for each slot's current observation.

        Idle slots may take any action (it is ignored). Needs ``action_mask``.
        """
        if self.action_mask is None:
            raise AttributeError("this adapter was built without action_mask=, so it has no action masks")
        masks = np.ones((self.num_envs, self.action_space.n), dtype=bool)
        for s, observation in enumerate(self._obs):
            if observation.any():
                masks[s] = self.action_mask(observation)
        return masks

    def close(self) -> None:
        for env in self.envs:
            env.close()

    def _slot_envs(self, indices) -> list:
        if indices is None:
            indices = range(self.num_envs)
        elif isinstance(indices, int):
            indices = [indices]
        return [self.envs[s // self.n_robots] for s in indices]

    def get_attr(self, attr_name: str, indices=None) -> list:
        """An attribute of the env copy behind each slot."""
        return [getattr(env, attr_name) for env in self._slot_envs(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        """Set an attribute on the env copies behind the slots."""
        for env in self._slot_envs(indices):
            setattr(env, attr_name, value)

    def has_attr(self, attr_name: str) -> bool:
        """Whether every env copy has ``attr_name``; ``"action_masks"``: whether the adapter has masks."""
        if attr_name == "action_masks":
            return self.action_mask is not None
        return super().has_attr(attr_name)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        """Call a method of the env copy behind each slot.

        ``"action_masks"`` is the adapter's own, per slot (sb3-contrib asks a
        VecEnv for masks this way).
        """
        if method_name == "action_masks":
            masks = self.action_masks()
            return [masks[s] for s in (range(self.num_envs) if indices is None else np.atleast_1d(indices))]
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in self._slot_envs(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        """Parallel envs are never gymnasium-wrapped: False for every slot."""
        return [False for _ in self._slot_envs(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One rgb frame per env copy (needs ``render_mode="rgb_array"``)."""
        return [env.render() for env in self.envs]


def free_moves(observation: np.ndarray) -> np.ndarray:
    """bool ``(4,)``: the moves of a ``"channels"`` observation's robot that nothing blocks.

    A move is blocked where it would leave the grid or enter a shelf (plane
    0) or another robot's cell (plane 2), the same test as
    :func:`warehouse_env.core.open_moves` with the robots counted. In the AEC
    env robots move one at a time, so what the observation shows is what the
    move meets. A robot boxed in on all four sides gets all four (it must
    act, and every move is then a collision).
    """
    if not observation[1].any():  # an idle slot's all-zero observation: no robot, any action
        return np.ones(len(DELTAS), dtype=bool)
    blocked = (observation[0] > 0.5) | (observation[2] > 0.5)
    r, c = divmod(int(observation[1].argmax()), observation.shape[2])
    moves = open_moves(blocked)[r, c].astype(bool)
    return moves if moves.any() else np.ones_like(moves)


class DeliveryPotential:
    """``phi(observation) = -scale * moves from the robot to its delivery point`` around the shelves.

    Reads a ``"channels"`` observation (plane 0 shelves, 1 the robot, 3 its
    delivery point); other robots are ignored (the single-robot distance).
    Distance maps are cached per shelf layout and delivery point, up to
    ``cache_size`` of them (random maps bring new ones every episode).
    """

    def __init__(self, scale: float, cache_size: int = 4096):
        if not scale >= 0 or not cache_size >= 1:
            raise ValueError(f"need scale >= 0 and cache_size >= 1, got scale={scale!r}, cache_size={cache_size!r}")
        self.scale, self.cache_size = float(scale), int(cache_size)
        self._distances: dict[tuple[bytes, int], np.ndarray] = {}

    def __call__(self, observation: np.ndarray) -> float:
        shelves = observation[0] > 0.5
        goal = int(observation[3].argmax())
        key = (np.packbits(shelves).tobytes(), goal)
        distances = self._distances.get(key)
        if distances is None:
            if len(self._distances) >= self.cache_size:
                self._distances.clear()
            distances = shortest_distances(shelves, divmod(goal, shelves.shape[1])).ravel()
            self._distances[key] = distances
        moves = int(distances[int(observation[1].argmax())])
        if moves < 0:
            raise ValueError("the robot cannot reach its delivery point on this map: no potential to shape with")
        return -self.scale * moves


def grid_distances(free: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """Moves from every cell to the goal around the obstacles, for a batch of maps.

    ``free``: bool ``(batch, rows, cols)``, False on obstacles; ``goal``: a
    ``(batch, rows, cols)`` plane that is positive on each map's goal cell.
    Returns float ``(batch, rows, cols)``: the same distances as
    :func:`warehouse_env.core.shortest_distances`, with ``rows * cols`` (more
    than any path) on obstacles and on cells that cannot reach the goal. Found
    by relaxing all cells at once until nothing changes (at most the longest
    path's length in rounds), so it runs inside a batched forward pass.
    """
    rows, cols = free.shape[1:]
    far = float(rows * cols)
    dist = torch.where((goal > 0.5) & free, 0.0, far)
    for _ in range(rows * cols):
        padded = torch.nn.functional.pad(dist, (1, 1, 1, 1), value=far)
        neighbours = torch.minimum(
            torch.minimum(padded[:, 1:-1, 2:], padded[:, 1:-1, :-2]),
            torch.minimum(padded[:, :-2, 1:-1], padded[:, 2:, 1:-1]),
        )
        relaxed = torch.where(free, torch.minimum(dist, neighbours + 1.0), far).clamp_(max=far)
        if torch.equal(relaxed, dist):
            break
        dist = relaxed
    return dist


class EgocentricExtractor(BaseFeaturesExtractor):
    """SB3 features of a ``"channels"`` observation, re-centred on the acting robot.

    The obstacle, other-robot and delivery-point planes ``(3, rows, cols)`` are
    cropped to ``(2 rows - 1, 2 cols - 1)`` around the robot (plane 1 says where
    it is), cells outside the grid marked as obstacles, flattened, and joined
    with the delivery point's offset ``(d_row / rows, d_col / cols)`` and its
    signs; one linear layer with ReLU follows. Nothing depends on the robot's
    identity or absolute position, only on what it sees around itself, so
    what is learnt on one map carries over to others.

    ``distances="shelves"`` adds what a planner knows, computed from the same
    observation (:func:`grid_distances` around the shelves of plane 0): a
    fourth cropped plane, each cell's moves to the delivery point minus the
    robot's own, over ``rows + cols`` and clipped to [-1, 1] (1 on shelves,
    unreachable cells and off the grid), and four flags, one per action, set
    where that move brings the robot one move closer. ``"shelves+robots"``
    counts the other robots' cells (plane 2) as blocked too, so the flags
    lead around a robot parked on its delivery point; where robots cut off
    every way, the plane is all 1 and no flag is set. These are the
    "heuristic channels" of learnt multi-robot path finding (DHC, Ma et al.
    2021): the policy no longer has to rediscover shortest paths on every new
    map, only how to share them with the other robots.
    """

    def __init__(self, observation_space: spaces.Box, features_dim: int = 128, distances: str = "none"):
        super().__init__(observation_space, features_dim)
        if distances not in DISTANCES:
            raise ValueError(f"distances must be one of {DISTANCES}, got {distances!r}")
        _, rows, cols = observation_space.shape
        self.rows, self.cols, self.distances = rows, cols, distances
        planes = 3 if distances == "none" else 4
        crop = planes * (2 * rows - 1) * (2 * cols - 1)
        extra = 4 if distances == "none" else 8
        self.register_buffer("row_span", torch.arange(2 * rows - 1), persistent=False)
        self.register_buffer("col_span", torch.arange(2 * cols - 1), persistent=False)
        self.register_buffer("scale", torch.tensor([1.0 / rows, 1.0 / cols]), persistent=False)
        self.register_buffer("deltas", torch.tensor(DELTAS), persistent=False)
        self.linear = torch.nn.Sequential(torch.nn.Linear(crop + extra, features_dim), torch.nn.ReLU())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.linear(self.encode(observations))

    def encode(self, observations: torch.Tensor) -> torch.Tensor:
        """The linear layer's input: the flattened window (cells, then planes) and the extras."""
        rows, cols = self.rows, self.cols
        batch = torch.arange(observations.shape[0], device=observations.device)
        here = observations[:, 1].flatten(1).argmax(1)
        goal = observations[:, 3].flatten(1).argmax(1)
        r, c = here // cols, here % cols
        pad = (cols - 1, cols - 1, rows - 1, rows - 1)
        planes = [
            torch.nn.functional.pad(observations[:, 0], pad, value=1.0),
            torch.nn.functional.pad(observations[:, 2], pad, value=0.0),
            torch.nn.functional.pad(observations[:, 3], pad, value=0.0),
        ]
        offset = torch.stack([goal // cols - r, goal % cols - c], dim=1).float()
        extra = [offset * self.scale, torch.sign(offset)]
        if self.distances != "none":
            with torch.no_grad():
                blocked = observations[:, 0] > 0.5
                if self.distances == "shelves+robots":
                    blocked = (blocked | (observations[:, 2] > 0.5)) & (observations[:, 3] < 0.5)
                dist = grid_distances(~blocked, observations[:, 3])
                far = float(rows * cols)
                own = dist[batch, r, c]
                relative = ((dist - own[:, None, None]) / (rows + cols)).clamp_(-1.0, 1.0)
                relative = torch.where((dist < far) & (own < far)[:, None, None], relative, 1.0)
                planes.append(torch.nn.functional.pad(relative, pad, value=1.0))
                nr, nc = r[:, None] + self.deltas[:, 0], c[:, None] + self.deltas[:, 1]
                inside = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
                step = dist[batch[:, None], nr.clamp(0, rows - 1), nc.clamp(0, cols - 1)]
                extra.append((inside & (step == own[:, None] - 1.0)).float())
        row_idx = (r[:, None] + self.row_span)[:, :, None]
        col_idx = (c[:, None] + self.col_span)[:, None, :]
        view = torch.stack(planes, dim=1)[batch[:, None, None], :, row_idx, col_idx]
        return torch.cat([view.flatten(1), *extra], dim=1)
