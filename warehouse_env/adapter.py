"""What the PettingZoo front ends share: config resolution, action checks, spaces, infos, rendering.

:class:`WarehouseAdapter` holds one :class:`~warehouse_env.core.Warehouse`
and translates between robot names and indices; every rule (moves, turns,
cycles, flags, truncation, the summary) is the core's. The AEC env
(:mod:`warehouse_env.aec`) and the parallel env (:mod:`warehouse_env.parallel`)
add their protocols on top.
"""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from warehouse_env import render as rendering
from warehouse_env.config import WarehouseConfig
from warehouse_env.core import N_ACTIONS, Warehouse
from warehouse_env.draws import first_key, next_key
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


EPISODE_OVER = "the episode is over (env.agents is empty): call reset()"


def actions_text(n_actions: int) -> str:
    """The actions' range and names, for error messages: ``0..3 (0 right, ...)``, ``0..4`` with the wait action."""
    names = "0 right, 1 left, 2 up, 3 down" + (", 4 wait" if n_actions > N_ACTIONS else "")
    return f"0..{n_actions - 1} ({names})"


def check_action(agent: str, action, delivered: bool, n_actions: int = N_ACTIONS) -> int:
    """Return ``action`` as an int in ``0..n_actions - 1``, or raise a clear error (slow path).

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
            f"the episode ends: give it any int action 0..{n_actions - 1} (it is ignored), not None"
        )
    if action is None:
        raise ValueError(
            f"{agent} is still acting: None is only for robots whose termination or "
            f"truncation is True; give an int action {actions_text(n_actions)}"
        )
    if isinstance(action, bool) or not isinstance(action, int):
        raise TypeError(
            f"action for {agent} must be an int {actions_text(n_actions)}, "
            f"got {action!r} of type {type(action).__name__}"
        )
    if not 0 <= action < n_actions:
        raise ValueError(f"action for {agent} must be in {actions_text(n_actions)}, got {action}")
    return action


class WarehouseAdapter:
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
            max_cycles=config.max_cycles,
            fixed_agents=config.fixed_agents,
            wait_action=config.wait_action,
            lifelong=config.lifelong,
            task_cells=config.task_cells,
        )
        self.n_actions = config.n_actions
        """4 moves, 5 actions with the wait action."""
        self._encoder = make_encoder(config.observation, self.world, config.view_radius)
        if config.flatten:
            self._encoder = FlatEncoder(self._encoder)
        if config.mask_in_observation:
            self._encoder = MaskedEncoder(self._encoder, self._mask_of, config.n_actions)
        self._encode = self._encoder.__call__  # a bound method: half the cost of calling the instance
        self._observation_spaces = {a: self._encoder.space for a in self.possible_agents}
        self._action_spaces = {a: spaces.Discrete(config.n_actions) for a in self.possible_agents}
        self.state_space = spaces.Box(
            0, config.n_robots + 1, (config.rows, config.cols), dtype=np.int16
        )
        self._mask_info = config.action_mask
        self._started = False
        self.np_random = seeding.np_random()[0]
        self._task_key: int | None = None

    @property
    def cycle(self) -> int:
        """Cycles completed in the current episode."""
        return self.world.cycle

    def observation_space(self, agent: str) -> spaces.Space:
        """The cached observation space of ``agent`` (the same ``Box`` for every robot)."""
        try:
            return self._observation_spaces[agent]
        except KeyError:
            raise self._unknown(agent) from None

    def action_space(self, agent: str) -> spaces.Space:
        """``Discrete(4)``: 0 right, 1 left, 2 up, 3 down; ``Discrete(5)`` with the wait action, 4."""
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
        return self._encode(i)

    def _mask_of(self, i: int) -> np.ndarray:
        """Robot ``i``'s action mask where it stands (walls and obstacles)."""
        r, c = self.world.positions[i]
        return self.world.layout.masks[r][c]

    def _unknown(self, agent) -> KeyError:
        return KeyError(f"{agent!r} is not a robot of this env: the robots are {', '.join(self.possible_agents)}")

    def state(self) -> np.ndarray:
        """Global state: int16 ``(rows, cols)``, 0 free, ``i + 1`` robot ``i``, ``n + 1`` obstacle."""
        if not self._started:
            raise RuntimeError("call reset() before state()")
        return self.world.occupancy()

    def _reset_world(self, seed: int | None) -> None:
        """A new episode of the world: a new map with ``random_maps``, a new task key with lifelong tasks.

        The map is drawn from the env's generator; the task key too after a
        seed (and at the first reset), else it follows from the last one
        (:func:`warehouse_env.draws.next_key`), as ``vector_env``'s kernel derives it.
        """
        if seed is not None:
            self.np_random = seeding.np_random(seed)[0]
        world, config = self.world, self.config
        if config.random_maps is not None:
            drawn = random_map(config.rows, config.cols, config.n_robots, config.random_maps, self.np_random)
            obstacles = np.zeros((config.rows, config.cols), dtype=bool)
            for cell in drawn.obstacles:
                obstacles[cell] = True
            world.set_map(obstacles, drawn.spawns, drawn.goals)
        if config.lifelong:
            self._task_key = first_key(self.np_random) if seed is not None or self._task_key is None \
                else next_key(self._task_key)
        world.reset(self._task_key)
        self._started = True

    def _new_info(self, i: int) -> dict:
        world = self.world
        info = {
            "position": world.positions[i],
            "delivery_point": world.goals[i],
            "collisions": 0,
            "moves": 0,
            "delivered": False,
            "deliveries": 0,
            "return": 0.0,
        }
        if self._mask_info:
            info["action_mask"] = self._mask_of(i)
        return info

    def _sync_info(self, i: int, info: dict) -> None:
        """Robot ``i``'s info after its move, updated in place."""
        world = self.world
        r, c = info["position"] = world.positions[i]
        info["moves"] = world.moves[i]
        info["collisions"] = world.collisions[i]
        info["delivered"] = world.done[i]
        info["deliveries"] = world.deliveries[i]
        info["delivery_point"] = world.goals[i]
        info["return"] = world.returns[i]
        if self._mask_info:
            info["action_mask"] = world.layout.masks[r][c]

    def episode_summary(self) -> dict:
        """Per-robot return, moves, collisions, delivery and deliveries; success, makespan, sum of costs, throughput.

        ``makespan`` is the cycle of the last delivery and ``sum_of_costs`` the
        total moves of all robots; both are None unless every robot delivered
        (never under lifelong tasks). ``throughput`` is all robots' deliveries
        per cycle (POGEMA's ``avg_throughput``).
        """
        if not self._started:
            raise RuntimeError("call reset() before episode_summary()")
        return self.world.summary(self.possible_agents)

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


