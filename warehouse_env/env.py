"""PettingZoo adapters over the core: the AEC env and its native parallel form."""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.env import AECIterable

from warehouse_env import render as rendering
from warehouse_env.config import WarehouseConfig
from warehouse_env.core import DELIVERED, N_ACTIONS, Warehouse, open_moves
from warehouse_env.layouts import random_map
from warehouse_env.observations import FlatEncoder, MaskedEncoder, make_encoder


def make_config(config: WarehouseConfig | None, render_mode: str | None, fields: dict) -> WarehouseConfig:
    """Resolve the factories' arguments: a config and/or keyword field overrides."""
    if config is None:
        config = WarehouseConfig()
    elif not isinstance(config, WarehouseConfig):
        raise TypeError(
            "config must be a WarehouseConfig (for example warehouse_env.paper_case(5) or "
            f"WarehouseConfig.from_ascii(...)), got {type(config).__name__}"
        )
    if render_mode is not None:
        fields = {**fields, "render_mode": render_mode}
    return dataclasses.replace(config, **fields) if fields else config


_EPISODE_OVER = "the episode is over (env.agents is empty): call reset()"


class _AgentIterable(AECIterable):
    """``agent_iter()``: refuses to be iterated before ``reset()`` instead of yielding nothing."""

    def __iter__(self):
        if not self.env._started:
            raise RuntimeError("call reset() before agent_iter()")
        return super().__iter__()


def _static_action_masks(world: Warehouse) -> list[np.ndarray]:
    """Per flat cell, a read-only int8 mask of the moves not blocked by walls or obstacles."""
    moves = open_moves(world.obstacles).reshape(world.rows * world.cols, N_ACTIONS)
    moves.flags.writeable = False
    return list(moves)


def _check_action(agent: str, action, delivered: bool) -> int:
    """Return ``action`` as an int in 0..3, or raise a clear error (slow path).

    ``delivered``: the robot has delivered but still acts (``fixed_agents=True``).
    """
    if (
        isinstance(action, np.integer)
        or isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer)
    ):
        action = int(action)
    if action is None and delivered:
        raise ValueError(
            f"{agent} has delivered and, with fixed_agents=True, stays in agents as a no-op until "
            "the episode ends: give it any int action 0..3 (it is ignored), not None"
        )
    if action is None:
        raise ValueError(
            f"{agent} is still acting: None is only for robots whose termination or "
            "truncation is True; give an int action 0..3 (0 right, 1 left, 2 up, 3 down)"
        )
    if isinstance(action, bool) or not isinstance(action, int):
        raise TypeError(
            f"action for {agent} must be an int 0..3 (0 right, 1 left, 2 up, 3 down), "
            f"got {action!r} of type {type(action).__name__}"
        )
    if not 0 <= action < N_ACTIONS:
        raise ValueError(
            f"action for {agent} must be in 0..3 (0 right, 1 left, 2 up, 3 down), got {action}"
        )
    return action


class _WarehouseBase:
    """What the AEC and parallel forms share: config, world, spaces, infos, rendering."""

    metadata = {
        "name": "warehouse_v0",
        "render_modes": ["human", "ansi", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 5,
    }

    def _setup(self, config: WarehouseConfig | None, render_mode: str | None, fields: dict) -> None:
        config = make_config(config, render_mode, fields)
        self.config = config
        self.render_mode = config.render_mode
        # Made first, so that a missing pygame fails before anything is built.
        self._window = rendering.HumanWindow(self.metadata["render_fps"]) if self.render_mode == "human" else None
        self.max_cycles = config.max_cycles
        self.possible_agents = config.agents
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.world = Warehouse(
            config.obstacle_mask(),
            config.spawns,
            config.goals,
            rewards=(config.reward_move, config.reward_blocked, config.reward_delivered),
            reward_closer=config.reward_closer,
            remove_finished=config.finished == "remove",
            pad=config.view_radius if config.observation == "local" else 0,
        )
        self._encoder = make_encoder(config.observation, self.world, config.view_radius)
        if config.flatten:
            self._encoder = FlatEncoder(self._encoder)
        if config.mask_in_observation:
            self._encoder = MaskedEncoder(self._encoder, self._mask_of, N_ACTIONS)
        self._observation_spaces = {a: self._encoder.space for a in self.possible_agents}
        self._action_spaces = {a: spaces.Discrete(N_ACTIONS) for a in self.possible_agents}
        self.state_space = spaces.Box(
            0, config.n_robots + 1, (config.rows, config.cols), dtype=np.int16
        )
        self._mask_info = config.action_mask
        masked = config.action_mask or config.mask_in_observation
        self._masks = _static_action_masks(self.world) if masked else None
        self._started = False
        self.np_random, self._np_random_seed = seeding.np_random()
        self.cycle = 0

    def observation_space(self, agent: str) -> spaces.Space:
        """The cached observation space of ``agent`` (the same ``Box`` for every robot)."""
        try:
            return self._observation_spaces[agent]
        except KeyError:
            raise self._unknown(agent) from None

    def action_space(self, agent: str) -> spaces.Space:
        """``Discrete(4)``: 0 right, 1 left, 2 up, 3 down."""
        try:
            return self._action_spaces[agent]
        except KeyError:
            raise self._unknown(agent) from None

    def observe(self, agent: str) -> np.ndarray:
        """What ``agent`` sees now, in the configured observation mode (a fresh array)."""
        if not self._started:
            raise RuntimeError("call reset() before observe()")
        try:
            i = self._index[agent]
        except KeyError:
            raise self._unknown(agent) from None
        return self._encoder(i)

    def _mask_of(self, i: int) -> np.ndarray:
        """Robot ``i``'s action mask where it stands (walls and obstacles)."""
        r, c = self.world.positions[i]
        return self._masks[r * self.world.cols + c]

    def _unknown(self, agent) -> KeyError:
        return KeyError(f"{agent!r} is not a robot of this env: the robots are {', '.join(self.possible_agents)}")

    def state(self) -> np.ndarray:
        """Global state: int16 ``(rows, cols)``, 0 free, ``i + 1`` robot ``i``, ``n + 1`` obstacle."""
        if not self._started:
            raise RuntimeError("call reset() before state()")
        return self.world.occupancy()

    def _reset_world(self, seed: int | None) -> None:
        if seed is not None:
            self.np_random, self._np_random_seed = seeding.np_random(seed)
        world, config = self.world, self.config
        if config.random_maps is not None:
            drawn = random_map(config.rows, config.cols, config.n_robots, config.random_maps, self.np_random)
            obstacles = np.zeros((config.rows, config.cols), dtype=bool)
            for cell in drawn.obstacles:
                obstacles[cell] = True
            world.set_map(obstacles, drawn.spawns, drawn.goals)
            if self._masks is not None:
                self._masks = _static_action_masks(world)
        world.reset()
        self.cycle = 0
        self._delivered_cycle = [0] * config.n_robots
        self._arrived = False
        self._started = True

    def _new_info(self, i: int) -> dict:
        world = self.world
        info = {
            "position": world.positions[i],
            "delivery_point": world.goals[i],
            "collisions": 0,
            "moves": 0,
            "delivered": False,
            "return": 0.0,
        }
        if self._mask_info:
            info["action_mask"] = self._mask_of(i)
        return info

    def _move(self, i: int, action: int, info: dict) -> float:
        """Apply one robot's move through the core and update its info in place."""
        world = self.world
        outcome, reward = world.move(i, action)
        pos = world.positions[i]
        info["position"] = pos
        info["moves"] = world.moves[i]
        info["collisions"] = world.collisions[i]
        if outcome == DELIVERED:
            info["delivered"] = True
            self._delivered_cycle[i] = self.cycle + 1
            self._arrived = True
        info["return"] = world.returns[i]
        if self._mask_info:
            info["action_mask"] = self._masks[pos[0] * world.cols + pos[1]]
        return reward

    def _close_cycle(self, order: list[str], infos: dict) -> list[str]:
        """End a cycle over ``order``; return the robots whose episode ends now.

        A robot that delivered during the cycle ends now; everyone ends when all
        have delivered or ``max_cycles`` cycles have passed. With
        ``fixed_agents``, robots end only together.
        """
        self.cycle += 1
        truncate = self.cycle >= self.max_cycles
        if not (truncate or self._arrived):
            return []
        self._arrived = False
        done = self.world.done
        index = self._index
        if self.config.fixed_agents:
            return list(order) if truncate or all(done) else []
        return [a for a in order if truncate or done[index[a]]]

    def episode_summary(self) -> dict:
        """Per-robot return, moves, collisions and delivery; success, makespan, sum of costs.

        ``makespan`` is the cycle of the last delivery and ``sum_of_costs`` the
        total moves of all robots; both are None unless every robot delivered.
        """
        if not self._started:
            raise RuntimeError("call reset() before episode_summary()")
        world = self.world
        agents = self.possible_agents
        success = all(world.done)
        return {
            "returns": {a: world.returns[i] for i, a in enumerate(agents)},
            "moves": {a: world.moves[i] for i, a in enumerate(agents)},
            "collisions": {a: world.collisions[i] for i, a in enumerate(agents)},
            "delivered": {a: world.done[i] for i, a in enumerate(agents)},
            "success": success,
            "cycles": self.cycle,
            "makespan": max(self._delivered_cycle) if success else None,
            "sum_of_costs": sum(world.moves) if success else None,
        }

    def render(self):
        """``"ansi"``: str; ``"rgb_array"``: uint8 ``(H, W, 3)``; ``"human"``: a window, None."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called with render_mode=None; pass render_mode='ansi', "
                "'rgb_array' or 'human' when making the env"
            )
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "ansi":
            return rendering.ansi(self.world)
        frame = rendering.rgb_array(self.world)
        if self.render_mode == "rgb_array":
            return frame
        self._window.show(frame)
        return None

    def close(self) -> None:
        """Close the ``"human"`` window if one is open (a later frame opens it again)."""
        if self._window is not None:
            self._window.close()


class WarehouseEnv(_WarehouseBase, AECEnv):
    """Robots deliver items in a grid warehouse, one move at a time.

    Description:
        A rows x cols grid holds obstacles (shelves) and robots robot_0,
        robot_1, ... Each robot starts on its spawn cell and must reach its
        delivery point. Robots move one at a time in the fixed order robot_0,
        robot_1, ...; each move is applied at once, so a later robot sees an
        earlier robot's new position. A full pass over the robots still acting
        is one cycle.

    Actions:
        ``Discrete(4)``: 0 right (col + 1), 1 left (col - 1), 2 up (row - 1),
        3 down (row + 1). There is no wait action. A move off the grid, into
        an obstacle or into another robot's cell is blocked: the robot stays
        and a collision is counted.

    Observations:
        ``"paper"`` (default): int8 ``(rows, cols)``, 0 empty, 1 this robot,
        2 another robot, 3 obstacle. ``"channels"``: float32
        ``(4, rows, cols)`` one-hot planes of obstacles, this robot, other
        robots and this robot's delivery point. ``"local"``: float32
        ``(3, 2r+1, 2r+1)`` planes centred on the robot: blocked cells, other
        robots, own delivery point (projected onto the border when outside).
        ``state()`` is int16 ``(rows, cols)``: 0 free, i + 1 robot i,
        n_robots + 1 obstacle.

    Rewards:
        Per move: -0.1 for a move to a cell that is not the delivery point,
        -2 for a blocked move (instead of -0.1), +10 for entering the delivery
        point; configurable, plus an optional shaping term ``reward_closer``.
        The best return of a robot whose shortest path has L moves is
        ``10 - 0.1 * (L - 1)``.

    Episode end:
        A robot that enters its delivery point is done: it parks there and
        blocks the cell (``finished="park"``) or leaves the grid
        (``finished="remove"``). It is flagged terminated at the end of that
        cycle, then stepped once with None and removed from ``agents``
        (with ``fixed_agents=True`` it stays as a no-op until the episode
        ends). The episode terminates when every robot has delivered. After
        ``max_cycles`` cycles (default 500) the robots still acting are
        truncated, never terminated. ``episode_summary()`` sums the episode up;
        each robot's info holds only numbers and arrays (``position``,
        ``delivery_point``, ``moves``, ``collisions``, ``delivered``,
        ``return``, and ``action_mask`` when asked for), which every library
        can batch.

    Arguments:
        ``config``: a ``WarehouseConfig`` (default: the report's case 5), and
        any of its fields as keywords overriding it, ``render_mode`` included.
    """

    def __init__(self, config: WarehouseConfig | None = None, *, render_mode: str | None = None, **fields):
        super().__init__()
        self._setup(config, render_mode, fields)
        self.agents = []
        self._ending: list[str] = []

    def agent_iter(self, max_iter: int = 2**63) -> AECIterable:
        """Yield ``agent_selection`` until ``agents`` is empty (or ``max_iter`` times); step it each time."""
        return _AgentIterable(self, max_iter)

    def last(self, observe: bool = True):
        """``(observation, cumulative reward, terminated, truncated, info)`` of ``agent_selection``."""
        try:
            agent = self.agent_selection
        except AttributeError:
            raise RuntimeError("call reset() before last()") from None
        try:
            return (
                self.observe(agent) if observe else None,
                self._cumulative_rewards[agent],
                self.terminations[agent],
                self.truncations[agent],
                self.infos[agent],
            )
        except KeyError:
            if not self.agents:
                raise RuntimeError(_EPISODE_OVER) from None
            raise

    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        """Start an episode: every robot on its spawn (a new map with ``random_maps``); ``options`` is unused."""
        self._reset_world(seed)
        agents = list(self.possible_agents)
        self.agents = agents
        self._order = list(agents)
        self._turn = 0
        self._ending: list[str] = []
        self._last_rewarded = None
        self.rewards = dict.fromkeys(agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(agents, 0.0)
        self.terminations = dict.fromkeys(agents, False)
        self.truncations = dict.fromkeys(agents, False)
        self.infos = {a: self._new_info(i) for i, a in enumerate(agents)}
        self.agent_selection = agents[0]
        if self.render_mode == "human":
            self.render()

    def step(self, action) -> None:
        """Apply the selected robot's action (None once it is terminated or truncated)."""
        if self._ending:
            self._finished_step(action)
            return
        if not self.agents:
            raise RuntimeError(_EPISODE_OVER if self._started else "call reset() before step()")
        agent = self.agent_selection
        if action.__class__ is not int or not 0 <= action < N_ACTIONS:
            action = _check_action(agent, action, self.world.done[self._index[agent]])
        rewards = self.rewards
        last = self._last_rewarded
        if last is not None:
            rewards[last] = 0.0
        i = self._index[agent]
        reward = 0.0 if self.world.done[i] else self._move(i, action, self.infos[agent])
        rewards[agent] = reward
        self._cumulative_rewards[agent] = reward
        self._last_rewarded = agent
        turn = self._turn + 1
        order = self._order
        if turn < len(order):
            self._turn = turn
            self.agent_selection = order[turn]
        else:
            self._end_cycle()
        if self.render_mode == "human":
            self.render()

    def _end_cycle(self) -> None:
        ending = self._close_cycle(self._order, self.infos)
        self._turn = 0
        if ending:
            done = self.world.done
            for a in ending:
                if done[self._index[a]]:
                    self.terminations[a] = True
                else:
                    self.truncations[a] = True
            gone = set(ending)
            self._order = [a for a in self._order if a not in gone]
            self._ending = ending
            self.agent_selection = ending[0]
        else:
            self.agent_selection = self._order[0]

    def _finished_step(self, action) -> None:
        """The None step of a terminated or truncated robot: remove it from the dicts."""
        agent = self._ending[0]
        if action is not None:
            how = "terminated" if self.terminations[agent] else "truncated"
            raise ValueError(
                f"{agent} is {how}: step it with None (PettingZoo's AEC protocol), got {action!r}"
            )
        self._ending.pop(0)
        last = self._last_rewarded
        if last is not None and last != agent:
            self.rewards[last] = 0.0
        self._last_rewarded = None
        for table in (self.rewards, self._cumulative_rewards, self.terminations, self.truncations, self.infos):
            del table[agent]
        self.agents.remove(agent)
        if self._ending:
            self.agent_selection = self._ending[0]
        elif self._order:
            self.agent_selection = self._order[0]


class WarehouseParallelEnv(_WarehouseBase, ParallelEnv):
    """The parallel form of :class:`WarehouseEnv`: one ``step`` is one cycle.

    ``step(actions)`` applies the live robots' actions one at a time in turn
    order (robot_0 first), exactly as the AEC env does, so both forms give the
    same trajectory for the same actions. Robots whose episode ends in a cycle
    appear in that step's dicts, then leave ``agents``; actions given for them
    later are ignored (TorchRL sends one for every robot). Arguments as for
    :class:`WarehouseEnv`.
    """

    def __init__(self, config: WarehouseConfig | None = None, *, render_mode: str | None = None, **fields):
        self._setup(config, render_mode, fields)
        self.agents = []

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; return ``(observations, infos)``. ``options`` is unused."""
        self._reset_world(seed)
        self.agents = list(self.possible_agents)
        self._infos = {a: self._new_info(i) for i, a in enumerate(self.agents)}
        if self.render_mode == "human":
            self.render()
        return {a: self.observe(a) for a in self.agents}, dict(self._infos)

    def step(self, actions: dict):
        """One cycle: every live robot's action in turn order; return the five dicts of PettingZoo.

        Once ``agents`` is empty the episode is over: call ``reset()`` before stepping again.
        """
        agents = self.agents
        if not agents:
            raise RuntimeError(_EPISODE_OVER if self._started else "call reset() before step()")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict {{agent: int}}, got {type(actions).__name__}")
        unknown = actions.keys() - self._index.keys()
        if unknown:
            raise ValueError(
                f"actions given for {sorted(unknown)}, which are not robots of this env "
                f"(possible_agents: {self.possible_agents})"
            )
        checked = []
        for agent in agents:
            if agent not in actions:
                raise ValueError(
                    f"no action for {agent}: give one action per agent in env.agents {agents}"
                )
            action = actions[agent]
            if action.__class__ is not int or not 0 <= action < N_ACTIONS:
                action = _check_action(agent, action, self.world.done[self._index[agent]])
            checked.append(action)
        index, done, infos = self._index, self.world.done, self._infos
        rewards = {}
        for agent, action in zip(agents, checked):
            i = index[agent]
            rewards[agent] = 0.0 if done[i] else self._move(i, action, infos[agent])
        ending = set(self._close_cycle(agents, infos))
        observations = {a: self.observe(a) for a in agents}
        terminations = {a: a in ending and done[index[a]] for a in agents}
        truncations = {a: a in ending and not done[index[a]] for a in agents}
        step_infos = {a: infos[a] for a in agents}
        self.agents = [a for a in agents if a not in ending]
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, step_infos
