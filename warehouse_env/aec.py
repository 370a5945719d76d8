"""The AEC env: robots step one at a time through PettingZoo's AEC protocol, on the core's rules."""

from __future__ import annotations

from pettingzoo import AECEnv
from pettingzoo.utils.env import AECIterable

from warehouse_env.adapter import EPISODE_OVER, WarehouseAdapter, check_action
from warehouse_env.config import WarehouseConfig


class _AgentIterable(AECIterable):
    """``agent_iter()``: refuses to be iterated before ``reset()`` instead of yielding nothing.

    Each ``iter()`` is a generator with the stopping rule of PettingZoo's
    ``AECIterator`` (no agents left, or ``max_iter`` yields), at half its cost per turn.
    """

    def __iter__(self):
        if not self.env._started:
            raise RuntimeError("call reset() before agent_iter()")
        return _agents(self.env, self.max_iter)


def _agents(env, left):
    """Yield ``env.agent_selection`` while ``env.agents`` is not empty, at most ``left`` times."""
    while env.agents and left > 0:
        left -= 1
        yield env.agent_selection


class WarehouseEnv(WarehouseAdapter, AECEnv):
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
        3 down (row + 1). With ``wait_action=True``, ``Discrete(5)``: 4 waits
        (the robot stays, pays the move reward, is never blocked). A move off
        the grid, into an obstacle or into another robot's cell is blocked:
        the robot stays and a collision is counted.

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
        truncated, never terminated. With ``tasks="lifelong"`` a robot that
        delivers gets a new delivery point at once and never finishes: the
        episode ends only by truncation. ``episode_summary()`` sums the
        episode up (``throughput``: deliveries per cycle); each robot's info
        holds only numbers and arrays (``position``, ``delivery_point``,
        ``moves``, ``collisions``, ``delivered``, ``deliveries``, ``return``,
        and ``action_mask`` when asked for), which every library can batch.

    Versions (``Warehouse-v0``):
        0.1.0: the report's one-shot task, four moves. 0.2.0 (next release): ``tasks="lifelong"``,
        ``task_cells`` and ``wait_action`` (defaults unchanged: every 0.1.0
        episode plays the same); infos gain ``deliveries``, the summary
        ``deliveries`` and ``throughput``.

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
                self._encode(self._index[agent]) if observe else None,
                self._cumulative_rewards[agent],
                self.terminations[agent],
                self.truncations[agent],
                self.infos[agent],
            )
        except KeyError:
            if not self.agents:
                raise RuntimeError(EPISODE_OVER) from None
            raise

    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        """Start an episode: every robot on its spawn (a new map with ``random_maps``); ``options`` is unused."""
        self._reset_world(seed)
        agents = list(self.possible_agents)
        self.agents = agents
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
            raise RuntimeError(EPISODE_OVER if self._started else "call reset() before step()")
        agent = self.agent_selection
        world = self.world
        i = world.order[world.turn]
        if action.__class__ is not int or not 0 <= action < self.n_actions:
            action = check_action(agent, action, world.done[i], self.n_actions)
        rewards = self.rewards
        last = self._last_rewarded
        if last is not None:
            rewards[last] = 0.0
        done = world.done
        moving = not done[i]
        reward, ending = world.play_turn(action)
        if moving:  # the adapter's _sync_info, inlined: it runs on every move
            info = self.infos[agent]
            r, c = info["position"] = world.positions[i]
            info["moves"] = world.moves[i]
            info["collisions"] = world.collisions[i]
            info["delivered"] = done[i]
            info["deliveries"] = world.deliveries[i]
            info["delivery_point"] = world.goals[i]
            info["return"] = world.returns[i]
            if self._mask_info:
                info["action_mask"] = world.layout.masks[r][c]
        rewards[agent] = reward
        self._cumulative_rewards[agent] = reward
        self._last_rewarded = agent
        if ending:
            self._end_cycle(ending)
        else:  # the turn passed on, or a cycle closed with nobody ending (turn 0 again)
            self.agent_selection = self.possible_agents[world.order[world.turn]]
        if self._window is not None:
            self.render()

    def _end_cycle(self, ending: list[int]) -> None:
        """The core closed a cycle and ``ending`` robots end: flag them; they take their None step next."""
        names, done = self.possible_agents, self.world.done
        for i in ending:
            table = self.terminations if done[i] else self.truncations
            table[names[i]] = True
        self._ending = [names[i] for i in ending]
        self.agent_selection = self._ending[0]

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
        elif self.world.order:
            self.agent_selection = self.possible_agents[self.world.order[0]]
