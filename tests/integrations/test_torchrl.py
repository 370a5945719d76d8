"""TorchRL's PettingZooWrapper through ``warehouse_env.integrations.torchrl.make_env``, and ``batch_env`` on the batch simulator.

Run in the torchrl venv: ``.ci/integration torchrl``.
"""

import dataclasses
import warnings

import pytest

pytest.importorskip("torchrl")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from torchrl.envs import SerialEnv  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import warehouse_env  # noqa: E402
from warehouse_env import WarehouseConfig  # noqa: E402
from warehouse_env.integrations.torchrl import GROUP, batch_env, make_env  # noqa: E402
from warehouse_env.parallel import WarehouseParallelEnv  # noqa: E402

with warnings.catch_warnings():  # TorchRL's notice, as it imports its collectors, that its old weight updaters go
    warnings.filterwarnings("ignore", "Creating .* which inherits from WeightUpdaterBase", DeprecationWarning)
    from torchrl.collectors import Collector
    from torchrl.collectors.utils import split_trajectories

# robot_0 delivers one step to the right, robot_1 three steps away: random
# moves finish them at different cycles, and some episodes reach max_cycles.
SMALL = WarehouseConfig.from_ascii(
    """
    A a . .
    . . . .
    B . . b
    """,
    max_cycles=12,
)


def test_the_recipe_in_the_docs(run_recipes):
    namespace, batched = run_recipes("torchrl")
    assert batched["batch_rollout"]["next", "robots", "reward"].shape == (64, 100, 4, 1)
    assert batched["batch_rollout"]["next", "done"].any()
    rollout = namespace["rollout"]
    assert rollout["next", "robots", "reward"].shape == (600, 4, 1)
    ends = rollout["next", "done"].squeeze(-1).nonzero().flatten().tolist()
    assert ends, "no episode ended in 600 cycles (max_cycles=500)"
    assert ends[0] == 499 or rollout["next", "terminated"][ends[0]].item()


@pytest.mark.parametrize(
    "fields",
    [{}, {"flatten": True}, {"observation": "channels"}, {"observation": "local", "fixed_agents": True},
     {"mask_in_observation": True, "action_mask": False}],
    ids=["paper", "flatten", "channels", "local-fixed", "mask-in-observation"],
)
def test_check_env_specs(fields):
    env = make_env(seed=0, **fields)
    check_env_specs(env)
    assert env.group_map == {GROUP: ["robot_0", "robot_1", "robot_2", "robot_3"]}
    assert env.observation_spec[GROUP, "action_mask"].shape == (4, 4)


def replay(td, config, masked_sampling=True):
    """Step the env itself with the rollout's actions, checking every step; return its episode lengths.

    Also counts the steps in which a robot delivers and the episode goes on. ``masked_sampling``: the
    actions were drawn from the action spec, which carries the action mask.
    """
    env = warehouse_env.parallel_env(config, action_mask=True)
    _, infos = env.reset()
    lengths, staggered = [], 0
    actions = td[GROUP, "action"].numpy()
    for t in range(td.shape[0]):
        alive = [i for i, a in enumerate(env.possible_agents) if a in env.agents]
        assert td[GROUP, "mask"][t].nonzero().flatten().tolist() == alive
        delivered = {a for a in env.agents if infos[a]["delivered"]}
        for i in alive:
            mask = infos[env.possible_agents[i]]["action_mask"]
            assert td[GROUP, "action_mask"][t, i].tolist() == mask.astype(bool).tolist()
            assert mask[actions[t, i]] or not masked_sampling, "TorchRL sampled a move that the action mask forbids"
        _, rewards, terminations, truncations, infos = env.step(
            {a: int(actions[t, env.possible_agents.index(a)]) for a in env.agents}
        )
        nxt = td["next", GROUP]
        for i, a in enumerate(env.possible_agents):
            if a in rewards:
                assert nxt["reward"][t, i].item() == pytest.approx(rewards[a])
                assert nxt["terminated"][t, i].item() == terminations[a]
                assert nxt["truncated"][t, i].item() == truncations[a]
                assert nxt["done"][t, i].item() == (terminations[a] or truncations[a])
            else:
                assert nxt["reward"][t, i].item() == 0.0 and nxt["done"][t, i].item()
        over = not env.agents
        assert td["next", "done"][t].item() == over, f"TorchRL done={not over} at step {t}, the env {over}"
        staggered += not over and any(infos[a]["delivered"] for a in rewards if a not in delivered)
        if over:
            lengths.append(env.cycle)
            assert td["next", "terminated"][t].item() == env.episode_summary()["success"]
            _, infos = env.reset()
    return lengths, staggered


FIXED = dataclasses.replace(SMALL, fixed_agents=True)
"""What ``make_env(SMALL)`` runs: its default ``fixed_agents=True``."""


def test_rollout_ends_episodes_when_every_robot_is_done():
    env = make_env(SMALL, seed=0)
    torch.manual_seed(0)
    td = env.rollout(300, break_when_any_done=False)
    assert td[GROUP, "mask"].all(), "fixed_agents: every robot stays until the episode ends"
    lengths, staggered = replay(td, FIXED)
    assert len(lengths) >= 10
    assert staggered >= 3, "no episode where one robot delivered before the other"
    assert any(n == SMALL.max_cycles for n in lengths) and any(n < SMALL.max_cycles for n in lengths)
    # No step is lost or added: the episodes tile the rollout up to its last, unfinished one.
    assert sum(lengths) <= td.shape[0] < sum(lengths) + SMALL.max_cycles
    # Each robot's own done is set in the episode's last step only.
    assert td["next", GROUP, "done"].squeeze(-1).any(-1).tolist() == td["next", "done"].squeeze(-1).tolist()


def test_robots_leave_when_they_end_with_fixed_agents_false():
    env = make_env(SMALL, seed=0, fixed_agents=False)
    torch.manual_seed(0)
    td = env.rollout(300, break_when_any_done=False)
    lengths, staggered = replay(td, SMALL)
    assert len(lengths) >= 10 and staggered >= 3
    assert not td[GROUP, "mask"].all(), "robots that delivered leave (mask False) before the episode ends"
    assert sum(lengths) <= td.shape[0] < sum(lengths) + SMALL.max_cycles


def collect(env, frames: int):
    """TorchRL's collector with its random policy over ``env``: the frames, one TensorDict along time."""
    collector = Collector(env, None, frames_per_batch=frames // 4, total_frames=frames)
    data = torch.cat(list(collector), dim=-1)
    collector.shutdown()
    return data


def trajectory_lengths(data) -> list[int]:
    """The lengths of ``split_trajectories``' pieces that end an episode, in order of trajectory id."""
    pieces = split_trajectories(data)
    valid = pieces["collector", "mask"]
    lengths = valid.sum(-1)
    ends = pieces["next", "done"].squeeze(-1) & valid
    assert (ends.sum(-1) <= 1).all() and ends[torch.arange(len(pieces)), lengths - 1].sum() == ends.sum(), \
        "a piece holds at most one episode end, at its last step"
    return lengths[ends.any(-1)].tolist()


@pytest.fixture
def episodes(monkeypatch):
    """The cycles of each episode that a parallel env ends while the test runs, in order."""
    ends = []
    step = WarehouseParallelEnv.step

    def spy(env, actions):
        out = step(env, actions)
        ends.extend([] if env.agents else [env.cycle])
        return out

    monkeypatch.setattr(WarehouseParallelEnv, "step", spy)
    return ends


def test_the_collector_gives_one_trajectory_per_episode(episodes):
    torch.manual_seed(0)
    data = collect(make_env(SMALL, seed=0), 400)
    assert len(episodes) >= 30 and data["next", "done"].sum() == len(episodes)
    running = not data["next", "done"][-1].item()  # the last episode, unfinished
    assert data["collector", "traj_ids"].unique().numel() == len(episodes) + running
    assert trajectory_lengths(data) == episodes, "each episode is one trajectory, whole"


def test_with_robots_leaving_the_collector_starts_a_trajectory_after_each_robot_done(episodes):
    torch.manual_seed(0)
    data = collect(make_env(SMALL, seed=0, fixed_agents=False), 400)
    assert len(episodes) >= 30 and data["next", "done"].sum() == len(episodes)
    # TorchRL ends a trajectory at any done key, and a robot that has left reads done until the episode ends
    robot_done = data["next", GROUP, "done"].squeeze(-1).any(-1)
    assert data["collector", "traj_ids"].unique().numel() == 1 + robot_done[:-1].sum() > 2 * len(episodes)


def test_the_collector_gives_one_trajectory_per_episode_of_each_warehouse_of_batch_env():
    env = batch_env(SMALL, num_envs=3, seed=0)
    ended = []  # per step of the simulator, which warehouses it ended an episode in
    step = env.vector.step

    def spy(actions):
        out = step(actions)
        ended.append(out[4]["episode_end"].copy())
        return out

    env.vector.step = spy
    torch.manual_seed(0)
    data = collect(env, 3 * 160)
    ends = [np.flatnonzero(np.array(ended)[:, k]) + 1 for k in range(3)]
    lengths = [n for steps in ends for n in np.diff([0, *steps]).tolist()]  # the episodes' cycles
    assert len(lengths) >= 30 and data["next", "done"].sum() == len(lengths)
    running = (~data["next", "done"][:, -1].squeeze(-1)).sum().item()
    assert data["collector", "traj_ids"].unique().numel() == len(lengths) + running
    assert sorted(trajectory_lengths(data)) == sorted(lengths)


def test_serial_env_of_copies():
    env = SerialEnv(2, lambda: make_env(SMALL, flatten=True))
    env.set_seed(0)
    torch.manual_seed(0)
    td = env.rollout(60, break_when_any_done=False)
    assert td[GROUP, "observation"].shape == (2, 60, 2, 12)
    assert td[GROUP, "observation"].dtype == torch.float32
    for copy in td:
        # A batched env samples from its own spec, which does not follow the copies' masks.
        lengths, _ = replay(copy, dataclasses.replace(FIXED, flatten=True), masked_sampling=False)
        assert len(lengths) >= 2


@pytest.mark.parametrize(
    "fields",
    [{}, {"flatten": True}, {"observation": "channels", "action_mask": False},
     {"observation": "local", "random_maps": 0.1, "finished": "remove"}],
    ids=["paper", "flatten", "channels-unmasked", "local-random-maps-remove"],
)
def test_batch_env_specs(fields):
    env = batch_env(num_envs=3, seed=0, **fields)
    check_env_specs(env)
    assert env.batch_size == (3,) and env.action_spec[GROUP, "action"].shape == (3, 4)
    assert ((GROUP, "action_mask") in env.observation_spec.keys(True)) == fields.get("action_mask", True)


@pytest.mark.parametrize("fixed", [True, False], ids=["default", "fixed_agents=False"])
def test_batch_env_rollouts_replay_on_the_env_warehouse_by_warehouse(fixed):
    env = batch_env(SMALL, num_envs=4, seed=0, fixed_agents=fixed)
    torch.manual_seed(0)
    td = env.rollout(150, break_when_any_done=False)
    assert td.shape == (4, 150)
    assert td[GROUP, "mask"].all() == fixed
    for k in range(4):
        lengths, staggered = replay(td[k], dataclasses.replace(SMALL, fixed_agents=fixed))
        assert len(lengths) >= 5 and staggered >= 1
        assert sum(lengths) <= td.shape[1] < sum(lengths) + SMALL.max_cycles


def test_batch_env_follows_the_seeds_of_the_parallel_env_and_refuses_a_live_reset():
    config = WarehouseConfig.random(6, 7, 3, 0.2, seed=0, random_maps=0.2, flatten=True)
    env = batch_env(config, num_envs=3, seed=5)
    first = env.reset()
    for k in range(3):
        observations, _ = warehouse_env.parallel_env(config).reset(seed=5 + k)
        assert first[GROUP, "observation"][k].tolist() == [observations[a].tolist() for a in observations]
    env.set_seed(5)
    assert torch.equal(env.reset()[GROUP, "observation"], first[GROUP, "observation"])
    live = first.clone()
    live["_reset"] = torch.tensor([[True], [False], [False]])
    with pytest.raises(RuntimeError, match="only when its episode has ended"):
        env.reset(live)


LIFELONG = {"tasks": "lifelong", "wait_action": True, "observation": "channels", "max_cycles": 10}
"""SMALL with lifelong tasks and the wait action: robots never terminate, all truncate at cycle 10."""


def test_batch_env_under_lifelong_tasks_with_the_wait_action_truncates_every_robot_together():
    env = batch_env(SMALL, num_envs=2, seed=0, **LIFELONG)
    check_env_specs(env)
    assert env.action_spec[GROUP, "action"].space.n == 5
    torch.manual_seed(0)
    td = env.rollout(25, break_when_any_done=False)
    assert td[GROUP, "action_mask"].shape == (2, 25, 2, 5) and td[GROUP, "action_mask"][..., 4].all()
    robots, root = td["next", GROUP], td["next"]
    assert not robots["terminated"].any() and not root["terminated"].any()
    ends = root["truncated"].squeeze(-1)
    assert ends.nonzero()[:, 1].tolist() == [9, 19, 9, 19]  # both warehouses, every 10 cycles
    assert torch.equal(robots["truncated"].squeeze(-1).all(-1), ends) and torch.equal(root["done"], root["truncated"])
    assert td[GROUP, "mask"].all()


def test_make_env_under_lifelong_tasks_with_the_wait_action():
    env = make_env(SMALL, seed=0, **LIFELONG)
    check_env_specs(env)
    assert env.action_spec[GROUP, "action"].space.n == 5
    td = env.rollout(10, break_when_any_done=False)
    assert td[GROUP, "action_mask"].shape == (10, 2, 5)
    robots = td["next", GROUP]
    assert not robots["terminated"].any() and robots["truncated"][-1].all() and not robots["truncated"][:-1].any()
