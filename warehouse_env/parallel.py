"""The parallel env: one ``step`` is one cycle of the core, every live robot moving once in turn order."""

from __future__ import annotations

from pettingzoo import ParallelEnv

from warehouse_env.adapter import EPISODE_OVER, WarehouseAdapter, check_action
from warehouse_env.config import WarehouseConfig


class WarehouseParallelEnv(WarehouseAdapter, ParallelEnv):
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

        Once ``agents`` is empty the episode is over: call ``reset()`` before stepping again. A step
        with no actions then (``step({})``, what wrappers such as SuperSuit's ``black_death`` send
        after the last step) returns five empty dicts and changes nothing; one with actions raises.
        """
        agents = self.agents
        if not agents:
            if self._started and isinstance(actions, dict) and not actions:
                return {}, {}, {}, {}, {}
            raise RuntimeError(EPISODE_OVER if self._started else "call reset() before step()")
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
            if action.__class__ is not int or not 0 <= action < self.n_actions:
                action = check_action(agent, action, self.world.done[self._index[agent]], self.n_actions)
            checked.append(action)
        world, infos, names, index = self.world, self._infos, self.possible_agents, self._index
        values, ending = world.play_cycle(checked)
        for agent in agents:  # a robot that did not move gets the values its info holds already
            self._sync_info(index[agent], infos[agent])
        rewards = dict(zip(agents, values))
        gone = {names[i] for i in ending} if ending else ()
        done = world.done
        encode = self._encode
        observations = {a: encode(index[a]) for a in agents}
        step_infos = {a: infos[a] for a in agents}
        if gone:
            terminations = {a: a in gone and done[index[a]] for a in agents}
            truncations = {a: a in gone and not done[index[a]] for a in agents}
            self.agents = [a for a in agents if a not in gone]
        else:
            terminations, truncations = dict.fromkeys(agents, False), dict.fromkeys(agents, False)
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, step_infos
