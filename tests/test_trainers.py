"""The independent learners through their public API: learning, determinism, resuming, checkpoints, bad input."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.utils import BaseWrapper

import warehouse_env
from warehouse_rl.algorithms.dqn import DQNConfig, DQNLearner
from warehouse_rl.algorithms.tabular_q import QConfig, QLearner
from warehouse_rl.common import COLUMNS, read_log
from warehouse_rl.experiments import presets
from warehouse_rl.experiments.registry import ALGORITHMS

pytest.importorskip("torch")

SMALL_MAP = """
A . . #
. . . .
# . . B
"""
"""3 x 4, two robots crossing: small enough for DQN tests to take a second."""


def small_env(**fields):
    config = warehouse_env.WarehouseConfig.from_ascii(SMALL_MAP, goals=[(2, 2), (0, 0)], max_cycles=30, **fields)
    return warehouse_env.env(config)


def small_dqn(seed=0, env=None, **fields):
    return DQNLearner(env or small_env(), DQNConfig(**{"epsilon_decay": 0.99, **fields}), seed=seed)


LEARNERS = {
    "q": lambda seed=0, env=None: QLearner(env or small_env(), QConfig(alpha=0.3), seed=seed),
    "dqn": small_dqn,
}
MAPS = {"fixed map": {}, "a new random map every episode": {"random_maps": 0.2}}
"""The second draws from the env's generator, so resuming must carry the env's stream on."""


def test_tuned_q_learns_the_optimal_path_on_case_1():
    """The tuned preset reaches the best return of case 1 (18 moves: 10 - 0.1 * 17 = 8.3) greedily."""
    env = warehouse_env.env(warehouse_env.paper_case(1))
    learner = QLearner(env, presets.learner_config("tuned", "q"), seed=0).learn(300, progress=False)
    [row] = learner.evaluate(1, seed=0)
    assert row["delivered"] == 1 and row["moves"] == 18 and row["collisions"] == 0
    assert row["return"] == pytest.approx(8.3)


def test_dqn_learns_a_small_map():
    """Two robots on the 3 x 4 map both deliver greedily after a short training."""
    learner = small_dqn(alpha=0.01, epsilon_decay=0.995).learn(150, progress=False)
    rows = learner.evaluate(1, seed=0)
    assert [r["delivered"] for r in rows] == [1, 1]
    assert all(r["moves"] <= 8 for r in rows)


@pytest.mark.parametrize("algo", sorted(LEARNERS))
def test_log_has_one_row_per_episode_and_agent(algo, tmp_path, capsys):
    log = tmp_path / "episodes.csv"
    LEARNERS[algo]().learn(6, log=log, progress=True)
    assert f"{algo} training" in capsys.readouterr().err
    rows = read_log(log)
    assert tuple(rows[0]) == COLUMNS
    assert [(r["episode"], r["agent"]) for r in rows] == [(e, a) for e in range(6) for a in ("robot_0", "robot_1")]
    for r in rows:
        assert r["delivered"] + r["truncated"] == 1
        assert r["moves"] <= 30 and r["collisions"] <= r["moves"]


@pytest.mark.parametrize("algo", sorted(LEARNERS))
def test_same_seed_same_log_bit_for_bit(algo, tmp_path):
    for name in ("a", "b"):
        LEARNERS[algo](seed=3).learn(15, log=tmp_path / f"{name}.csv", progress=False)
    LEARNERS[algo](seed=4).learn(15, log=tmp_path / "c.csv", progress=False)
    a, b, c = ((tmp_path / f"{n}.csv").read_bytes() for n in "abc")
    assert a == b
    assert a != c


def _model(learner):
    if isinstance(learner, QLearner):
        return [sorted((k, v.tolist()) for k, v in t.items()) for t in learner.tables]
    return [learner.nets.params.tolist(), learner.nets.target.tolist(), learner.nets.exp_avg_sq.tolist()]


@pytest.mark.parametrize("maps", sorted(MAPS))
@pytest.mark.parametrize("algo", sorted(LEARNERS))
def test_save_load_and_go_on_equals_training_in_one_go(algo, maps, tmp_path):
    cls = ALGORITHMS[algo]
    whole = LEARNERS[algo](1, small_env(**MAPS[maps])).learn(24, log=tmp_path / "whole.csv", progress=False)
    first = LEARNERS[algo](1, small_env(**MAPS[maps])).learn(12, log=tmp_path / "split.csv", progress=False)
    path = tmp_path / f"checkpoint{cls.checkpoint_suffix}"
    first.save(path)
    first.evaluate(2, seed=9)
    resumed = cls.load(path, small_env(**MAPS[maps])).learn(12, log=tmp_path / "split.csv", progress=False)
    assert (tmp_path / "whole.csv").read_bytes() == (tmp_path / "split.csv").read_bytes()
    assert _model(resumed) == _model(whole)
    assert resumed.epsilon.tolist() == whole.epsilon.tolist()
    assert resumed.episodes_done == 24


class _SealedGenerator(BaseWrapper):
    """Our env through the AEC API only: its generator cannot be read or written, even via ``unwrapped``."""

    @property
    def np_random(self):
        raise AssertionError("the learner read the env's np_random")

    @np_random.setter
    def np_random(self, value):
        raise AssertionError("the learner wrote the env's np_random")

    @property
    def unwrapped(self):
        return self


@pytest.mark.parametrize("algo", sorted(LEARNERS))
def test_resume_uses_only_the_aec_api(algo, tmp_path):
    """Save, evaluate, load and go on with random maps without touching ``np_random``: the same log."""
    cls, maps = ALGORITHMS[algo], MAPS["a new random map every episode"]
    LEARNERS[algo](2, small_env(**maps)).learn(16, log=tmp_path / "whole.csv", progress=False)
    first = LEARNERS[algo](2, _SealedGenerator(small_env(**maps))).learn(8, log=tmp_path / "split.csv",
                                                                          progress=False)
    path = tmp_path / f"checkpoint{cls.checkpoint_suffix}"
    first.save(path)
    first.evaluate(2, seed=9)
    first.learn(4, log=tmp_path / "evaluated.csv", progress=False)
    resumed = cls.load(path, _SealedGenerator(small_env(**maps)))
    resumed.learn(8, log=tmp_path / "split.csv", progress=False)
    whole = (tmp_path / "whole.csv").read_bytes()
    assert (tmp_path / "split.csv").read_bytes() == whole
    header, *rows = whole.splitlines(keepends=True)  # two rows per episode: episodes 8-11 are rows 16-23
    assert b"".join([header, *rows[16:24]]) == (tmp_path / "evaluated.csv").read_bytes()


@pytest.mark.parametrize("maps", sorted(MAPS))
@pytest.mark.parametrize("algo", sorted(LEARNERS))
def test_evaluate_does_not_change_training(algo, maps, tmp_path):
    plain = LEARNERS[algo](0, small_env(**MAPS[maps])).learn(10, log=tmp_path / "plain.csv", progress=False)
    mixed = LEARNERS[algo](0, small_env(**MAPS[maps])).learn(5, log=tmp_path / "mixed.csv", progress=False)
    before = _model(mixed)
    rows = mixed.evaluate(3, seed=7)
    assert _model(mixed) == before
    assert [tuple(r) for r in rows] == [COLUMNS] * 6
    mixed.learn(5, log=tmp_path / "mixed.csv", progress=False)
    assert (tmp_path / "plain.csv").read_bytes() == (tmp_path / "mixed.csv").read_bytes()
    assert _model(plain) == _model(mixed)



@pytest.mark.parametrize("algo", sorted(LEARNERS))
def test_evaluate_in_a_callback_does_not_change_training(algo, tmp_path):
    """An evaluation between two episodes of one learn() call (a callback's) leaves the training maps as they were."""
    maps = MAPS["a new random map every episode"]
    plain = LEARNERS[algo](0, small_env(**maps)).learn(10, log=tmp_path / "plain.csv", progress=False)

    def evaluate_at_5(learner) -> bool:
        if learner.episodes_done == 5:
            learner.evaluate(3)  # the env's stream goes on: three more random maps
        return False

    mixed = LEARNERS[algo](0, small_env(**maps)).learn(10, log=tmp_path / "mixed.csv", progress=False,
                                                        callback=evaluate_at_5)
    assert (tmp_path / "plain.csv").read_bytes() == (tmp_path / "mixed.csv").read_bytes()
    assert _model(plain) == _model(mixed)

def test_epsilon_decays_per_agent_step_to_its_floor():
    learner = QLearner(small_env(), QConfig(epsilon_start=0.5, epsilon_decay=0.9, epsilon_min=0.1), seed=0)
    learner.learn(1, progress=False)
    expected = [max(0.1, 0.5 * 0.9 ** n) for n in learner.steps]
    assert learner.epsilon.tolist() == pytest.approx(expected)
    learner.learn(3, progress=False)
    assert learner.epsilon.tolist() == [0.1, 0.1]


def test_q_update_is_the_report_rule():
    """One transition moves Q(s, a) by alpha * (r + gamma * max Q(s') - Q(s, a)); terminal ones drop the bootstrap."""
    learner = QLearner(small_env(), QConfig(alpha=0.5, gamma=0.9, init="optimistic", init_value=2.0), seed=0)
    s, s2 = np.zeros((3, 4), np.int8), np.ones((3, 4), np.int8)
    learner._transition(0, s, 1, -0.1, s2, False)
    assert learner.tables[0][QLearner.key(s)].tolist() == pytest.approx([2, 2 + 0.5 * (-0.1 + 1.8 - 2), 2, 2])
    learner._transition(0, s2, 3, 10.0, s, True)
    assert learner.tables[0][QLearner.key(s2)][3] == pytest.approx(2 + 0.5 * (10 - 2))


@pytest.mark.parametrize(("init", "check"), [
    ("zeros", lambda v: (v == 0).all()),
    ("optimistic", lambda v: (v == 10).all()),
    ("random", lambda v: ((v >= 0) & (v < 1)).all() and len(np.unique(v)) == v.size),
])
def test_q_initial_values(init, check):
    """A state met for the first time gets its values from ``init``."""
    learner = QLearner(small_env(), QConfig(init=init), seed=0)
    values = np.array([learner._row(0, np.full((3, 4), k, np.int8)) for k in range(5)])
    assert values.shape == (5, 4) and check(values)
    assert learner.states_seen() == [5, 0]


def test_predict_is_greedy():
    learner = small_dqn().learn(5, progress=False)
    env = learner.env
    env.reset(seed=0)
    obs = env.observe("robot_1")
    import torch
    x = torch.as_tensor(obs, dtype=torch.float32).reshape(1, 1, -1).expand(2, 1, -1).contiguous()
    q, _, _ = learner.nets.forward(learner.nets.param_layers, x)
    assert learner.act("robot_1", obs) == int(q[1, 0].argmax())


def _kaz():
    pytest.importorskip("pygame")
    from pettingzoo.butterfly import knights_archers_zombies_v11

    return knights_archers_zombies_v11.env(num_archers=1, num_knights=1, max_zombies=2, max_arrows=2, max_cycles=40)


@pytest.mark.filterwarnings("ignore:The old environment creation API:DeprecationWarning")
@pytest.mark.parametrize("cls", [QLearner, DQNLearner])
def test_trains_on_an_aec_env_that_is_not_ours(cls, tmp_path, monkeypatch):
    """PettingZoo's knights-archers-zombies: Box float observations, Discrete(6) actions, no collisions info."""
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    learner = cls(_kaz(), seed=0).learn(3, log=tmp_path / "kaz.csv", progress=False)
    rows = read_log(tmp_path / "kaz.csv")
    assert [r["agent"] for r in rows] == ["archer_0", "knight_0"] * 3
    assert all(np.isnan(r["collisions"]) for r in rows)
    assert all(0 < r["moves"] <= 40 for r in rows)
    assert learner.steps.sum() == sum(r["moves"] for r in rows)
    obs = np.zeros(learner.env.observation_space("archer_0").shape)
    assert 0 <= learner.act("archer_0", obs) < 6
    assert len(learner.evaluate(1, seed=0)) == 2


def test_q_learning_takes_discrete_observations_too(tmp_path):
    """PettingZoo's rock-paper-scissors: Discrete(4) observations (the opponent's last move)."""
    from pettingzoo.classic import rps_v2

    learner = QLearner(rps_v2.env(max_cycles=5), seed=0).learn(3, log=tmp_path / "rps.csv", progress=False)
    rows = read_log(tmp_path / "rps.csv")
    assert [r["moves"] for r in rows] == [5] * 6
    assert [r["return"] for r in rows[0::2]] == [-r["return"] for r in rows[1::2]]
    assert learner.states_seen() == [4, 4]


class _BoxActions(BaseWrapper):
    def action_space(self, agent):
        return spaces.Box(-1, 1, (2,))


@pytest.mark.parametrize(("make", "message"), [
    (lambda: QLearner(small_env(), QConfig(epsilon_start=1.5)), "epsilon_start must be in"),
    (lambda: QLearner(small_env(), QConfig(epsilon_min=-0.1)), "epsilon_min must be in"),
    (lambda: DQNLearner(small_env(), DQNConfig(epsilon_decay=2)), "epsilon_decay must be in"),
    (lambda: QLearner(small_env(), QConfig(epsilon_start=0.1, epsilon_min=0.2)), "floor must not exceed"),
    (lambda: QLearner(small_env(), QConfig(alpha=0)), "alpha must be > 0"),
    (lambda: QLearner(small_env(), QConfig(init="gaussian")), "unknown init 'gaussian'"),
    (lambda: DQNLearner(small_env(), DQNConfig(batch_size=0)), "batch_size must be >= 1"),
    (lambda: DQNLearner(small_env(), DQNConfig(memory=10, learning_starts=20)), "training would never start"),
    (lambda: QLearner(small_env()).learn(-1), "episodes must be >= 0"),
    (lambda: QLearner(small_env()).evaluate(-2), "episodes must be >= 0"),
    (lambda: QLearner(small_env(), seed=-1), "seed must be >= 0"),
    (lambda: QLearner(_BoxActions(small_env())), "need gymnasium.spaces.Discrete actions"),
    (lambda: DQNLearner(_BoxActions(small_env())), "need gymnasium.spaces.Discrete actions"),
    (lambda: QLearner(object()), "expected a PettingZoo AEC env"),
    (lambda: QLearner(small_env(), DQNConfig()), "config must be a QConfig"),
    (lambda: QLearner.from_options(small_env(), {"batch_size": 32}), "unknown q option"),
    (lambda: QLearner(small_env()).act("robot_9", None), r"unknown agent\(s\) \['robot_9'\]"),
    (lambda: presets.learner_config("fast", "q"), "unknown preset 'fast'"),
    (lambda: presets.learner_config("paper", "ppo"), "unknown algorithm 'ppo'"),
])
def test_bad_input_fails_clearly(make, message):
    with pytest.raises((ValueError, TypeError, KeyError), match=message):
        make()


@pytest.mark.parametrize("algo", sorted(LEARNERS))
def test_load_of_a_missing_truncated_or_foreign_file_fails_clearly(algo, tmp_path):
    cls = ALGORITHMS[algo]
    other = ALGORITHMS["dqn" if algo == "q" else "q"]
    with pytest.raises(FileNotFoundError, match="no checkpoint at"):
        cls.load(tmp_path / "nothing.pt", small_env())
    good = tmp_path / f"good{cls.checkpoint_suffix}"
    LEARNERS[algo]().learn(2, progress=False).save(good)
    truncated = tmp_path / "truncated"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    text = tmp_path / "notes.txt"
    text.write_text("not a checkpoint\n")
    foreign = tmp_path / f"foreign{other.checkpoint_suffix}"
    LEARNERS["dqn" if algo == "q" else "q"]().learn(1, progress=False).save(foreign)
    for path in (truncated, text, foreign):
        with pytest.raises(ValueError, match="checkpoint"):
            cls.load(path, small_env())
    with pytest.raises(ValueError, match="trained on agents"):
        cls.load(good, warehouse_env.env(warehouse_env.paper_case(1)))


def test_tensorboard_needs_its_package(tmp_path):
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install tensorboard"):
            QLearner(small_env()).learn(1, progress=False, tensorboard=tmp_path / "tb")
    else:
        QLearner(small_env()).learn(2, progress=False, tensorboard=tmp_path / "tb")
        assert any((tmp_path / "tb").iterdir())


def test_presets_are_valid_configs():
    for preset in presets.PRESETS:
        for algo in ("q", "dqn"):
            config = presets.learner_config(preset, algo)
            assert isinstance(config, ALGORITHMS[algo].Config)
    assert presets.learner_config("paper", "dqn") == DQNConfig()
    paper = DQNConfig()
    assert (paper.epsilon_start, paper.epsilon_decay, paper.epsilon_min, paper.alpha, paper.gamma,
            paper.batch_size, paper.target_sync, paper.hidden) == (0.9, 0.995, 0.01, 0.001, 0.9, 32, 50, 24)
    assert dataclasses.replace(QConfig(), init="zeros").init == "zeros"


DOCS = Path(__file__).resolve().parent.parent / "docs" / "trainers.md"


def test_the_docs_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for code in re.findall(r"^```python\n(.*?)^```$", DOCS.read_text(), re.S | re.M):  # later blocks use earlier names
        exec(compile(code, str(DOCS), "exec"), namespace)
    assert namespace["again"].episodes_done == 3
    assert len(read_log(tmp_path / "runs" / "doc" / "episodes.csv")) == 6


def test_the_docs_list_every_option_with_its_default():
    text = DOCS.read_text()
    for cls in (QConfig, DQNConfig):
        for field in dataclasses.fields(cls):
            default = field.default
            shown = f'`"{default}"`' if isinstance(default, str) else str(default)
            assert f"| `{field.name}` | {shown} |" in text, field.name
