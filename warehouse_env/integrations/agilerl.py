"""AgileRL: its IPPO, with two fixes, for robots that share one network.

AgileRL groups agents by the prefix of their names, so ``robot_0``,
``robot_1``, ... share one actor and one critic (group ``"robot"``).
``IPPO.learn`` of AgileRL 2.58 then misaligns the group's experiences: it
lays the observations and actions out robot by robot (all of robot_0's steps,
then robot_1's), but the log-probabilities, values, rewards and advantages
step by step (robot_0 and robot_1 at step 0, then at step 1, ...). Each
observation is trained with another robot's or another step's advantage, and
a group of two or more robots does not learn. And ``get_action`` fails on
the action masks that AgileRL's vector env batches into arrays (``None in
[array, ...]`` raises "The truth value of an array ... is ambiguous").
``IPPO`` here is AgileRL's class with both fixed: ``learn`` hands a group's
observations and actions to AgileRL as one agent whose environments are the
robots' environments side by side (the layout AgileRL uses for the rest),
and the masks are collected without the faulty test. Everything else is
AgileRL's.

AgileRL's vector env also needs ``fixed_agents=True`` (it fills a departed
robot's observation with NaN, which crashes IPPO), and its default networks
take ``flatten=True`` observations (they refuse the 2-D ``"paper"`` grid).
``action_mask=True`` puts the masks where AgileRL reads them, the infos.

AgileRL is imported on first use of ``IPPO``:
``from warehouse_env.integrations.agilerl import IPPO``.
"""

from __future__ import annotations

import functools

import numpy as np


def __getattr__(name: str):
    """``IPPO``, made (and AgileRL imported) on first use."""
    if name == "IPPO":
        return _ippo_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@functools.cache
def _ippo_class() -> type:
    try:
        import torch
        from agilerl.algorithms import IPPO as AgileRLIPPO
    except ImportError as error:
        raise ImportError(
            f"warehouse_env.integrations.agilerl needs AgileRL ({error}): "
            'pip install "warehouse-env[agilerl]" (after pip install torch==2.13.0)'
        ) from error

    class IPPO(AgileRLIPPO):
        """AgileRL's IPPO (same arguments), whose ``learn`` pairs each observation of a group of
        robots with that robot's own log-probability, value and advantage, and which takes
        action masks from a vector env's infos."""

        def learn(self, experiences):
            """AgileRL's ``learn`` on the same 8-tuple, each group's states and actions merged."""
            states, actions, *rest = experiences
            return super().learn((self._merge_groups(states), self._merge_groups(actions), *rest))

        def extract_action_masks(self, infos: dict) -> dict:
            """``{group: masks of its agents stacked, or None}`` from ``infos[agent]["action_mask"]``."""
            masks: dict[str, list] = {group: [] for group in self.observation_space}
            for agent_id, info in infos.items():
                if isinstance(info, dict):  # the vector env adds "_robot_0": array entries too
                    masks[self._group(agent_id)].append(info.get("action_mask"))
            for group, group_masks in masks.items():
                if any(mask is None for mask in group_masks) and any(mask is not None for mask in group_masks):
                    raise ValueError(f"some agents of group {group!r} give an action mask and some do not")
            return {group: torch.Tensor(np.array(group_masks)) if group_masks and group_masks[0] is not None
                    else None for group, group_masks in masks.items()}

        def _merge_groups(self, per_agent: dict) -> dict:
            """``{agent: T steps x E envs x ...}`` to ``{first agent of a group: T x (members x E) x ...}``."""
            groups: dict[str, list[str]] = {}
            for agent_id in per_agent:
                groups.setdefault(self._group(agent_id), []).append(agent_id)
            return {
                members[0]: np.concatenate([np.asarray(per_agent[a]) for a in members], axis=1)
                for members in groups.values()
            }

        def _group(self, agent_id: str) -> str:
            return self.get_group_id(agent_id) if self.has_grouped_agents() else agent_id

    IPPO.__module__, IPPO.__qualname__ = __name__, "IPPO"  # pickled by reference, as AgileRL's own
    return IPPO
