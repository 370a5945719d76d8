"""The BenchMARL task ``warehouse_env.integrations.benchmarl.WarehouseTask``.

Run in the benchmarl venv: ``.ci/integration benchmarl``.
"""

import importlib.util

import pytest

if importlib.util.find_spec("benchmarl") is None:
    pytest.skip("could not import 'benchmarl'", allow_module_level=True)

import torch  # noqa: E402

# One thread for BenchMARL's small networks (several times faster on a busy machine), set before
# torchrl is imported: closing a batched env restores the thread count torchrl saw at its import.
torch.set_num_threads(1)

import torchrl  # noqa: E402
from benchmarl.algorithms import IqlConfig, MappoConfig  # noqa: E402
from benchmarl.experiment import Callback, Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models import MlpConfig  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import warehouse_env  # noqa: E402
from warehouse_env import WarehouseConfig  # noqa: E402
from warehouse_env.integrations.benchmarl import WarehouseTask  # noqa: E402
from warehouse_env.integrations.torchrl import make_env  # noqa: E402

# robot_0 delivers one step to the right, robot_1 three steps away: random
# moves finish them at different cycles, and some episodes reach max_cycles.
SMALL = {"rows": 3, "cols": 4, "obstacles": (), "spawns": ((0, 0), (2, 0)), "goals": ((0, 1), (2, 3)),
         "max_cycles": 12}


def replay(td, config):
    """Step the env itself with a trajectory's actions, checking every step; return its episode lengths.

    Also counts the episodes in which one robot delivered before the episode ended.
    """
    env = warehouse_env.parallel_env(config)
    env.reset()
    lengths, staggered, delivered_at = [], 0, {}
    actions = td["robots", "action"]
    for t in range(td.shape[0]):
        assert env.agents == env.possible_agents  # fixed_agents: every robot until the end
        _, rewards, terminations, truncations, infos = env.step(
            {a: int(actions[t, i]) for i, a in enumerate(env.agents)}
        )
        for i, a in enumerate(env.possible_agents):
            assert td["next", "robots", "reward"][t, i].item() == pytest.approx(rewards[a])
            assert td["next", "robots", "terminated"][t, i].item() == terminations[a]
            assert td["next", "robots", "truncated"][t, i].item() == truncations[a]
        for a, info in infos.items():
            if info["delivered"]:
                delivered_at.setdefault(a, env.cycle)
        over = not env.agents
        assert td["next", "done"][t].item() == over, f"BenchMARL done={not over} at step {t}, the env {over}"
        if over:
            lengths.append(env.cycle)
            staggered += len(set(delivered_at.values())) > 1
            delivered_at.clear()
            env.reset()
    return lengths, staggered


def test_the_quick_start_in_the_docs(run_recipes, tmp_path):
    (namespace,) = run_recipes("benchmarl")
    assert namespace["experiment"].n_iters_performed == 1
    (evaluated,) = tmp_path.glob("mappo_warehouse_mlp_*/*/scalars/eval_reward_episode_len_mean.csv")
    assert 0 < float(evaluated.read_text().split(",")[1]) <= 500


def test_task_defaults_and_checks():
    task = WarehouseTask.WAREHOUSE.get_task()
    assert task == WarehouseTask.WAREHOUSE.get_from_yaml()
    assert task.warehouse_config == WarehouseConfig(flatten=True, fixed_agents=True, action_mask=True)
    assert WarehouseTask.WAREHOUSE.get_task({"max_cycles": 7}).warehouse_config.max_cycles == 7
    with pytest.raises(TypeError, match="unknown warehouse option"):
        WarehouseTask.WAREHOUSE.get_task({"max_steps": 7})
    with pytest.raises(ValueError, match="leave flatten out"):
        WarehouseTask.WAREHOUSE.get_task({"flatten": False})


@pytest.mark.skipif(tuple(map(int, torchrl.__version__.split(".")[:2])) >= (0, 13), reason="fixed in torchrl 0.13")
def test_make_env_refuses_robots_leaving_with_a_mask_on_old_torchrl():
    with pytest.raises(ValueError, match=r"leave fixed_agents=True \(make_env's default"):
        make_env(WarehouseConfig(**SMALL), fixed_agents=False)
    make_env(WarehouseConfig(**SMALL), fixed_agents=False, action_mask=False).rollout(30, break_when_any_done=False)
    assert make_env(WarehouseConfig(**SMALL)).rollout(30, break_when_any_done=False)["robots", "mask"].all()


def test_env_specs_as_benchmarl_reads_them():
    task = WarehouseTask.WAREHOUSE.get_task(SMALL)
    env = task.get_env_fun(num_envs=1, continuous_actions=False, seed=0, device="cpu")()
    check_env_specs(env)
    assert task.group_map(env) == {"robots": ["robot_0", "robot_1"]}
    observation = task.observation_spec(env)["robots", "observation"]
    assert observation.shape == (2, 12) and observation.dtype == torch.float32
    assert task.action_mask_spec(env)["robots", "action_mask"].shape == (2, 4)
    assert task.max_steps(env) == 12
    assert task.state_spec(env) is None


def test_evaluation_rollouts_end_with_the_episode():
    """BenchMARL's evaluation: ``rollout(max_steps, break_when_any_done=True)`` per episode."""
    task = WarehouseTask.WAREHOUSE.get_task(SMALL)
    env = task.get_env_fun(num_envs=1, continuous_actions=False, seed=0, device="cpu")()
    config = task.warehouse_config
    torch.manual_seed(0)
    lengths, staggered = [], 0
    for _ in range(20):
        td = env.rollout(task.max_steps(env), break_when_any_done=True)
        episode, early = replay(td, config)
        assert episode == [td.shape[0]], "the rollout stopped before the episode ended, or after"
        lengths += episode
        staggered += early
    assert staggered >= 3, "no episode where one robot delivered before the other"
    assert config.max_cycles in lengths and min(lengths) < config.max_cycles


class KeepBatches(Callback):
    def __init__(self):
        super().__init__()
        self.batches = []

    def on_batch_collected(self, batch):
        self.batches.append(batch)


@pytest.mark.parametrize("algorithm", [MappoConfig, IqlConfig], ids=["mappo", "iql"])
def test_experiment_trains_on_whole_episodes_within_the_mask(algorithm, tmp_path):
    config = ExperimentConfig.get_from_yaml()
    config.max_n_iters = 1
    config.on_policy_collected_frames_per_batch = config.off_policy_collected_frames_per_batch = 200
    config.on_policy_n_envs_per_worker = config.off_policy_n_envs_per_worker = 2
    config.on_policy_n_minibatch_iters, config.on_policy_minibatch_size = 1, 100
    config.off_policy_n_optimizer_steps, config.off_policy_train_batch_size = 2, 64
    config.loggers, config.evaluation, config.create_json = [], False, False
    config.save_folder = str(tmp_path)
    keep = KeepBatches()
    task = WarehouseTask.WAREHOUSE.get_task(SMALL)
    experiment = Experiment(task=task, algorithm_config=algorithm.get_from_yaml(),
                            model_config=MlpConfig.get_from_yaml(), seed=0, config=config, callbacks=[keep])
    assert ("robots", "action_mask") in experiment.action_mask_spec.keys(True, True)
    experiment.run()
    (batch,) = keep.batches
    mask, action = batch["robots", "action_mask"], batch["robots", "action"]
    assert mask.gather(-1, action.unsqueeze(-1)).all(), "an action outside the env's action mask"
    for copy in batch:
        lengths, _ = replay(copy, task.warehouse_config)
        assert len(lengths) >= 3
