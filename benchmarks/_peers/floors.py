"""The do-nothing floors of ``benchmarks/env_throughput.py``: what an AEC env costs with no world, or with only our core.

:class:`DoNothingAEC` is the PettingZoo AEC protocol with nothing behind it;
:class:`CoreFloorAEC` adds the turns of our core and its observation encoder,
the work no adapter over the core can avoid.
"""

from __future__ import annotations

from pettingzoo import AECEnv

import warehouse_env
from warehouse_env import WarehouseConfig
from warehouse_env.observations import make_encoder


class DoNothingAEC(AECEnv):
    """The PettingZoo AEC protocol with no world: the floor of any AEC env's cost.

    It has the agents, spaces and episode length (``max_cycles`` cycles, then
    every agent is truncated) of a warehouse config and always returns the same
    observation, the config's first one. Actions are ignored.
    """

    metadata = {"name": "do_nothing_v0", "render_modes": []}

    def __init__(self, config: WarehouseConfig):
        super().__init__()
        model = warehouse_env.raw_env(config)
        model.reset(seed=0)
        self.possible_agents = list(model.possible_agents)
        self._observation_spaces = {a: model.observation_space(a) for a in self.possible_agents}
        self._action_spaces = {a: model.action_space(a) for a in self.possible_agents}
        self._observation = model.observe(self.possible_agents[0])
        self._observation.flags.writeable = False
        self.max_cycles = config.max_cycles
        self.agents = []

    def observation_space(self, agent: str):
        return self._observation_spaces[agent]

    def action_space(self, agent: str):
        return self._action_spaces[agent]

    def observe(self, agent: str):
        return self._observation

    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        agents = list(self.possible_agents)
        self.agents = agents
        self.rewards = dict.fromkeys(agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(agents, 0.0)
        self.terminations = dict.fromkeys(agents, False)
        self.truncations = dict.fromkeys(agents, False)
        self.infos = {a: {} for a in agents}
        self.agent_selection = agents[0]
        self._turn = 0
        self._cycle = 0

    def step(self, action) -> None:
        agent = self.agent_selection
        if self.truncations[agent]:
            for table in (self.rewards, self._cumulative_rewards, self.terminations, self.truncations,
                          self.infos):
                del table[agent]
            del self.agents[0]
            if self.agents:
                self.agent_selection = self.agents[0]
            return
        self._turn += 1
        if self._turn < len(self.agents):
            self.agent_selection = self.agents[self._turn]
            return
        self._turn = 0
        self._cycle += 1
        if self._cycle >= self.max_cycles:
            for a in self.agents:
                self.truncations[a] = True
        self.agent_selection = self.agents[0]


class CoreFloorAEC(DoNothingAEC):
    """The do-nothing floor plus the work no adapter over our core can avoid.

    Each step plays the acting robot's turn with the core's
    ``Warehouse.play_turn`` (its move, the turn order, the end of the cycle:
    who ends, truncation at ``max_cycles``), a robot whose episode ended takes
    its None step and leaves, and each ``observe`` runs our observation
    encoder. ``raw_env`` over this floor is the cost of the AEC adapter
    itself: its infos, reward dicts and safety checks.
    """

    metadata = {"name": "core_floor_v0", "render_modes": []}

    def __init__(self, config: WarehouseConfig):
        super().__init__(config)
        model = warehouse_env.raw_env(config)
        self._world = model.world
        self._encode = make_encoder(config.observation, self._world, config.view_radius).__call__  # as raw_env does
        self._index = {a: i for i, a in enumerate(self.possible_agents)}

    def observe(self, agent: str):
        return self._encode(self._index[agent])

    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        super().reset(seed, options)
        self._world.reset()
        self._ending: list[str] = []

    def step(self, action) -> None:
        names, world = self.possible_agents, self._world
        if self._ending:
            agent = self._ending.pop(0)
            for table in (self.rewards, self._cumulative_rewards, self.terminations, self.truncations,
                          self.infos):
                del table[agent]
            self.agents.remove(agent)
            if self.agents:
                self.agent_selection = self._ending[0] if self._ending else names[world.order[0]]
            return
        _, ending = world.play_turn(action)
        if ending:
            for i in ending:
                (self.terminations if world.done[i] else self.truncations)[names[i]] = True
            self._ending = [names[i] for i in ending]
            self.agent_selection = self._ending[0]
        else:
            self.agent_selection = names[world.order[world.turn]]

