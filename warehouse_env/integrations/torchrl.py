"""TorchRL: the warehouse as a TorchRL ``EnvBase``, one env through ``PettingZooWrapper`` or K on the batch simulator.

``make_env(...)`` wraps the parallel env with the flags its episodes need;
``batch_env(num_envs=K, ...)`` is an ``EnvBase`` of ``batch_size=[K]`` over
:func:`warehouse_env.vector_env` (the way VMAS plugs into TorchRL and
BenchMARL), with the same keys, one cycle of every warehouse per ``step``.
With TorchRL's defaults for a parallel env (``done_on_any=True``) the env is
declared done, and reset, when the *first* robot delivers; a robot that leaves
``agents`` needs ``use_mask=True``. TorchRL's AEC path does not work here: it
steps the selected robot with a sampled action even once that robot is
terminated, where PettingZoo's protocol requires None.

Both default to ``fixed_agents=True``: a robot that has delivered stays as a
no-op (reward 0, action ignored) and every robot's done is set in the
episode's last step only. TorchRL's collector ends a trajectory at any done
key, so it then gives one trajectory id per episode. With
``fixed_agents=False`` a robot leaves when it ends (``mask`` False) and reads
done from then on, so each step after that starts a new trajectory id.

What TorchRL sees, one group ``"robots"`` of all robots (batch dim n_robots):

* ``("robots", "observation")``: the env's observation (``flatten=True`` for
  MLP policies such as ``MultiAgentMLP``);
* ``("robots", "action_mask")``: bool ``(n_robots, 4)``, the moves not
  blocked by walls or obstacles (``(n_robots, 5)`` with ``wait_action=True``,
  the wait always allowed); the categorical action spec carries it too;
* ``("robots", "mask")``: all True while the episode runs; with
  ``fixed_agents=False``, False for robots whose episode has ended, which
  from then on read zeros (set ``loss.loss_mask_key = ("robots", "mask")``);
* ``("robots", "done" | "terminated" | "truncated")`` per robot, and the root
  ``"done"`` once every robot is done (all delivered, or ``max_cycles``);
  under lifelong tasks (``tasks="lifelong"``) no robot ever terminates: every
  robot and the root are truncated together at ``max_cycles``;
* ``("robots", "info", key)``: the env's infos (position, moves, ...;
  ``make_env`` only).

``batch_env`` puts a leading dim K before all of these. Its warehouses reset
themselves when their episode ends (the simulator's auto-reset): the step
that ends one returns its final observation, and the reset that TorchRL then
asks for (``"_reset"`` True there) returns the first observation of the new
episode without stepping anything. ``reset()`` without ``"_reset"`` starts
every warehouse afresh.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

from warehouse_env.config import WarehouseConfig

GROUP = "robots"
"""The name of the one agent group (all robots, in turn order)."""
DEFAULTS = {"action_mask": True, "fixed_agents": True}
"""The env fields that :func:`make_env` and :func:`batch_env` set unless given (over the config's)."""


def make_env(config: WarehouseConfig | None = None, *, seed: int | None = None, device=None, **fields):
    """A ``torchrl.envs.PettingZooWrapper`` over ``warehouse_env.parallel_env(config, **fields)``.

    ``config`` and ``fields`` are those of ``warehouse_env.parallel_env``;
    two default to True here, over the config's: ``action_mask`` (pass
    ``action_mask=False`` to drop ``("robots", "action_mask")``) and
    ``fixed_agents`` (one trajectory id per episode; ``fixed_agents=False``:
    robots leave when they end, module docstring). ``seed`` seeds the first
    reset, ``device`` is TorchRL's. Wrap it in ``SerialEnv`` / ``ParallelEnv``
    for several copies.
    """
    import torchrl
    from torchrl.envs import PettingZooWrapper

    from warehouse_env import parallel_env

    env = parallel_env(config, **{**DEFAULTS, **fields})
    masked = env.config.action_mask or env.config.mask_in_observation
    if masked and not env.config.fixed_agents and _version(torchrl.__version__) < (0, 13):
        raise ValueError(
            f"torchrl {torchrl.__version__} fails (KeyError) on the action mask of a robot that has left "
            "(fixed in torchrl 0.13): upgrade torchrl, or leave fixed_agents=True (make_env's default: "
            "finished robots stay as no-ops), or drop the mask (action_mask=False, mask_in_observation=False)"
        )
    with warnings.catch_warnings():
        # A notice, on every construction, that TorchRL's own tests use another PettingZoo, and
        # torch's note that the env's cached action masks are read-only (TorchRL copies them).
        warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")
        warnings.filterwarnings("ignore", message="The given NumPy array is not writable")
        return PettingZooWrapper(
            env,
            group_map={GROUP: list(env.possible_agents)},
            use_mask=True,
            done_on_any=False,
            categorical_actions=True,
            seed=seed,
            device=device,
        )


def batch_env(config: WarehouseConfig | None = None, *, num_envs: int, seed: int | None = None, device=None,
              backend: str | None = None, **fields):
    """A TorchRL ``EnvBase`` of ``batch_size=[num_envs]`` over ``warehouse_env.vector_env(config, **fields)``.

    One agent group ``"robots"`` (module docstring), one cycle per ``step``:
    ``("robots", "action")`` int64 ``(num_envs, robots)``. ``action_mask`` and
    ``fixed_agents`` default to True here, as for :func:`make_env`; the
    categorical action spec follows the mask, so ``rand_action`` draws free
    moves. ``seed`` seeds warehouse k with ``seed + k`` at the first reset
    (``set_seed`` at the next one); ``backend`` is ``vector_env``'s;
    ``device`` is TorchRL's.
    """
    from warehouse_env import vector_env

    # copy=False: the env keeps copies of what it needs and hands TorchRL tensors made from the arrays.
    vector = vector_env(config, num_envs=num_envs, seed=seed, backend=backend, copy=False,
                        **{**DEFAULTS, **fields})
    if vector.config.mask_in_observation:
        raise ValueError("batch_env gives the action mask as ('robots', 'action_mask'): leave mask_in_observation off")
    return _batch_env_class()(vector, device=device)


@functools.cache
def _batch_env_class():
    """The ``EnvBase`` subclass behind :func:`batch_env` (defined once torchrl is imported)."""
    import torch
    from tensordict import TensorDict
    from torchrl.data import Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase

    class WarehouseBatchEnv(EnvBase):
        """K warehouses of the batch simulator as one TorchRL env (see :func:`batch_env`)."""

        def __init__(self, vector, device=None):
            k, n, a = vector.num_envs, vector.num_robots, vector.config.n_actions
            super().__init__(device=device, batch_size=torch.Size([k]), allow_done_after_reset=False)
            self.vector = vector
            """The batch simulator."""
            self._masked = vector.config.action_mask
            dtype = torch.from_numpy(np.zeros(0, dtype=vector.observation_dtype)).dtype
            robots = {"observation": Unbounded((k, n, *vector.observation_shape), dtype=dtype, device=self.device),
                      "mask": Categorical(2, (k, n), dtype=torch.bool, device=self.device)}
            if self._masked:
                robots["action_mask"] = Categorical(2, (k, n, a), dtype=torch.bool, device=self.device)
            self.observation_spec = Composite({GROUP: Composite(robots, shape=(k, n))}, shape=(k,))
            self.action_spec = Composite({GROUP: Composite(
                {"action": Categorical(a, (k, n), dtype=torch.int64, device=self.device)}, shape=(k, n))}, shape=(k,))
            self.reward_spec = Composite({GROUP: Composite(
                {"reward": Unbounded((k, n, 1), device=self.device)}, shape=(k, n))}, shape=(k,))
            flags = ("done", "terminated", "truncated")
            self.done_spec = Composite(
                {**{f: Categorical(2, (k, 1), dtype=torch.bool, device=self.device) for f in flags},
                 GROUP: Composite({f: Categorical(2, (k, n, 1), dtype=torch.bool, device=self.device) for f in flags},
                                  shape=(k, n))}, shape=(k,))
            self._next_seed = None
            self._now: dict[str, np.ndarray] = {}
            """What a reset returns now: every warehouse's live observation, masks and flags."""

        def _set_seed(self, seed):
            self._next_seed = None if seed is None else int(seed)

        def _reset(self, tensordict=None, **kwargs):
            partial = None if tensordict is None else tensordict.get("_reset", None)
            if partial is None or not self._now:
                obs, infos = self.vector.reset(seed=self._next_seed)
                self._next_seed = None
                self._observed(obs, infos, np.ones((self.vector.num_envs, self.vector.num_robots), dtype=bool))
            elif not self._ended[partial.reshape(-1).cpu().numpy()].all():
                raise RuntimeError("batch_env resets a warehouse only when its episode has ended (it then has "
                                   "its next episode ready); call reset() without '_reset' to restart them all")
            self._ended[:] = False
            now = self._now
            zeros = np.zeros((self.vector.num_envs, 1), dtype=bool)
            return self._tensordict(now["observation"], now["mask"], now.get("action_mask"), zeros, zeros, zeros,
                                    ~now["mask"], now["delivered"] & ~now["mask"], ~now["mask"] & ~now["delivered"])

        def _step(self, tensordict):
            actions = tensordict.get((GROUP, "action")).cpu().numpy().astype(np.int64)
            acted = self._now["mask"]
            obs, rewards, terminations, truncations, infos = self.vector.step(actions)
            over = infos["episode_end"].copy()
            left = ~acted | terminations | truncations
            left[over] = True
            delivered = np.where(over[:, None], infos["final_delivered"], infos["delivered"])
            trailing = [1] * len(self.vector.observation_shape)
            final = np.where(over.reshape(-1, 1, *trailing), infos["final_observation"], obs)
            final = final * acted.reshape(*acted.shape, *trailing)
            success = (over & infos["final_success"])[:, None]
            masks = infos["action_mask"].astype(bool) if self._masked else None
            out = self._tensordict(final, ~left, masks, over[:, None], success,
                                   over[:, None] & ~success, left, delivered & left, left & ~delivered)
            out.set((GROUP, "reward"), torch.tensor(np.where(acted, rewards, 0.0)[..., None], dtype=torch.float32,
                                                    device=self.device))
            live = np.where(over[:, None], True, ~left)
            self._observed(obs, infos, live)
            self._ended = over
            return out

        def _observed(self, obs, infos, live) -> None:
            """Keep what the next reset returns; the action spec follows the new masks."""
            view = live.reshape(*live.shape, *[1] * len(self.vector.observation_shape))
            self._now = {"observation": obs * view, "mask": live, "delivered": infos["delivered"].copy()}
            self._ended = np.zeros(self.vector.num_envs, dtype=bool)
            if self._masked:
                self._now["action_mask"] = infos["action_mask"].astype(bool)
                self.action_spec[GROUP, "action"].update_mask(torch.tensor(self._now["action_mask"], device=self.device))

        def _tensordict(self, obs, mask, action_mask, done, terminated, truncated, robot_done, robot_terminated,
                        robot_truncated):
            def tensor(value):  # a copy: the arrays behind it change at the next step or reset
                return torch.tensor(value, device=self.device)

            robots = {"observation": tensor(obs), "mask": tensor(mask), "done": tensor(robot_done[..., None]),
                      "terminated": tensor(robot_terminated[..., None]),
                      "truncated": tensor(robot_truncated[..., None])}
            if action_mask is not None:
                robots["action_mask"] = tensor(action_mask)
            k, n = mask.shape
            return TensorDict({GROUP: TensorDict(robots, batch_size=(k, n)), "done": tensor(done),
                               "terminated": tensor(terminated), "truncated": tensor(truncated)},
                              batch_size=(k,), device=self.device)

    return WarehouseBatchEnv


def _version(text: str) -> tuple[int, ...]:
    """``"0.11.1"`` -> ``(0, 11)``: the release's major and minor numbers."""
    return tuple(int(part) for part in text.split(".")[:2])
