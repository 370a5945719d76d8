"""PPO on a two-node Ray cluster on this machine (127.0.0.1): the env runners on the second node.

    python tests/integrations/rllib_two_nodes.py      # in the rllib venv; run by tests/integrations/test_rllib.py

``ray.cluster_utils.Cluster`` starts a head node (1 CPU, the driver's learner)
and a second node (2 CPUs and a custom resource ``node2``), both on
127.0.0.1, each with its own raylet and object store. The two env runners
ask for ``node2`` (``custom_resources_per_env_runner``), so Ray must place
them there; every robot's infos carry the id of the node whose env made
them (``ray.get_runtime_context().get_node_id()``), and the script checks
that every sampled step came from the second node, over Ray's object
transfer between the nodes, and that PPO trains on them. It prints one
JSON line with what it saw.
"""

from __future__ import annotations

import json
import os
import sys
import time

from warehouse_env.integrations import rllib

os.environ.update(rllib.LOOPBACK_ENVIRONMENT)  # before ray is imported: every socket on 127.0.0.1


def make_env(config):
    """The adapter, each step's infos marked with the node of the process that stepped it."""
    import ray

    env = rllib.WarehouseMultiAgentEnv(config)
    node = ray.get_runtime_context().get_node_id()
    reset, step = env.reset, env.step

    def marked(infos):
        for info in infos.values():
            info["node_id"] = node
        return infos

    def marked_reset(**kwargs):
        observations, infos = reset(**kwargs)
        return observations, marked(infos)

    def marked_step(actions):
        *rest, infos = step(actions)
        return (*rest, marked(infos))

    env.reset, env.step = marked_reset, marked_step
    return env


def main() -> dict:
    import ray
    from ray.cluster_utils import Cluster
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    import warehouse_env

    start = time.perf_counter()
    loopback = {"node_ip_address": "127.0.0.1", "include_dashboard": False}
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, **loopback}, enable_token_auth=False)
    try:
        second = cluster.add_node(num_cpus=2, resources={"node2": 2}, **loopback)
        ray.init(address=cluster.address, runtime_env={"env_vars": {"PYTHONHASHSEED": "0"}})
        nodes = {n["NodeID"]: n["NodeManagerAddress"] for n in ray.nodes() if n["Alive"]}
        register_env("warehouse_marked", make_env)
        config = (
            PPOConfig()
            .environment("warehouse_marked", env_config={"config": warehouse_env.paper_case(3), "max_cycles": 50})
            .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, episode, **kwargs: "shared")
            .env_runners(num_env_runners=2, num_cpus_per_env_runner=1, custom_resources_per_env_runner={"node2": 1})
            .training(train_batch_size_per_learner=400, minibatch_size=100, num_epochs=1)
            .debugging(seed=0)
        )
        algo = config.build_algo()
        try:
            group = algo.env_runner_group
            runner_nodes = group.foreach_env_runner(lambda r: ray.get_runtime_context().get_node_id(),
                                                    local_env_runner=False)
            sampled = group.foreach_env_runner(
                lambda r: [info["node_id"] for e in r.sample(num_timesteps=100)
                           for a in e.agent_episodes.values() for info in a.get_infos()],
                local_env_runner=False)
            result = algo.train()
        finally:
            algo.stop()
        seen = {
            "nodes": sorted(nodes.values()),
            "head_node": cluster.head_node.node_id,
            "second_node": second.node_id,
            "env_runner_nodes": runner_nodes,
            "steps_by_node": {n: sum(ids.count(n) for ids in sampled) for n in {i for ids in sampled for i in ids}},
            "env_steps_trained": int(result["env_runners"]["num_env_steps_sampled"]),
            "episode_return_mean": result["env_runners"]["episode_return_mean"],
        }
    finally:
        ray.shutdown()
        cluster.shutdown()
    seen["seconds"] = round(time.perf_counter() - start, 1)
    print(json.dumps(seen))
    assert len(nodes) == 2 and set(seen["nodes"]) == {"127.0.0.1"}, f"expected two nodes on 127.0.0.1: {nodes}"
    assert runner_nodes == [second.node_id] * 2, "the env runners are not on the second node"
    assert set(seen["steps_by_node"]) == {second.node_id}, "some samples came from another node"
    return seen


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
