"""PPO in TorchRL with one MLP policy shared by all robots (TorchRL's multi-agent PPO recipe).

A few iterations on the report's case 5 (4 robots, 10 x 10), printing the
mean return of the robots' finished episodes. CI runs it (``.ci/integration torchrl``).
"""

import torch
from tensordict.nn import TensorDictModule, set_composite_lp_aggregate
from torchrl.collectors import Collector
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.modules import MaskedCategorical, MultiAgentMLP, ProbabilisticActor
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from warehouse_env.integrations.torchrl import GROUP, make_env

ITERATIONS = 5
FRAMES_PER_ITERATION = 1_500  # env steps (cycles) per iteration, all robots together
EPOCHS, MINIBATCH = 4, 250

set_composite_lp_aggregate(False).set()
torch.set_num_threads(1)  # the networks are tiny: more threads only add synchronisation
torch.manual_seed(0)
env = make_env(flatten=True, max_cycles=100, seed=0)
env = TransformedEnv(env, RewardSum(in_keys=[(GROUP, "reward")], out_keys=[(GROUP, "episode_reward")]))
n_robots = len(env.group_map[GROUP])
n_inputs = env.observation_spec[GROUP, "observation"].shape[-1]


def mlp(n_outputs: int, centralised: bool) -> MultiAgentMLP:
    """One set of weights for every robot (share_params); a centralised critic sees all robots."""
    return MultiAgentMLP(
        n_agent_inputs=n_inputs, n_agent_outputs=n_outputs, n_agents=n_robots,
        centralised=centralised, share_params=True, depth=2, num_cells=64, activation_class=torch.nn.Tanh,
    )


policy = ProbabilisticActor(
    TensorDictModule(mlp(4, centralised=False), in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "logits")]),
    in_keys={"logits": (GROUP, "logits"), "mask": (GROUP, "action_mask")},  # the env's action mask
    out_keys=[(GROUP, "action")],
    distribution_class=MaskedCategorical,
    return_log_prob=True,
)
critic = TensorDictModule(
    mlp(1, centralised=True), in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "state_value")]
)
loss = ClipPPOLoss(policy, critic, clip_epsilon=0.2, entropy_coeff=0.01, normalize_advantage=False)
loss.set_keys(
    reward=(GROUP, "reward"), action=(GROUP, "action"), value=(GROUP, "state_value"),
    done=(GROUP, "done"), terminated=(GROUP, "terminated"),
)
loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
optimizer = torch.optim.Adam(loss.parameters(), lr=3e-4)

collector = Collector(
    env, policy, frames_per_batch=FRAMES_PER_ITERATION, total_frames=ITERATIONS * FRAMES_PER_ITERATION,
    auto_register_policy_transforms=False,  # the policy keeps no state between steps
)
for iteration, data in enumerate(collector):
    with torch.no_grad():
        loss.value_estimator(data, params=loss.critic_network_params,
                             target_params=loss.target_critic_network_params)
    for _ in range(EPOCHS):
        for batch in data[torch.randperm(len(data))].split(MINIBATCH):
            terms = loss(batch)
            (terms["loss_objective"] + terms["loss_critic"] + terms["loss_entropy"]).backward()
            torch.nn.utils.clip_grad_norm_(loss.parameters(), 1.0)
            optimizer.step()
            optimizer.zero_grad()
    collector.update_policy_weights_()
    # Each robot's episode return, at the episode's last step (make_env's fixed_agents: every robot ends there).
    returns = data["next", GROUP, "episode_reward"][data["next", GROUP, "done"]]
    print(f"iteration {iteration + 1}: {returns.numel()} robot episodes, mean return {returns.mean():.2f}")
collector.shutdown()
