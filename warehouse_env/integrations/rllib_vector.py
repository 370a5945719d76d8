"""RLlib (new API stack): ``warehouse_env.vector_env`` behind RLlib's ``VectorMultiAgentEnv``, one call for K warehouses.

RLlib's ``MultiAgentEnvRunner`` builds its envs with ``make_vec`` into a
``SyncVectorMultiAgentEnv``, a Python loop over ``num_envs_per_env_runner``
``MultiAgentEnv`` copies; it takes no vector env class of one's own. So this
module gives two classes:

* ``WarehouseVectorMultiAgentEnv``: RLlib's ``VectorMultiAgentEnv`` over
  ``warehouse_env.vector_env(config, num_envs=K)``: one ``step`` steps the K
  warehouses together (the numba kernels) and returns RLlib's per-warehouse
  lists of per-robot dicts, the ones :class:`~warehouse_env.integrations.rllib.WarehouseMultiAgentEnv`
  gives (observations, rewards, flags with ``"__all__"``), with these infos
  per robot: ``moves``, ``collisions``, ``delivered``, ``return`` and, with
  ``action_mask=True``, ``action_mask`` (not at an episode's last step).
* ``WarehouseVectorEnvRunner``: the ``MultiAgentEnvRunner`` that builds it,
  for ``.env_runners(env_runner_cls=WarehouseVectorEnvRunner,
  num_envs_per_env_runner=K)`` beside ``.environment(WarehouseMultiAgentEnv,
  env_config=...)``. The env config is the same as the per-env path's.

Auto-reset: the vector env resets a finished warehouse within the step that
ends it (its ``final_*`` infos), where RLlib's sync vector env resets it in the
next call. The runner bridges that: a finished warehouse's step returns the
finished episode's last observations, and the new episode RLlib makes for it
starts at once from the reset observations the env kept, so RLlib's episodes
hold the same steps as the per-env path and no call is spent on a reset.

Seeding: the runner resets with RLlib's seed for it (``config.seed`` plus its
worker index), warehouse k with that seed plus k, as ``SyncVectorMultiAgentEnv``
seeds its copies. Importing this module does not import ray; the classes are
built on first access.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

import warehouse_env
from warehouse_env.integrations import rllib

INFO_KEYS = ("moves", "collisions", "delivered", "return")
"""The per-robot infos of every step, from the vector env's arrays (``final_*`` at an episode's end)."""


def __getattr__(name: str):
    if name not in ("WarehouseVectorMultiAgentEnv", "WarehouseVectorEnvRunner"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    built = _build_classes()
    globals().update(built)
    return built[name]


def _build_classes() -> dict:
    from ray.rllib.callbacks.utils import make_callback
    from ray.rllib.env.env_context import EnvContext
    from ray.rllib.env.multi_agent_env import MultiAgentEnv
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner
    from ray.rllib.env.vector.vector_multi_agent_env import VectorMultiAgentEnv
    from ray.rllib.utils import metrics as m

    class _Spaces(MultiAgentEnv):
        """What RLlib reads of ``env.envs[k]``: the robots and their spaces. Never stepped."""

        def __init__(self, agents: list[str], observation_spaces: dict, action_spaces: dict):
            super().__init__()
            self.possible_agents = self.agents = list(agents)
            self.observation_spaces, self.action_spaces = observation_spaces, action_spaces

        def reset(self, *, seed=None, options=None):
            raise NotImplementedError("the warehouses are stepped together by WarehouseVectorMultiAgentEnv")

        step = reset

    class WarehouseVectorMultiAgentEnv(VectorMultiAgentEnv):
        """``warehouse_env.vector_env`` as RLlib's ``VectorMultiAgentEnv`` (see the module docstring).

        ``config``: the ``env_config`` of :class:`~warehouse_env.integrations.rllib.WarehouseMultiAgentEnv`
        (``WarehouseConfig`` fields, ``"config"`` for a base config;
        ``flatten`` defaults to True). ``vector`` is the wrapped
        :class:`~warehouse_env.vector.VectorWarehouse`; ``envs`` holds one
        object per warehouse with its robots' spaces, what RLlib's runner reads.
        """

        metadata = {"autoreset_mode": "same_step"}

        def __init__(self, config: dict | None = None, *, num_envs: int, backend: str | None = None):
            super().__init__()
            fields = {"flatten": True, **(config or {})}
            if fields.get("render_mode") is not None:
                raise ValueError("WarehouseVectorMultiAgentEnv does not render: leave render_mode None")
            base = fields.pop("config", None)
            self.vector = warehouse_env.vector_env(base, num_envs=num_envs, backend=backend, **fields)
            like = rllib.WarehouseMultiAgentEnv({"config": self.vector.config})  # the per-env path's spaces
            settings = self.vector.config
            self._masked, self._action_mask = settings.mask_in_observation, settings.action_mask
            self._channels_last = not settings.flatten and settings.observation != "paper"
            self.num_envs = self.vector.num_envs
            self.possible_agents = list(like.possible_agents)
            self.single_observation_spaces = dict(like.observation_spaces)
            self.single_action_spaces = dict(like.action_spaces)
            self.single_observation_space = spaces.Dict(self.single_observation_spaces)
            self.single_action_space = spaces.Dict(self.single_action_spaces)
            self.envs = [_Spaces(self.possible_agents, self.single_observation_spaces, self.single_action_spaces)
                         for _ in range(self.num_envs)]
            self._index = {agent: i for i, agent in enumerate(self.possible_agents)}
            self._pending: dict[int, tuple[dict, dict]] = {}
            like.close()

        def reset(self, *, seed: int | None = None, options: dict | None = None):
            """Start every warehouse anew (warehouse k with ``seed + k``); return lists of per-robot dicts."""
            super().reset(seed=seed)
            observations, infos = self.vector.reset(seed=seed)
            self._pending.clear()
            obs, extra = self._observations(observations), self._masks(observations, infos)
            every = [True] * len(self.possible_agents)
            pairs = [self._dicts(k, obs, extra, infos, "", every) for k in range(self.num_envs)]
            return [p[0] for p in pairs], [p[1] for p in pairs]

        def step(self, actions: list[dict]):
            """One cycle in every warehouse: ``actions[k]`` maps warehouse k's acting robots to moves."""
            if len(actions) != self.num_envs:
                raise ValueError(f"step takes one action dict per warehouse ({self.num_envs}), got {len(actions)}")
            moves = np.zeros((self.num_envs, len(self.possible_agents)), np.int64)
            for k, chosen in enumerate(actions):
                for agent, action in chosen.items():
                    moves[k, self._index[agent]] = action
            observations, rewards, terminations, truncations, infos = self.vector.step(moves)
            ended, active = infos["episode_end"].tolist(), infos["active"].tolist()
            obs, extra = self._observations(observations), self._masks(observations, infos)
            final = final_extra = None
            if any(ended):
                final_raw = infos["final_observation"]
                if self._masked:
                    final_raw = {"observation": final_raw, "action_mask": infos["final_action_mask"]}
                final, final_extra = self._observations(final_raw), self._masks(final_raw, None)
            rewards, terminations, truncations = rewards.tolist(), terminations.tolist(), truncations.tolist()
            success = infos["final_success"].tolist()
            out = [], [], [], [], []
            for k in range(self.num_envs):
                if ended[k]:
                    o, i = self._dicts(k, final, final_extra, infos, "final_", active[k])
                    every = [True] * len(self.possible_agents)
                    self._pending[k] = self._dicts(k, obs, extra, infos, "", every)
                else:
                    o, i = self._dicts(k, obs, extra, infos, "", active[k])
                r = {a: rewards[k][j] for j, a in enumerate(self.possible_agents) if active[k][j]}
                te = {a: terminations[k][j] for j, a in enumerate(self.possible_agents) if active[k][j]}
                tr = {a: truncations[k][j] for j, a in enumerate(self.possible_agents) if active[k][j]}
                te["__all__"] = ended[k] and success[k]
                tr["__all__"] = ended[k] and not success[k]
                for part, value in zip(out, (o, r, te, tr, i)):
                    part.append(value)
            return out

        def pop_reset(self, k: int) -> tuple[dict, dict] | None:
            """Warehouse k's new episode's observations and infos, if its last step ended one (then forgotten)."""
            return self._pending.pop(k, None)

        def close_extras(self, **kwargs):
            self.vector.close()

        def _observations(self, raw) -> np.ndarray:
            """``(num_envs, robots, ...)`` observations in RLlib's layout (channels last where the per-env path has them)."""
            x = raw["observation"] if self._masked else raw
            return np.moveaxis(x, 2, -1) if self._channels_last else x

        def _masks(self, raw, infos) -> tuple:
            """``(float32 masks for the observation or None, int masks for the infos or None)``."""
            in_obs = raw["action_mask"].astype(np.float32) if self._masked else None
            in_infos = infos["action_mask"] if self._action_mask and infos is not None else None
            return in_obs, in_infos

        def _dicts(self, k: int, obs, extra, infos, prefix: str, active) -> tuple[dict, dict]:
            """Warehouse k's observations and infos of the acting robots; ``prefix="final_"`` for an ended episode."""
            in_obs, in_infos = extra
            columns = [infos[prefix + key][k].tolist() for key in INFO_KEYS]
            observations, per_robot = {}, {}
            for j, agent in enumerate(self.possible_agents):
                if not active[j]:
                    continue
                x = np.ascontiguousarray(obs[k, j])
                observations[agent] = {"observations": x, "action_mask": in_obs[k, j]} if self._masked else x
                per_robot[agent] = {key: column[j] for key, column in zip(INFO_KEYS, columns)}
                if in_infos is not None and not prefix:
                    per_robot[agent]["action_mask"] = in_infos[k, j].copy()
            return observations, per_robot

    class WarehouseVectorEnvRunner(MultiAgentEnvRunner):
        """RLlib's ``MultiAgentEnvRunner`` sampling ``num_envs_per_env_runner`` warehouses through one vector env.

        ``config.env`` must be :class:`~warehouse_env.integrations.rllib.WarehouseMultiAgentEnv`
        (its ``env_config`` is the vector env's); everything else is RLlib's runner.
        """

        def make_env(self):
            if self.config.env is not rllib.WarehouseMultiAgentEnv:
                raise ValueError("WarehouseVectorEnvRunner builds warehouse_env.vector_env: set "
                                 f".environment(WarehouseMultiAgentEnv, env_config=...), not {self.config.env!r}")
            if self.env is not None:
                self.env.close()
            context = self.config.env_config
            if not isinstance(context, EnvContext):
                context = EnvContext(context, worker_index=self.worker_index, num_workers=self.config.num_env_runners,
                                     remote=self.config.remote_worker_envs)
            self.env = WarehouseVectorMultiAgentEnv(dict(context), num_envs=self.config.num_envs_per_env_runner)
            self.num_envs = self.env.num_envs
            self._needs_initial_reset = True
            make_callback("on_environment_created", callbacks_objects=self._callbacks,
                          callbacks_functions=self.config.callbacks_on_environment_created,
                          kwargs={"env_runner": self, "metrics_logger": self.metrics, "env": self.env,
                                  "env_context": context})

        def sample(self, **kwargs):
            """RLlib's ``sample``; the step counts it logs per env step are logged once, summed, at the end."""
            self._counts = {}
            try:
                return super().sample(**kwargs)
            finally:
                self._log_counts()

        def _increase_sampled_metrics(self, num_steps, next_obs, episode):
            # RLlib logs ~10 metrics per env step (a third of the sampling time with many warehouses):
            # add them up here and log the sums when sample() ends, the same totals.
            counts = self._counts
            keys = [((m.NUM_ENV_STEPS_SAMPLED,), "sum", num_steps),
                    ((m.NUM_ENV_STEPS_SAMPLED_LIFETIME,), "lifetime_sum", num_steps)]
            if episode.is_done:
                keys += [((m.NUM_EPISODES,), "sum", 1), ((m.NUM_EPISODES_LIFETIME,), "lifetime_sum", 1)]
            for aid in next_obs:
                module = episode.module_for(aid)
                keys += [((m.NUM_AGENT_STEPS_SAMPLED, str(aid)), "sum", 1),
                         ((m.NUM_AGENT_STEPS_SAMPLED_LIFETIME, str(aid)), "lifetime_sum", 1),
                         ((m.NUM_MODULE_STEPS_SAMPLED, module), "sum", 1),
                         ((m.NUM_MODULE_STEPS_SAMPLED_LIFETIME, module), "lifetime_sum", 1)]
            for key, reduce, n in keys:
                counts[key, reduce] = counts.get((key, reduce), 0) + n
            return num_steps

        def _log_counts(self):
            for (key, reduce), n in self._counts.items():
                self.metrics.log_value(key[0] if len(key) == 1 else key, n, reduce=reduce,
                                       with_throughput=key == (m.NUM_ENV_STEPS_SAMPLED_LIFETIME,))
            self._counts = {}

        def _new_episode(self, env_index, episodes=None):
            episodes = episodes if episodes is not None else self._ongoing_episodes
            super()._new_episode(env_index, episodes)
            pending = self.env.pop_reset(env_index) if self.env is not None else None
            if pending is not None:  # the warehouse was reset in the step that ended its episode
                episodes[env_index].add_env_reset(observations=pending[0], infos=pending[1])
                self._make_on_episode_callback("on_episode_start", env_index, episodes)

    for cls in (WarehouseVectorMultiAgentEnv, WarehouseVectorEnvRunner):
        cls.__module__, cls.__qualname__ = __name__, cls.__name__
    return {"WarehouseVectorMultiAgentEnv": WarehouseVectorMultiAgentEnv,
            "WarehouseVectorEnvRunner": WarehouseVectorEnvRunner}
