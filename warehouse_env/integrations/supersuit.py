"""SuperSuit's route to Stable-Baselines3 (PettingZoo's own SB3 tutorial), with what its SB3 wrapper lacks.

``sb3_vec_env(env, num_envs)`` builds the chain the tutorial writes,
``pettingzoo_env_to_vec_env_v1`` then ``concat_vec_envs_v1``: one SB3 slot per
robot of every copy, one shared policy. SuperSuit's own
``base_class="stable_baselines3"`` wrapper has three faults that this one
fixes: it has no ``seed``, so ``PPO(..., seed=0)`` fails; its copies are
clones with one random state, so with ``random_maps`` every copy draws the
same maps; and it drops truncation, so SB3 never bootstraps the value at
``max_cycles``. SuperSuit needs a fixed set of agents: make the env with
``fixed_agents=True``.
"""

from __future__ import annotations

import numpy as np


def sb3_vec_env(env, num_envs: int = 1, *, num_cpus: int = 0, seed: int | None = None):
    """The parallel ``env`` as a Stable-Baselines3 ``VecEnv`` of ``num_envs`` copies x robots slots.

    ``seed`` seeds copy ``k`` with ``seed + k`` at the first reset (None: fresh
    entropy; ``PPO(..., seed=s)`` overrides it, as for any SB3 VecEnv).
    ``num_cpus``: SuperSuit's worker processes (0: all copies in this process).
    """
    import supersuit
    from stable_baselines3.common.vec_env import VecEnv

    config = getattr(getattr(env, "unwrapped", env), "config", None)
    if config is None or not hasattr(env, "possible_agents") or not hasattr(env, "agents"):
        raise TypeError(f"expected warehouse_env.parallel_env(...), got {type(env).__name__}")
    if not config.fixed_agents:
        raise ValueError("SuperSuit's vector env needs a fixed set of agents: make the env with "
                         "fixed_agents=True (finished robots then stay as no-ops until the episode ends)")

    class SuperSuitVecEnv(VecEnv):
        def __init__(self, venv, first_seed):
            self.venv = venv
            super().__init__(venv.num_envs, venv.observation_space, venv.action_space)
            self._next_seed = first_seed

        def seed(self, seed: int | None = None):
            self._next_seed = seed
            return [None if seed is None else seed + k for k in range(self.num_envs)]

        def reset(self):
            seed, self._next_seed = self._next_seed, None
            observations, self.reset_infos = self.venv.reset(seed=seed)
            return observations

        def step_async(self, actions):
            self.venv.step_async(actions)

        def step_wait(self):
            observations, rewards, terminations, truncations, infos = self.venv.step_wait()
            for info, truncated, terminated in zip(infos, truncations, terminations):
                if truncated and not terminated:
                    info["TimeLimit.truncated"] = True
            return observations, rewards, np.logical_or(terminations, truncations), infos

        def close(self):
            self.venv.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            raise AttributeError("the copies live inside SuperSuit's vector env: set attributes on the env "
                                 "before sb3_vec_env")

        def env_method(self, method_name, *args, indices=None, **kwargs):
            raise AttributeError("the copies live inside SuperSuit's vector env: call methods on the env "
                                 "before sb3_vec_env")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

        def render(self, mode=None):
            return self.venv.render()

    if seed is None:
        seed = int(np.random.SeedSequence().generate_state(1)[0])
    venv = supersuit.concat_vec_envs_v1(supersuit.pettingzoo_env_to_vec_env_v1(env), num_envs, num_cpus=num_cpus,
                                        base_class="gymnasium")
    return SuperSuitVecEnv(venv, seed)
