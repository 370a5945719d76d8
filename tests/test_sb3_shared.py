"""The shared-policy baseline: the SB3 VecEnv adapter's episode boundaries and the learner's verbs.

Budgets are tiny (a few hundred steps): these tests prove the plumbing, not
the learning; learning quality is measured in docs/shared_policy.md.
"""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecCheckNan, VecEnv, VecMonitor  # noqa: E402

import warehouse_env  # noqa: E402
from warehouse_env.batch.features import feature_size, idle_features  # noqa: E402
from warehouse_env.config import WarehouseConfig  # noqa: E402
from warehouse_rl.commands.cli import main as cli_main  # noqa: E402
from warehouse_rl.common import COLUMNS, play_episode, read_log  # noqa: E402
from warehouse_rl.shared import (  # noqa: E402
    SharedDQNConfig,
    SharedDQNLearner,
    SharedPPOConfig,
    SharedPPOLearner,
    evaluate_policy,
)
from warehouse_rl.shared.features import DeliveryPotential, free_moves, policy_features  # noqa: E402
from warehouse_rl.shared.vec_env import SharedPolicyVecEnv  # noqa: E402

RIGHT, LEFT, UP, DOWN = 0, 1, 2, 3

TWO_LANES = """
A . a
B . b
"""
"""robot_0 delivers after 2 moves right; robot_1 too, unless it bumps first."""

TINY_PPO = SharedPPOConfig(n_envs=2, n_steps=32, batch_size=64, n_epochs=2, features_dim=16, hidden=16,
                           train_max_cycles=20)


def lanes(**fields) -> WarehouseConfig:
    return WarehouseConfig.from_ascii(TWO_LANES, observation="channels", **fields)


def adapter(config: WarehouseConfig, n_envs: int = 1, seed: int | None = 0) -> SharedPolicyVecEnv:
    return SharedPolicyVecEnv(config, n_envs, seed=seed)


def channels(config: WarehouseConfig) -> list[np.ndarray]:
    """Each robot's first ``"channels"`` observation (seed 0)."""
    observations, _ = warehouse_env.parallel_env(config).reset(seed=0)
    return list(observations.values())


def scripted_aec(config: WarehouseConfig, scripts: dict[str, list[int]]):
    """Play the AEC env by hand: each robot's rewards in order, and the episode's per-robot stats."""
    env = warehouse_env.env(config)
    rewards: dict[str, list[float]] = {a: [] for a in env.possible_agents}
    turns = dict.fromkeys(env.possible_agents, 0)
    env.reset(seed=0)
    for agent in env.agent_iter():
        _, reward, termination, truncation, _ = env.last()
        if turns[agent] > 0:
            rewards[agent].append(reward)
        if termination or truncation:
            env.step(None)
            continue
        env.step(scripts[agent][turns[agent]])
        turns[agent] += 1
    plan = {a: list(s) for a, s in scripts.items()}
    stats = play_episode(env, lambda agent, obs, info: plan[agent].pop(0), seed=0)
    return rewards, stats


def test_adapter_matches_a_hand_run_aec_episode_where_robots_finish_apart():
    config = lanes()
    scripts = {"robot_0": [RIGHT, RIGHT], "robot_1": [LEFT, RIGHT, RIGHT]}
    aec_rewards, aec_stats = scripted_aec(config, scripts)
    venv = adapter(config)
    first = venv.reset()
    steps = [venv.step(np.array(a)) for a in ([RIGHT, LEFT], [RIGHT, RIGHT], [UP, RIGHT])]

    rewards = np.array([s[1] for s in steps])
    dones = np.array([s[2] for s in steps])
    infos = [s[3] for s in steps]
    assert rewards[:2, 0].tolist() == pytest.approx(aec_rewards["robot_0"])
    assert rewards[:, 1].tolist() == pytest.approx(aec_rewards["robot_1"])
    assert rewards[2, 0] == 0.0 and infos[2][0]["idle"]
    # robot_0 is done at the step it delivers, robot_1 a step later; then the copy resets.
    assert dones.tolist() == [[False, False], [True, False], [True, True]]
    assert infos[1][0]["TimeLimit.truncated"] is False
    assert infos[1][0]["episode"] == {"r": pytest.approx(9.9), "l": 2, "deliveries": 1}
    assert infos[2][1]["episode"] == {"r": pytest.approx(-2.0 - 0.1 + 10.0), "l": 3, "deliveries": 1}
    idle = idle_features(2, 3, "none")
    assert "episode" not in infos[2][0]  # the idle slot's dummy episode is not a robot episode
    np.testing.assert_array_equal(infos[2][0]["terminal_observation"], idle)
    # robot_1's terminal observation shows it on its delivery point (the window's centre, no offset left);
    # the returned obs are the reset ones.
    terminal = infos[2][1]["terminal_observation"]
    centre = (1 * 5 + 2) * 3  # window cell (rows - 1, cols - 1) of a (3, 5) window, 3 planes
    assert terminal[centre + 2] == 1.0 and not terminal[-4:].any()
    np.testing.assert_array_equal(steps[2][0], first)
    np.testing.assert_array_equal(steps[1][0][0], idle)  # robot_0 idles after delivering

    (records,) = venv.finished
    for record, row in zip(records, aec_stats.rows(0)):
        assert record.row(0) == row


def test_truncation_at_max_cycles_is_reported_as_truncation():
    config = lanes(max_cycles=1)
    venv = adapter(config)
    first = venv.reset()
    _, _, dones, infos = venv.step(np.array([LEFT, LEFT]))
    assert dones.all()
    assert [info["TimeLimit.truncated"] for info in infos] == [True, True]
    (records,) = venv.finished
    assert [(r.truncated, r.delivered, r.collisions) for r in records] == [(True, False, 1), (True, False, 1)]
    np.testing.assert_array_equal(infos[0]["terminal_observation"], first[0])  # still on its spawn


def test_adapter_is_a_vecenv_that_sb3_wrappers_accept_and_seeding_fixes_every_copy():
    config = WarehouseConfig.random(6, 7, 3, 0.1, seed=0, random_maps=0.1, observation="channels", max_cycles=8)

    def rollout(seed):
        venv = VecCheckNan(VecMonitor(adapter(config, n_envs=3, seed=None)), raise_exception=True)
        venv.seed(seed)
        rng = np.random.default_rng(0)
        obs = [venv.reset()]
        for _ in range(20):
            o, r, d, infos = venv.step(rng.integers(0, 4, venv.num_envs))
            assert o.shape == (9, feature_size(6, 7, "none")) and o.dtype == np.float32 and r.dtype == np.float32
            assert d.dtype == bool and len(infos) == 9
            obs.append(o)
        return venv, np.array(obs)

    venv, a = rollout(5)
    _, b = rollout(5)
    _, c = rollout(6)
    assert isinstance(venv.unwrapped, VecEnv) and venv.num_envs == 9
    assert all(venv.observation_space.contains(o) for o in a[-1])
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # copies get their own seeds: their maps differ
    fresh = adapter(config, n_envs=3, seed=5)
    fresh.reset()
    assert not np.array_equal(fresh.vector.boards.grid[0], fresh.vector.boards.grid[1])
    assert not np.array_equal(a[0, 0], a[0, 3])
    assert venv.unwrapped.seed(5) == [5, 5, 5, 6, 6, 6, 7, 7, 7]


DETOUR = """
A # a
. . .
"""
"""robot_0's delivery point is two cells to its right, but the shelf makes the way four moves long."""


def test_delivery_potential_counts_the_moves_around_shelves():
    env = warehouse_env.parallel_env(WarehouseConfig.from_ascii(DETOUR, observation="channels"))
    observations, _ = env.reset(seed=0)
    phi = DeliveryPotential(0.5)
    assert phi(observations["robot_0"]) == pytest.approx(-0.5 * 4)
    observations, *_ = env.step({"robot_0": DOWN})
    assert phi(observations["robot_0"]) == pytest.approx(-0.5 * 3)


def test_delivery_potential_refuses_what_it_cannot_measure():
    observation = np.zeros((4, 2, 3), dtype=np.float32)
    observation[0, :, 1] = 1.0  # a wall of shelves between the robot and its delivery point
    observation[1, 0, 0] = observation[3, 0, 2] = 1.0
    with pytest.raises(ValueError, match="cannot reach its delivery point"):
        DeliveryPotential(0.5)(observation)
    with pytest.raises(ValueError, match="scale >= 0"):
        DeliveryPotential(-1.0)


def test_shaping_adds_gamma_phi_next_minus_phi_and_keeps_the_env_rewards_in_the_records():
    config = WarehouseConfig.from_ascii(DETOUR, observation="channels")
    gamma, scale = 0.9, 0.5
    venv = SharedPolicyVecEnv(config, 1, seed=0, potential=DeliveryPotential(scale), gamma=gamma)
    plain = adapter(config)
    venv.reset(), plain.reset()
    moves = [RIGHT, DOWN, RIGHT, RIGHT, UP]   # blocked by the shelf (distance stays 4), then 3, 2, 1, delivered
    distances = [4, 4, 3, 2, 1, 0]
    for t, move in enumerate(moves):
        _, shaped, done, _ = venv.step(np.array([move]))
        _, reward, _, _ = plain.step(np.array([move]))
        after = 0.0 if t == len(moves) - 1 else -scale * distances[t + 1]
        assert shaped[0] == pytest.approx(reward[0] + gamma * after + scale * distances[t])
    assert done[0]
    (records,) = venv.finished
    (plain_records,) = plain.finished
    assert records[0].row(0) == plain_records[0].row(0)
    assert records[0].ret == pytest.approx(-2.0 - 0.3 + 10.0)


def test_distance_features_flag_the_moves_that_get_closer_around_a_shelf():
    (obs, *_) = channels(WarehouseConfig.from_ascii(DETOUR, observation="channels"))
    window = 3 * 5  # (2 rows - 1) x (2 cols - 1) around the robot
    with_distances, without = policy_features(obs, "shelves"), policy_features(obs, "none")
    assert with_distances.shape == (4 * window + 8,) and without.shape == (3 * window + 4,)
    assert with_distances[-4:].tolist() == [0.0, 0.0, 0.0, 1.0]  # right is the shelf: only down starts the detour
    distance_plane = with_distances[: 4 * window].reshape(3, 5, 4)[..., 3]
    assert distance_plane[1, 2] == 0.0  # the robot's own cell
    assert distance_plane[1, 3] == 1.0  # the shelf
    assert distance_plane[2, 2] == pytest.approx(-1 / 5)  # one move closer, over rows + cols
    np.testing.assert_array_equal(with_distances[: 4 * window].reshape(window, 4)[:, :3].flatten(), without[: 3 * window])


CORNER = """
A B #
# a b
"""
"""robot_0 in the top-left corner: the grid's edge up and left, robot_1 right, a shelf below."""


def test_free_moves_leave_out_edges_shelves_and_other_robots():
    env = warehouse_env.parallel_env(WarehouseConfig.from_ascii(CORNER, observation="channels"))
    observations, _ = env.reset(seed=0)
    assert free_moves(np.zeros_like(observations["robot_0"])).all()  # an idle slot: no robot, any action
    assert free_moves(observations["robot_0"]).tolist() == [True, True, True, True]  # boxed in: all four
    assert free_moves(observations["robot_1"]).tolist() == [False, False, False, True]
    observations, *_ = env.step({"robot_0": RIGHT, "robot_1": DOWN})  # robot_0 bumps, robot_1 steps away
    assert free_moves(observations["robot_0"]).tolist() == [True, False, False, False]


def test_distances_around_robots_lead_around_a_robot_in_the_way():
    (obs, _) = channels(WarehouseConfig.from_ascii("A B a\n. . b", observation="channels"))

    def flags(distances):
        return policy_features(obs, distances)[-4:].tolist()

    assert flags("shelves") == [1.0, 0.0, 0.0, 0.0]  # straight through robot_1
    assert flags("shelves+robots") == [0.0, 0.0, 0.0, 1.0]  # around it, below
    with pytest.raises(ValueError, match="distances must be one of"):
        policy_features(obs, "robots")


def test_adapter_gives_masks_per_slot_to_maskable_ppo():
    config = WarehouseConfig.from_ascii(CORNER, observation="channels")
    venv = SharedPolicyVecEnv(config, 2, seed=0, masks=True)
    venv.reset()
    masks = venv.action_masks()
    assert masks.shape == (4, 4) and masks.dtype == bool
    assert masks[1].tolist() == free_moves(channels(config)[1]).tolist() == [False, False, False, True]
    assert venv.has_attr("action_masks")
    np.testing.assert_array_equal(np.stack(VecMonitor(venv).env_method("action_masks")), masks)
    assert [m.tolist() for m in venv.env_method("action_masks", indices=[1, 3])] == [masks[1].tolist()] * 2
    venv.step(np.array([RIGHT, DOWN, RIGHT, DOWN]))
    venv.step(np.array([UP, RIGHT, UP, RIGHT]))  # robot_1 of both copies delivers: its slots idle
    assert venv.action_masks()[[1, 3]].all() and not venv.action_masks()[0].all()
    plain = adapter(config)
    assert not plain.has_attr("action_masks")
    with pytest.raises(AttributeError, match="without masks"):
        plain.action_masks()


def test_masked_ppo_trains_and_never_picks_a_blocked_move(tmp_path):
    pytest.importorskip("sb3_contrib")
    config = dataclasses.replace(TINY_PPO, mask_blocked=True, distances="shelves+robots")
    env = warehouse_env.env(warehouse_env.paper_case(5))
    learner = SharedPPOLearner(env, config, seed=0).learn(timesteps=256, progress=False)
    assert type(learner.model).__name__ == "MaskablePPO"
    channels = warehouse_env.env(warehouse_env.paper_case(5, observation="channels"))
    channels.reset(seed=0)
    obs = [channels.observe(a) for a in channels.possible_agents]
    for o in obs:
        for deterministic in (True, False):
            assert free_moves(o)[learner.act("robot_0", o, deterministic=deterministic)]
    assert all(r["collisions"] == 0 for r in learner.evaluate(2, seed=0))
    learner.save(tmp_path / "masked.zip")
    loaded = SharedPPOLearner.load(tmp_path / "masked.zip", env)
    assert loaded.config == learner.config
    assert [loaded.act("robot_0", o) for o in obs] == [learner.act("robot_0", o) for o in obs]


def test_adapter_rejects_bad_input():
    config = lanes()
    with pytest.raises(ValueError, match="n_envs"):
        adapter(config, n_envs=0)
    venv = adapter(config)
    venv.reset()
    with pytest.raises(ValueError, match="one action per slot"):
        venv.step_async(np.array([0, 0, 0]))


def test_ppo_trains_end_to_end_and_logs_episodes(tmp_path):
    learner = SharedPPOLearner(warehouse_env.env(warehouse_env.paper_case(2)), TINY_PPO, seed=0)
    log = tmp_path / "episodes.csv"
    learner.learn(timesteps=256, log=log, progress=False)
    assert learner.timesteps_done == 256
    with log.open() as f:
        assert tuple(csv.DictReader(f).fieldnames) == COLUMNS
    rows = read_log(log)
    assert len(rows) == 2 * learner.episodes_done > 0
    assert all(r["truncated"] or r["delivered"] for r in rows)
    learner.learn(3, log=log, progress=False)  # an episode budget stops at exactly 3 more episodes
    assert len(read_log(log)) == len(rows) + 2 * 3
    evaluation = learner.evaluate(2, seed=0)
    assert len(evaluation) == 4 and set(evaluation[0]) == set(COLUMNS)


def test_same_seed_same_first_policy_update():
    def first_update(seed):
        learner = SharedPPOLearner(lanes(), dataclasses.replace(TINY_PPO, anneal=False), seed=seed)
        before = [p.detach().clone() for p in learner.model.policy.parameters()]
        learner.learn(timesteps=2 * 2 * 32, progress=False)
        after = [p.detach().clone() for p in learner.model.policy.parameters()]
        return before, after

    before0, after0 = first_update(0)
    before0b, after0b = first_update(0)
    _, after1 = first_update(1)
    assert any(not np.array_equal(b, a) for b, a in zip(before0, after0))  # it did update
    for x, y in zip(after0, after0b):
        np.testing.assert_array_equal(x.numpy(), y.numpy())
    assert any(not np.array_equal(x, y) for x, y in zip(after0, after1))


def test_save_load_predict_gives_identical_actions(tmp_path):
    env = warehouse_env.env(warehouse_env.paper_case(5))
    learner = SharedPPOLearner(env, TINY_PPO, seed=0).learn(timesteps=256, progress=False)
    learner.save(tmp_path / "policy.zip")
    loaded = SharedPPOLearner.load(tmp_path / "policy.zip", env)
    rng = np.random.default_rng(0)
    obs = rng.random((50, 4, 10, 10)).round().astype(np.float32)
    channels = warehouse_env.env(warehouse_env.paper_case(5, observation="channels"))
    channels.reset(seed=0)
    obs[:4] = [channels.observe(a) for a in channels.possible_agents]
    assert [learner.act("robot_0", o) for o in obs] == [loaded.act("robot_0", o) for o in obs]
    assert loaded.evaluate(1, seed=0) == learner.evaluate(1, seed=0)
    assert loaded.timesteps_done == learner.timesteps_done and loaded.episodes_done == learner.episodes_done
    with pytest.raises(ValueError, match="same size"):
        SharedPPOLearner.load(tmp_path / "policy.zip", warehouse_env.env(lanes()))
    with pytest.raises(ValueError, match="observation of shape"):
        learner.act("robot_0", np.zeros((10, 10)))
    with pytest.raises(ValueError, match="not a dqn-shared checkpoint"):
        SharedDQNLearner.load(tmp_path / "policy.zip", env)


def test_checkpoints_from_before_the_distance_and_mask_options_load_with_them_off(tmp_path):
    import json
    import zipfile

    learner = SharedPPOLearner(lanes(), TINY_PPO, seed=0)
    learner.save(tmp_path / "new.zip")
    with zipfile.ZipFile(tmp_path / "new.zip") as archive:
        meta = json.loads(archive.read("meta.json"))
        model = archive.read("sb3_model.zip")
    for name in ("distances", "mask_blocked"):
        del meta["config"][name]
    with zipfile.ZipFile(tmp_path / "old.zip", "w") as archive:
        archive.writestr("meta.json", json.dumps(meta))
        archive.writestr("sb3_model.zip", model)
    old = SharedPPOLearner.load(tmp_path / "old.zip")
    assert (old.config.distances, old.config.mask_blocked) == ("none", False)
    obs = channels(lanes())
    assert [old.act("robot_0", o) for o in obs] == [learner.act("robot_0", o) for o in obs]


def test_sampled_actions_follow_the_policy_and_repeat_under_the_same_seed():
    learner = SharedPPOLearner(lanes(), TINY_PPO, seed=0)
    channels = warehouse_env.env(lanes())
    channels.reset(seed=0)
    obs = channels.observe("robot_0")

    def draws(seed):
        learner.seed_sampling(seed)
        return [learner.act("robot_0", obs, deterministic=False) for _ in range(40)]

    assert draws(3) == draws(3)
    assert len(set(draws(3))) > 1  # the untrained policy is close to uniform: draws differ
    assert draws(3) != draws(4)
    rows = learner.evaluate(1, seed=0)
    learner.seed_sampling(3)
    sampled = evaluate_policy(learner, channels, 1, seed=0, deterministic=False)
    assert set(sampled[0]) == set(rows[0])


def test_dqn_option_trains_and_needs_a_timesteps_budget():
    learner = SharedDQNLearner(lanes(), SharedDQNConfig(n_envs=2, learning_starts=50, batch_size=32, train_max_cycles=10,
                                                         features_dim=16, hidden=16), seed=0)
    learner.learn(timesteps=300, progress=False)
    assert learner.timesteps_done >= 300 and learner.episodes_done > 0
    assert learner.act("robot_1", channels(lanes())[1]) in range(4)
    with pytest.raises(ValueError, match="timesteps=N"):
        learner.learn(10)


def test_dqn_shared_has_no_actions_to_sample():
    learner = SharedDQNLearner(lanes(), SharedDQNConfig(n_envs=1, memory=64, learning_starts=8, batch_size=8,
                                                        features_dim=8, hidden=8), seed=0)
    with pytest.raises(ValueError, match="no action distribution"):
        learner.act("robot_0", np.zeros((4, 2, 3), dtype=np.float32), deterministic=False)


def test_bad_config_says_what_is_wrong():
    with pytest.raises(ValueError, match="n_steps"):
        SharedPPOConfig(n_steps=0)
    with pytest.raises(TypeError, match="anneal"):
        SharedPPOConfig(anneal="yes")
    with pytest.raises(ValueError, match="unknown distances True: choose one of 'none', 'shelves'"):
        SharedPPOConfig(distances=True)
    with pytest.raises(ValueError, match=r"shaping must be in \[0.0, 100.0\], got -1"):
        SharedPPOConfig(shaping=-1)
    with pytest.raises(ValueError, match="alpha must be > 0"):
        SharedDQNConfig(alpha=0.0)
    with pytest.raises(ValueError, match="learning_starts must be >= 0"):
        SharedDQNConfig(learning_starts=-1)
    with pytest.raises(ValueError, match="MaskablePPO"):
        SharedDQNConfig(mask_blocked=True)
    with pytest.raises(TypeError, match="WarehouseConfig"):
        SharedPPOLearner("case 5")


def test_cli_train_and_evaluate_write_the_common_csv(tmp_path):
    run, evaluation = tmp_path / "run", tmp_path / "eval"
    args = ["--case", "1", "--algo", "ppo-shared", "--seed", "0", "--out", str(run), "--episodes", "4",
            "--quiet", "--n-envs", "2", "--n-steps", "16", "--batch-size", "32", "--hidden", "16"]
    assert cli_main(["train", *args]) == 0
    assert cli_main(["evaluate", "--run", str(run), "--episodes", "2", "--out", str(evaluation)]) == 0
    trained, greedy = read_log(run / "episodes.csv"), read_log(evaluation / "episodes.csv")
    assert [r["episode"] for r in trained] == [0, 1, 2, 3]
    assert [r["agent"] for r in greedy] == ["robot_0", "robot_0"]


def test_learners_leave_no_sb3_folder_in_the_temporary_directory(tmp_path, monkeypatch):
    import tempfile

    import torch._dynamo  # noqa: F401  torch makes its own cache folder in the temporary directory at this import

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    learner = SharedPPOLearner(lanes(), TINY_PPO, seed=0).learn(timesteps=64, progress=False)
    learner.save(tmp_path / "policy.zip")
    SharedPPOLearner.load(tmp_path / "policy.zip")
    SharedDQNLearner(lanes(), SharedDQNConfig(n_envs=1, learning_starts=8, batch_size=8), seed=0).learn(
        timesteps=16, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["policy.zip"]


def lifelong_map(**fields) -> WarehouseConfig:
    """A small random map with lifelong tasks and the wait action."""
    return dataclasses.replace(WarehouseConfig.random(5, 5, 2, 0.1, seed=3), tasks="lifelong", wait_action=True,
                               observation="channels", **fields)


def test_lifelong_slots_never_finish_and_end_together_by_truncation():
    config = lifelong_map(max_cycles=30)
    venv = SharedPolicyVecEnv(config, 2, seed=0, masks=True)
    assert venv.action_space.n == 5
    venv.reset()
    masks = venv.action_masks()
    assert masks.shape == (4, 5) and masks[:, 4].all()
    rng = np.random.default_rng(0)
    for step in range(1, 31):
        _, _, dones, infos = venv.step(rng.integers(5, size=4))
        assert dones.all() == (step == 30) and not any("idle" in info for info in infos)
    assert all(info["TimeLimit.truncated"] and info["episode"]["l"] == 30 for info in infos)
    assert len(venv.finished) == 2 and all(not r.delivered and r.truncated for rs in venv.finished for r in rs)
    assert sum(info["episode"]["deliveries"] for info in infos) > 0, "random moves deliver now and then"
    venv.close()


def test_ppo_trains_on_lifelong_tasks_with_the_wait_action_masked():
    pytest.importorskip("sb3_contrib")
    config = dataclasses.replace(TINY_PPO, mask_blocked=True, distances="shelves", train_max_cycles=16)
    learner = SharedPPOLearner(lifelong_map(max_cycles=40), config, seed=0).learn(timesteps=256, progress=False)
    assert learner.episodes_done >= 2 and learner.model.action_space.n == 5
    obs = channels(learner.env_config)
    for o in obs:
        assert free_moves(o, wait_action=True)[4]
        assert free_moves(o, wait_action=True)[learner.act("robot_0", o, deterministic=False)]
    rows = learner.evaluate(1, seed=0)
    assert [r["moves"] for r in rows] == [40, 40] and all(r["truncated"] for r in rows)
