"""What an env must offer the independent learners: the PettingZoo AEC API, discrete actions, flat observations."""

from __future__ import annotations

from gymnasium import spaces


def check_aec_env(env, *, box_only: bool) -> None:
    """Check that ``env`` is a PettingZoo AEC env with discrete actions (and Box observations)."""
    missing = [m for m in ("reset", "agent_iter", "last", "step", "action_space", "observation_space")
               if not callable(getattr(env, m, None))]
    if missing or not hasattr(env, "possible_agents"):
        raise TypeError(
            f"expected a PettingZoo AEC env (with possible_agents, reset, agent_iter, last, step), "
            f"got {type(env).__name__} lacking {missing or ['possible_agents']}; for a parallel env "
            "use pettingzoo.utils.parallel_to_aec, for ours warehouse_env.env(...)"
        )
    if not env.possible_agents:
        raise ValueError("the env has no agents (possible_agents is empty)")
    for agent in env.possible_agents:
        action_space = env.action_space(agent)
        if not isinstance(action_space, spaces.Discrete):
            raise TypeError(
                f"{agent}'s action space is {action_space}: independent Q-learning and DQN need "
                "gymnasium.spaces.Discrete actions"
            )
        obs_space = env.observation_space(agent)
        allowed = (spaces.Box,) if box_only else (spaces.Box, spaces.Discrete, spaces.MultiDiscrete)
        if not isinstance(obs_space, allowed):
            raise TypeError(
                f"{agent}'s observation space is {obs_space}: this learner needs "
                f"{' or '.join(s.__name__ for s in allowed)} observations (a Dict space, e.g. with an "
                "action mask, is not supported)"
            )
