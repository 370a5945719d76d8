"""RLlib (new API stack): ``warehouse_env.integrations.rllib`` and ``examples/rllib_ppo.py``.

Run in the rllib venv: ``.ci/integration rllib``. Ray runs on this machine
only: every socket of every Ray process must be on 127.0.0.1, which is
asserted before anything trains, and no Ray process may outlive the module.
"""

from __future__ import annotations

import importlib.util
import ipaddress
import json
import math
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import warehouse_env
from warehouse_env import WarehouseConfig
from warehouse_env.integrations import rllib

# Before anything imports ray (this module's imports do not): Ray's single-machine mode, loopback only.
os.environ.update(rllib.LOOPBACK_ENVIRONMENT)
pytest.importorskip("ray.rllib")
psutil = pytest.importorskip("psutil")

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "rllib_ppo.py"
RIGHT, LEFT = 0, 1
# One row: robot_0 delivers with a move right, robot_1 with a move left, every other move is blocked;
# random moves end them at different cycles, in time or not, so some episodes mix a delivery and a
# truncation in their last cycle.
ROW = {"rows": 1, "cols": 6, "obstacles": (), "spawns": ((0, 0), (0, 5)), "goals": ((0, 1), (0, 4)),
       "max_cycles": 3}


def ray_processes() -> list:
    """This process and its descendants: with a local Ray, every Ray process (gcs_server, raylet, workers)."""
    me = psutil.Process()
    return [me, *me.children(recursive=True)]


def bound_sockets(processes) -> list[tuple[str, str, int]]:
    """``(process name, ip, port)`` of every listening TCP socket and bound UDP socket of ``processes``."""
    found = []
    for process in processes:
        try:
            name, connections = process.name(), process.net_connections(kind="inet")
        except psutil.NoSuchProcess:
            continue
        for c in connections:
            if c.status == psutil.CONN_LISTEN or (c.type == socket.SOCK_DGRAM and c.laddr):
                found.append((name, c.laddr.ip, c.laddr.port))
    return found


def assert_loopback_only() -> None:
    found = bound_sockets(ray_processes())
    assert len(found) >= 3, f"expected the sockets of gcs_server, raylet and this driver, found {found}"

    def ipv4(ip: str):
        address = ipaddress.ip_address(ip.split("%")[0])
        return getattr(address, "ipv4_mapped", None) or address

    outside = [s for s in found if ipv4(s[1]) != ipaddress.IPv4Address("127.0.0.1")]
    assert not outside, f"Ray processes listen outside 127.0.0.1: {outside}"


@pytest.fixture(scope="module")
def ray_local():
    """A local Ray on 127.0.0.1 for the module; afterwards no Ray process may remain."""
    ray = rllib.init_ray(num_cpus=2)
    import torch

    torch.set_num_threads(1)
    try:
        assert_loopback_only()
        yield ray
    finally:
        started = ray_processes()[1:]
        assert {"raylet", "gcs_server"} <= {p.name() for p in started}, "the Ray processes were not found"
        ray.shutdown()
        _, alive = psutil.wait_procs(started, timeout=30)
        left = [(p.pid, p.name()) for p in alive]
        assert not left, f"Ray processes left after ray.shutdown(): {left}"


def load_example():
    spec = importlib.util.spec_from_file_location("rllib_ppo", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def ppo(env_config: dict, **training):
    from ray.rllib.algorithms.ppo import PPOConfig

    return (
        PPOConfig()
        .environment(rllib.WarehouseMultiAgentEnv, env_config=env_config)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, episode, **kwargs: "shared")
        .env_runners(num_env_runners=0)
        .training(**{"train_batch_size_per_learner": 200, "minibatch_size": 100, "num_epochs": 1, **training})
        .debugging(seed=0)
    )


# The adapter alone


def test_spaces_per_robot_and_observations_default_to_flat_float32():
    env = rllib.WarehouseMultiAgentEnv()
    assert env.possible_agents == warehouse_env.paper_case(5).agents
    assert set(env.observation_spaces) == set(env.action_spaces) == set(env.possible_agents)
    space = env.get_observation_space("robot_3")
    assert space.shape == (100,) and space.dtype == np.float32
    assert env.get_action_space("robot_3").n == 4
    observations, infos = env.reset(seed=0)
    assert set(observations) == set(infos) == set(env.agents) == set(env.possible_agents)
    assert all(env.observation_spaces[a].contains(x) for a, x in observations.items())


@pytest.mark.parametrize(("mode", "shape"), [("channels", (10, 10, 4)), ("local", (5, 5, 3))])
def test_unflattened_planes_come_channels_last(mode, shape):
    env = rllib.WarehouseMultiAgentEnv({"observation": mode, "flatten": False})
    reference = warehouse_env.parallel_env(observation=mode)
    observations, _ = env.reset(seed=0)
    expected, _ = reference.reset(seed=0)
    assert env.observation_spaces["robot_0"].shape == shape
    for agent, x in observations.items():
        np.testing.assert_array_equal(x, np.moveaxis(expected[agent], 0, -1))
        assert env.observation_spaces[agent].contains(x)


def test_episode_ends_when_one_robot_delivers_and_the_other_is_truncated_in_the_last_cycle():
    env = rllib.WarehouseMultiAgentEnv({**ROW, "max_cycles": 2})
    env.reset(seed=0)
    _, _, terminateds, truncateds, _ = env.step({"robot_0": LEFT, "robot_1": RIGHT})  # both blocked
    assert not terminateds["__all__"] and not truncateds["__all__"]
    _, rewards, terminateds, truncateds, _ = env.step({"robot_0": RIGHT, "robot_1": RIGHT})
    assert rewards == {"robot_0": 10.0, "robot_1": -2.0}
    assert terminateds == {"robot_0": True, "robot_1": False, "__all__": False}
    assert truncateds == {"robot_0": False, "robot_1": True, "__all__": True}
    assert env.par_env.agents == []


def test_episode_terminates_when_every_robot_delivered():
    env = rllib.WarehouseMultiAgentEnv(ROW)
    env.reset(seed=0)
    _, _, terminateds, truncateds, _ = env.step({"robot_0": RIGHT, "robot_1": RIGHT})
    assert terminateds == {"robot_0": True, "robot_1": False, "__all__": False}
    assert env.agents == ["robot_0", "robot_1"] and env.par_env.agents == ["robot_1"]
    _, _, terminateds, truncateds, _ = env.step({"robot_1": LEFT})
    assert terminateds == {"robot_1": True, "__all__": True}
    assert truncateds == {"robot_1": False, "__all__": False}


def test_render_returns_the_rgb_frame():
    env = rllib.WarehouseMultiAgentEnv({"render_mode": "rgb_array"})
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    np.testing.assert_array_equal(frame, env.par_env.render())


def test_mask_in_observation_has_the_layout_of_rllibs_masking_module():
    env = rllib.WarehouseMultiAgentEnv({"mask_in_observation": True})
    observations, _ = env.reset(seed=0)
    space = env.observation_spaces["robot_0"]
    assert set(space.spaces) == {"observations", "action_mask"}
    reference = warehouse_env.parallel_env(mask_in_observation=True, flatten=True)
    expected, _ = reference.reset(seed=0)
    for agent, x in observations.items():
        assert space.contains(x)
        np.testing.assert_array_equal(x["action_mask"], expected[agent]["action_mask"])


def test_init_ray_refuses_a_ray_imported_without_single_machine_mode():
    environment = {k: v for k, v in os.environ.items() if k not in rllib.LOOPBACK_ENVIRONMENT}
    code = (
        "import sys\nimport ray\n"
        "ray.init = lambda *args, **kwargs: sys.exit('ray.init was called')  # never start this Ray\n"
        "from warehouse_env.integrations import rllib\nrllib.init_ray()\n"
    )
    run = subprocess.run([sys.executable, "-c", code], env=environment, capture_output=True, text=True, timeout=300)
    assert run.returncode != 0 and "ray.init was called" not in run.stderr
    assert "RuntimeError: ray was imported before RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 was set" in run.stderr


# Through RLlib's env runner and algorithms (one local Ray for the module)


def test_rllib_episodes_end_exactly_when_every_robot_is_done(ray_local):
    algo = ppo({"config": WarehouseConfig(**ROW)}).build_algo()
    try:
        env = algo.env_runner.env.envs[0].unwrapped
        steps = []  # per env step: (cycle, robots left, terminations, truncations)
        step = env.par_env.step

        def counted(actions):
            result = step(actions)
            steps.append((env.par_env.cycle, len(env.par_env.agents), result[2], result[3]))
            return result

        env.par_env.step = counted
        episodes = algo.env_runner.sample(num_episodes=40, explore=True)
    finally:
        algo.stop()
    ends = [k for k, s in enumerate(steps) if s[1] == 0]
    assert len(episodes) == len(ends) == 40, "an episode ended early or late"
    assert len(steps) == ends[-1] + 1, "the env was stepped after the last episode ended"
    assert [e.env_t for e in episodes] == [steps[k][0] for k in ends]
    assert all(steps[k][0] <= ROW["max_cycles"] for k in ends)
    kinds = set()
    for k in ends:
        _, _, terminations, truncations = steps[k]
        kinds.add((any(terminations.values()), any(truncations.values())))
    assert (True, True) in kinds, "no episode mixed a delivery and a truncation in its last cycle"
    assert {(True, False), (False, True)} <= kinds


def test_action_mask_reaches_rllibs_masking_module(ray_local):
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.examples.rl_modules.classes.action_masking_rlm import ActionMaskingTorchRLModule

    def blocked_choices(config) -> tuple[int, int]:
        """Sample, train once; count the actions the env's mask (in the infos) forbade, and all actions."""
        algo = config.build_algo()
        try:
            episodes = algo.env_runner.sample(num_timesteps=200, explore=True)
            assert math.isfinite(algo.train()["learners"]["shared"]["total_loss"])
        finally:
            algo.stop()
        blocked = total = 0
        for episode in episodes:
            for agent_episode in episode.agent_episodes.values():
                infos = agent_episode.get_infos()
                for t, action in enumerate(agent_episode.get_actions()):
                    blocked += int(infos[t]["action_mask"][action] == 0)
                    total += 1
        return blocked, total

    spec = MultiRLModuleSpec(rl_module_specs={"shared": RLModuleSpec(module_class=ActionMaskingTorchRLModule)})
    masked = ppo({"mask_in_observation": True, "action_mask": True, "max_cycles": 20}).rl_module(rl_module_spec=spec)
    blocked, total = blocked_choices(masked)
    assert total >= 200 and blocked == 0
    blocked, total = blocked_choices(ppo({"action_mask": True, "max_cycles": 20}))  # control: no masking
    assert total >= 200 and blocked > 0


def test_example_trains_with_two_env_runners_on_loopback(ray_local):
    example = load_example()
    algo = example.build_config(num_env_runners=2).build_algo()
    try:
        assert algo.env_runner_group.num_remote_env_runners() == 2
        assert_loopback_only()  # the env runners' processes are up now
        (mean,) = example.train(algo, 1)
    finally:
        algo.stop()
    assert math.isfinite(mean)


def test_example_trains_one_policy_per_robot(ray_local):
    example = load_example()
    algo = example.build_config(per_robot=True).training(train_batch_size_per_learner=400, minibatch_size=100).build_algo()
    try:
        result = algo.train()
    finally:
        algo.stop()
    assert set(result["learners"]) - {"__all_modules__"} == {"robot_0", "robot_1"}
    assert set(result["env_runners"]["agent_episode_returns_mean"]) == {"robot_0", "robot_1"}


def test_the_blocks_in_the_docs_train(ray_local, run_recipes):
    first, masked, vector = run_recipes("rllib")
    assert math.isfinite(first["result"]["env_runners"]["episode_return_mean"])
    assert math.isfinite(masked["masked_result"]["learners"]["shared"]["total_loss"])
    assert vector["vector_result"]["env_runners"]["num_env_steps_sampled"] >= 1600
    assert math.isfinite(vector["vector_result"]["learners"]["shared"]["total_loss"])


# Seeded runs


def trained(config, iterations: int = 2) -> tuple[list[float], dict]:
    """Each iteration's mean return and the shared module's final weights, of a fresh build of ``config``."""
    algo = config.build_algo()
    try:
        returns = [algo.train()["env_runners"]["episode_return_mean"] for _ in range(iterations)]
        weights = {k: v.numpy().copy() for k, v in algo.get_module("shared").state_dict().items()}
        if algo.env_runner_group.num_remote_env_runners():
            hash_seeds = algo.env_runner_group.foreach_env_runner(lambda r: os.environ.get("PYTHONHASHSEED"),
                                                                  local_env_runner=False)
            assert set(hash_seeds) == {"0"}, f"the env runners' PYTHONHASHSEED: {hash_seeds}"
    finally:
        algo.stop()
    return returns, weights


@pytest.mark.parametrize("runners", [0, 1, 2])
def test_a_seeded_run_is_reproduced_returns_and_weights(ray_local, runners):
    # Four robots (the env's default case): RLlib orders each step's robots by a set of their names, so
    # without init_ray's PYTHONHASHSEED for the runners the policy's draws reach the robots in a random order.
    config = ppo({"max_cycles": 50}).env_runners(num_env_runners=runners).training(train_batch_size_per_learner=400)
    first, again = trained(config), trained(config)
    assert first[0] == again[0] and all(math.isfinite(r) for r in first[0])
    assert first[1].keys() == again[1].keys()
    for name, w in first[1].items():
        np.testing.assert_array_equal(w, again[1][name], err_msg=name)


def test_init_ray_refuses_a_bad_hash_seed():
    with pytest.raises(ValueError, match="hash_seed must be None or an int in 0..4294967295"):
        rllib.init_ray(hash_seed=-1)


# The vector env: warehouse_env.vector_env behind RLlib's VectorMultiAgentEnv


def vectorised(config, num_envs: int):
    from warehouse_env.integrations import rllib_vector

    return config.env_runners(env_runner_cls=rllib_vector.WarehouseVectorEnvRunner, num_envs_per_env_runner=num_envs)


def as_bytes(x) -> bytes:
    """An observation's bytes (a dict observation's, key after key)."""
    return b"".join(as_bytes(x[k]) for k in sorted(x)) if isinstance(x, dict) else np.asarray(x).tobytes()


def sampled(config, steps: int, explore: bool) -> list[tuple]:
    """Per robot of every episode sampled by the local runner: observations, actions, rewards and flags."""
    algo = config.build_algo()
    try:
        episodes = algo.env_runner.sample(num_timesteps=steps, explore=explore)
        assert math.isfinite(algo.train()["learners"]["shared"]["total_loss"])
    finally:
        algo.stop()
    rows = []
    for episode in episodes:
        for agent, a in sorted(episode.agent_episodes.items()):
            rows.append((agent, [as_bytes(x) for x in a.get_observations()], np.asarray(a.get_actions()).tolist(),
                         np.asarray(a.get_rewards()).tolist(), a.is_terminated, a.is_truncated))
    return rows


@pytest.mark.parametrize(("env_config", "num_envs", "explore"), [
    ({"config": WarehouseConfig(**ROW)}, 1, True),  # episodes of different lengths: the same draws, the same steps
    ({"config": warehouse_env.paper_case(3), "observation": "channels", "max_cycles": 20}, 4, False),
    ({"mask_in_observation": True, "action_mask": True, "max_cycles": 10}, 3, False),
], ids=["one-row-1-env", "case3-4-envs", "masked-3-envs"])
def test_the_vector_env_samples_what_the_per_env_path_samples(ray_local, env_config, num_envs, explore):
    config = ppo(env_config).env_runners(num_envs_per_env_runner=num_envs)
    if "mask_in_observation" in env_config:
        from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
        from ray.rllib.core.rl_module.rl_module import RLModuleSpec
        from ray.rllib.examples.rl_modules.classes.action_masking_rlm import ActionMaskingTorchRLModule

        spec = RLModuleSpec(module_class=ActionMaskingTorchRLModule)
        config = config.rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={"shared": spec}))
    per_env = sampled(config, 300, explore)
    vector = sampled(vectorised(config, num_envs), 300, explore)
    assert len(per_env) >= 2 * num_envs and vector == per_env


def test_ppo_trains_through_the_vector_env_with_two_remote_runners(ray_local):
    config = vectorised(ppo({"max_cycles": 30}).env_runners(num_env_runners=2), 8).training(
        train_batch_size_per_learner=960, minibatch_size=240)
    algo = config.build_algo()
    try:
        kinds = algo.env_runner_group.foreach_env_runner(lambda r: (type(r.env).__name__, r.env.num_envs),
                                                         local_env_runner=False)
        result = algo.train()
    finally:
        algo.stop()
    assert kinds == [("WarehouseVectorMultiAgentEnv", 8)] * 2
    runners = result["env_runners"]
    assert runners["num_env_steps_sampled"] >= 960 and math.isfinite(runners["episode_return_mean"])
    assert runners["num_agent_steps_sampled"] == {f"robot_{i}": runners["num_env_steps_sampled"] for i in range(4)}
    assert math.isfinite(result["learners"]["shared"]["total_loss"])


def test_the_vector_env_refuses_bad_input(ray_local):
    from warehouse_env.integrations import rllib_vector

    with pytest.raises(ValueError, match="does not render"):
        rllib_vector.WarehouseVectorMultiAgentEnv({"render_mode": "rgb_array"}, num_envs=2)
    env = rllib_vector.WarehouseVectorMultiAgentEnv({"max_cycles": 5}, num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"one action dict per warehouse \(2\), got 1"):
        env.step([{}])
    with pytest.raises(ValueError, match="WarehouseVectorEnvRunner builds warehouse_env.vector_env"):
        vectorised(ppo({}).environment("CartPole-v1"), 2).build_algo()


def test_ppo_on_a_two_node_cluster_samples_on_the_second_node():
    """tests/integrations/rllib_two_nodes.py in a process of its own (this module's Ray is single-node)."""
    script = Path(__file__).with_name("rllib_two_nodes.py")
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-4000:]
    seen = json.loads(run.stdout.strip().splitlines()[-1])
    assert seen["env_runner_nodes"] == [seen["second_node"]] * 2 and seen["head_node"] != seen["second_node"]
    assert set(seen["steps_by_node"]) == {seen["second_node"]} and seen["env_steps_trained"] >= 400
