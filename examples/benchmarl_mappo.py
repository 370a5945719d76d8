"""MAPPO in BenchMARL on the warehouse task, a few iterations (CI runs it: ``.ci/integration benchmarl``).

The report's case 5 (4 robots, 10 x 10) with episodes of at most 100 cycles;
one policy shared by the robots, a centralised critic. Prints the mean return
of the robots' episodes collected in each iteration.
"""

import tempfile

import torch

# The networks are tiny: more threads only add synchronisation. Set before torchrl is imported,
# since a collector that closes its envs restores the thread count torchrl saw at its import.
torch.set_num_threads(1)

from benchmarl.algorithms import MappoConfig  # noqa: E402
from benchmarl.experiment import Callback, Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models import MlpConfig  # noqa: E402

from warehouse_env.integrations.benchmarl import WarehouseTask  # noqa: E402


class PrintReturn(Callback):
    def on_batch_collected(self, batch):
        experiment = self.experiment
        print(f"iteration {experiment.n_iters_performed + 1}: mean return {experiment.mean_return:.2f}")


config = ExperimentConfig.get_from_yaml()
config.max_n_iters = 4
config.on_policy_collected_frames_per_batch = 1_000  # env steps (cycles) per iteration
config.on_policy_n_envs_per_worker = 2
config.on_policy_n_minibatch_iters = 4
config.loggers, config.evaluation, config.create_json = [], False, False

with tempfile.TemporaryDirectory() as folder:  # BenchMARL's experiment folder, removed at the end
    config.save_folder = folder
    experiment = Experiment(
        task=WarehouseTask.WAREHOUSE.get_task({"max_cycles": 100}),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
        callbacks=[PrintReturn()],
    )
    experiment.run()
