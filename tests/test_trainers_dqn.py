"""The stacked DQN against a per-agent reference: torch.nn layers, autograd and torch.optim, one agent at a time."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

import warehouse_env
from warehouse_rl.algorithms.dqn import ADAM_BETAS, ADAM_EPS, DQNConfig, DQNLearner
from warehouse_rl.algorithms.replay import ReplayMemory
from warehouse_rl.common import read_log

torch = pytest.importorskip("torch")

THREE_ROBOTS = """
A . . . B
. # . # .
. . C . .
"""
"""Three robots whose paths differ in length, so they finish at different times."""


def three_robot_env():
    config = warehouse_env.WarehouseConfig.from_ascii(THREE_ROBOTS, goals=[(2, 4), (2, 0), (0, 2)], max_cycles=25)
    return warehouse_env.env(config)


class PerAgentNetworks:
    """The Q-network interface (``warehouse_rl.algorithms.q_networks``) the plain way: each agent's own ``nn.Sequential``,
    target copy and ``torch.optim``, one agent at a time. Starts from the stacked networks' initial weights."""

    def __init__(self, stacked, config, n_in, n_actions):
        self.gamma = config.gamma
        self.policy, self.target, self.optimizers = [], [], []
        for i in range(len(n_actions)):
            w1, b1, w2, b2, w3, b3 = (p[i] for p in stacked.param_layers)
            net = torch.nn.Sequential(torch.nn.Linear(n_in, config.hidden), torch.nn.ReLU(),
                                      torch.nn.Linear(config.hidden, config.hidden), torch.nn.ReLU(),
                                      torch.nn.Linear(config.hidden, n_actions[i]))
            with torch.no_grad():
                for linear, (w, b) in zip(net[0::2], ((w1, b1), (w2, b2), (w3, b3))):
                    linear.weight.copy_(w.T)
                    linear.bias.copy_(b[0])
            target = torch.nn.Sequential(*(type(m)() if isinstance(m, torch.nn.ReLU) else
                                           torch.nn.Linear(m.in_features, m.out_features) for m in net))
            target.load_state_dict(net.state_dict())
            self.policy.append(net)
            self.target.append(target)
            if config.optimizer == "adam":
                self.optimizers.append(torch.optim.Adam(net.parameters(), lr=config.alpha, betas=ADAM_BETAS,
                                                        eps=ADAM_EPS, foreach=False))
            else:
                self.optimizers.append(torch.optim.SGD(net.parameters(), lr=config.alpha))

    def training(self):
        return contextlib.nullcontext()

    def q_values(self, i, x):
        with torch.no_grad():
            return self.policy[i](torch.from_numpy(x)).numpy()

    def targets(self, batch):
        y = torch.empty_like(batch.reward)
        with torch.no_grad():
            for i, target in enumerate(self.target):
                y[i] = batch.reward[i] + self.gamma * batch.not_done[i] * target(batch.next_obs[i]).max(1).values
        return y

    def gradient_step(self, obs, action, y, mask):
        for i in range(len(self.policy)) if mask is None else np.flatnonzero(mask):
            q = self.policy[i](obs[i]).gather(1, action[i]).squeeze(1)
            loss = torch.nn.functional.mse_loss(q, y[i])
            self.optimizers[i].zero_grad()
            loss.backward()
            self.optimizers[i].step()

    def sync(self, mask):
        for i in np.flatnonzero(mask):
            self.target[i].load_state_dict(self.policy[i].state_dict())

    def weights(self, i):
        return [self.policy[i][k].weight.detach().T for k in (0, 2, 4)]


class PlainReplay(ReplayMemory):
    """Minibatches drawn the plain way: per agent, B rows uniform in its memory (the newest last if combined)."""

    def sample(self, agents, rngs, out, *, newest=False):
        for i in agents:
            rows = rngs[i].integers(0, self.size[i], out.size)
            if newest:
                rows[-1] = (self.added[i] - 1) % self.capacity
            out.obs[i], out.next_obs[i] = torch.from_numpy(self.obs[i, rows]), torch.from_numpy(self.next_obs[i, rows])
            out.action[i, :, 0] = torch.from_numpy(self.action[i, rows])
            out.reward[i], out.not_done[i] = torch.from_numpy(self.reward[i, rows]), torch.from_numpy(self.not_done[i, rows])
        return out


def per_agent_dqn(env, config, seed):
    """The report's Algorithm 2 with plain parts: DQNLearner's loop on :class:`PerAgentNetworks` and :class:`PlainReplay`."""
    learner = DQNLearner(env, config, seed=seed)
    learner.nets = PerAgentNetworks(learner.nets, config, learner.n_in, learner.n_actions)
    learner.memory = PlainReplay(len(learner.agents), config.memory, learner.n_in)
    return learner


CONFIGS = {
    "adam": DQNConfig(epsilon_decay=0.98, target_sync=7, learning_starts=5, alpha=0.01),
    "combined replay": DQNConfig(epsilon_decay=0.98, target_sync=7, learning_starts=5, alpha=0.01,
                                 combined_replay=True, memory=40),
    "per-sample": DQNConfig(epsilon_decay=0.98, target_sync=7, learning_starts=5, per_sample=True, batch_size=4),
    "sgd, 2 steps": DQNConfig(epsilon_decay=0.98, target_sync=7, learning_starts=5, optimizer="sgd",
                              gradient_steps=2, alpha=0.01),
}


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_stacked_networks_match_a_per_agent_reference(name, tmp_path):
    """Same actions, same logs, same weights (to float32 rounding) over a few hundred moves of three robots.

    The tolerance allows for float32 sums taken in another order (the BLAS kernel differs between CPUs):
    over a hundred updates the weights drift apart by up to a few 1e-4."""
    config = CONFIGS[name]
    stacked = DQNLearner(three_robot_env(), config, seed=5).learn(12, log=tmp_path / "stacked.csv", progress=False)
    reference = per_agent_dqn(three_robot_env(), config, seed=5).learn(12, log=tmp_path / "reference.csv",
                                                                        progress=False)
    rows = read_log(tmp_path / "stacked.csv")
    assert sum(r["moves"] for r in rows) > 300
    assert len({r["moves"] for r in rows[-3:]}) > 1 or any(r["truncated"] for r in rows)
    assert (tmp_path / "stacked.csv").read_bytes() == (tmp_path / "reference.csv").read_bytes()
    assert stacked.nets.updates.min() > 50
    for i in range(3):
        w1, _, w2, _, w3, _ = (p[i] for p in stacked.nets.param_layers)
        for ours, theirs in zip((w1, w2, w3), reference.nets.weights(i)):
            torch.testing.assert_close(ours, theirs, rtol=1e-3, atol=1e-3)
        target_w3 = stacked.nets.layers(stacked.nets.target)[4][i]
        torch.testing.assert_close(target_w3, reference.nets.target[i][4].weight.detach().T, rtol=1e-3, atol=1e-3)


def test_agents_learn_independently():
    """Training one agent's network leaves the others' weights, optimiser state and counters untouched."""
    learner = DQNLearner(three_robot_env(), CONFIGS["adam"], seed=0).learn(3, progress=False)
    nets = learner.nets
    before = nets.state_dict()
    updates = nets.updates.copy()
    x = torch.randn(3, 4, learner.n_in)
    nets.gradient_step(x, torch.zeros(3, 4, 1, dtype=torch.int64), torch.ones(3, 4), torch.tensor([False, True, False]))
    after = nets.state_dict()
    for name in ("params", "exp_avg", "exp_avg_sq"):
        assert torch.equal(after[name][[0, 2]], before[name][[0, 2]])
        assert not torch.equal(after[name][1], before[name][1])
    assert (nets.updates - updates).tolist() == [0, 1, 0]


def _weights(learner, i):
    """Agent ``i``'s policy weights ``[W1, W2, W3]`` (in, out), and its target network's ``W3``, from either backend."""
    nets = learner.nets
    if learner.config.backend == "torch":
        return ([nets.policy[i][k].weight.detach().T for k in (0, 2, 4)] + [nets.target[i][4].weight.detach().T])
    return [nets.param_layers[k][i] for k in (0, 2, 4)] + [nets.layers(nets.target)[4][i]]


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_the_torch_backend_takes_the_same_steps_as_the_stacked_one(name, tmp_path):
    """``backend="torch"`` (nn.Linear, autograd, torch.optim) against the default: same log, same weights."""
    import dataclasses

    config = CONFIGS[name]
    stacked = DQNLearner(three_robot_env(), config, seed=5).learn(12, log=tmp_path / "stacked.csv", progress=False)
    plain = DQNLearner(three_robot_env(), dataclasses.replace(config, backend="torch"), seed=5)
    fresh = DQNLearner(three_robot_env(), config, seed=5)
    assert all(torch.equal(a, b) for i in range(3) for a, b in zip(_weights(plain, i), _weights(fresh, i)))
    plain.learn(12, log=tmp_path / "plain.csv", progress=False)
    assert sum(r["moves"] for r in read_log(tmp_path / "plain.csv")) > 300
    assert (tmp_path / "stacked.csv").read_bytes() == (tmp_path / "plain.csv").read_bytes()
    for i in range(3):
        for ours, theirs in zip(_weights(stacked, i), _weights(plain, i)):
            torch.testing.assert_close(ours, theirs, rtol=1e-3, atol=1e-3)
    assert not torch.equal(_weights(plain, 0)[0], _weights(fresh, 0)[0]), "it has learnt"


def test_the_torch_backend_resumes_from_its_checkpoint_exactly(tmp_path):
    config = DQNConfig(epsilon_decay=0.98, target_sync=7, learning_starts=5, backend="torch")
    DQNLearner(three_robot_env(), config, seed=2).learn(8, log=tmp_path / "whole.csv", progress=False)
    DQNLearner(three_robot_env(), config, seed=2).learn(4, log=tmp_path / "split.csv", progress=False).save(
        tmp_path / "checkpoint.pt")
    DQNLearner.load(tmp_path / "checkpoint.pt", three_robot_env()).learn(4, log=tmp_path / "split.csv",
                                                                         progress=False)
    assert (tmp_path / "whole.csv").read_bytes() == (tmp_path / "split.csv").read_bytes()
    with pytest.raises(ValueError, match="unknown backend 'numpy': choose one of 'stacked', 'torch'"):
        DQNConfig(backend="numpy")


def test_adams_denominator_is_the_plain_square_roots_bit_for_bit():
    """The stacked Adam raises ``v`` to the smallest normal float before its square root (torch's is
    slow on zeros); ``sqrt(v) / sqrt(1 - beta2^t) + eps`` must not change in any bit, whatever ``t``."""
    from warehouse_rl.algorithms.stacked_q import StackedQNetworks

    tiny = np.finfo(np.float32).tiny
    special = [0.0, tiny / 2**23, tiny / 3, tiny * 0.999, tiny, tiny * 1.001, 1e-34, 1e-31, 1e-20, 1e-12, 1e-6, 1.0, 3e5]
    rng = np.random.default_rng(0)
    v = np.concatenate([special, 10.0 ** rng.uniform(-45, 2, 20000)]).astype(np.float32)
    v = torch.from_numpy(v)
    assert (v == 0).any() and ((v > 0) & (v < tiny)).any()
    eps = torch.tensor(ADAM_EPS)
    for t in (1, 2, 10, 1000, 10**6):
        bias2_sqrt = torch.tensor((1 - ADAM_BETAS[1] ** t) ** 0.5)
        plain = torch.sqrt(v).div_(bias2_sqrt).add_(eps)
        ours = StackedQNetworks._adam_denominator(v, torch.empty_like(v)).div_(bias2_sqrt).add_(eps)
        assert torch.equal(ours.view(torch.int32), plain.view(torch.int32)), f"t = {t}"
