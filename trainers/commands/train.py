"""``warehouse-rl train`` and ``warehouse-rl evaluate``: one learner on one of the report's cases.

``train`` writes into ``--out``: ``episodes.csv`` (one row per episode and
agent: episode, agent, return, moves, collisions, delivered, truncated),
``checkpoint.pt`` or ``checkpoint.npz`` (everything needed to continue
training: ``--resume``) and ``config.json`` (every option used, and the
learner's full config). ``evaluate`` loads such a run and plays greedy
episodes without learning, writing the same columns.

Every field of the learner's config is an option (``--alpha``, ``--gamma``,
...); left out, it takes the value of ``--preset``: ``paper`` is the report's
Table II, ``tuned`` our measured settings (``trainers.presets``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import typing
from pathlib import Path

CONFIG_FILE = "config.json"
LOG_FILE = "episodes.csv"


def _option_fields() -> dict[str, dict]:
    """Every config field of every registered learner: its type, choices, help, and which learners use it."""
    from trainers.independent import field_docs
    from trainers.registry import ALGORITHMS

    fields: dict[str, dict] = {}
    for name in ALGORITHMS:
        try:
            cls = ALGORITHMS[name]
        except ImportError:
            continue
        docs = field_docs(cls.Config)
        hints = typing.get_type_hints(cls.Config)
        for f in dataclasses.fields(cls.Config):
            entry = fields.setdefault(f.name, {"algorithms": {}, "doc": docs.get(f.name, ""), "hint": hints[f.name]})
            entry["algorithms"][name] = f.default
    return fields


def _parse_bool(text: str) -> bool:
    lowered = text.lower()
    if lowered in ("true", "1", "yes", "on"):
        return True
    if lowered in ("false", "0", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _add_config_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group(
        "learner options", "fields of the learner's config; left out, each takes the --preset's value "
        "(the defaults shown are the report's, i.e. --preset paper)")
    for name, entry in _option_fields().items():
        defaults = entry["algorithms"]
        example = next(iter(defaults.values()))
        kwargs: dict = {"default": None, "dest": f"opt_{name}"}
        if typing.get_origin(entry["hint"]) is typing.Literal:
            kwargs["choices"] = typing.get_args(entry["hint"])
        elif isinstance(example, bool):
            kwargs.update(type=_parse_bool, metavar="{true,false}")
        else:
            kwargs.update(type=type(example), metavar=type(example).__name__.upper())
        where = ", ".join(f"{algo}: {value}" for algo, value in defaults.items())
        doc = entry["doc"].replace("%", "%%")
        group.add_argument(f"--{name.replace('_', '-')}", help=f"{doc} [{where}]", **kwargs)


def _overrides(args: argparse.Namespace) -> dict:
    return {k[4:]: v for k, v in vars(args).items() if k.startswith("opt_") and v is not None}


def _learner_options(algorithm: str, preset: str, overrides: dict) -> dict:
    """The preset's fields with the command line's on top, checked against the algorithm's config."""
    from trainers import presets
    from trainers.registry import learner_class

    known = {f.name for f in dataclasses.fields(learner_class(algorithm).Config)}
    foreign = sorted(set(overrides) - known)
    if foreign:
        names = ", ".join("--" + n.replace("_", "-") for n in foreign)
        raise ValueError(f"{names} do(es) not apply to --algo {algorithm}; its options are the fields "
                         f"{', '.join(sorted(known))}")
    return {**presets.preset_options(preset, algorithm), **overrides}


def _make_env(case: int, reward_closer: float, max_cycles: int, observation: str):
    from warehouse_env import env, paper_case

    return env(paper_case(case, reward_closer=reward_closer, max_cycles=max_cycles, observation=observation))


def _optimum(env) -> dict[str, float]:
    """Each robot's return in the exact optimal plan of the env's warehouse."""
    from warehouse_env.planning import optimal_plan

    return optimal_plan(env.unwrapped.config).returns


def _summary(rows: list[dict], window: int, optimum: dict[str, float]) -> str:
    """Per agent: mean return (and its share of the agent's optimum), moves, collisions, delivered.

    The means are over the last ``window`` episodes; ``optimum`` is each
    agent's return in the exact planner's optimal joint plan.
    """
    import numpy as np

    agents = list(dict.fromkeys(r["agent"] for r in rows))
    last = max(r["episode"] for r in rows) if rows else -1
    lines = [f"means over the last {window} episodes (return, of optimum, moves, collisions, delivered):"]
    for agent in agents:
        mine = [r for r in rows if r["agent"] == agent and r["episode"] > last - window]
        ret, moves, collisions, delivered = (
            float(np.mean([float(r[m]) for r in mine])) for m in ("return", "moves", "collisions", "delivered"))
        best = optimum[agent]
        share = f"{ret / best:.0%} of {best:.2f}" if ret >= 0 < best else f"< 0 (optimum {best:.2f})"
        lines.append(f"  {agent}: {ret:.2f}, {share}, {moves:.2f}, {collisions:.2f}, {delivered:.2f}")
    if last + 1 > window:
        per_episode = np.zeros(last + 1)
        for r in rows:
            per_episode[r["episode"]] += float(r["return"]) / len(agents)
        blocks = [per_episode[k:k + window].mean() for k in range(0, last + 1, window)]
        lines.append(f"mean return per agent, by blocks of {window} episodes: "
                     + ", ".join(f"{b:.2f}" for b in blocks))
    return "\n".join(lines)


def train(args: argparse.Namespace) -> int:
    """Train (or, with ``--resume``, continue) one learner; write the log, checkpoint and config."""
    from trainers.common import read_log
    from trainers.independent import check_int, tensorboard_writer_class
    from trainers.registry import learner_class

    cls = learner_class(args.algo)
    if args.episodes is None:
        args.episodes = getattr(cls, "default_episodes", 1000)
    check_int("--episodes", args.episodes, minimum=0)
    check_int("--seed", args.seed, minimum=0)
    if args.tensorboard is not None:
        try:
            tensorboard_writer_class()
        except ImportError as err:
            raise ValueError(f"--tensorboard: {err}") from None
    out = Path(args.out)
    config_path = out / CONFIG_FILE
    checkpoint = out / f"checkpoint{cls.checkpoint_suffix}"
    if args.resume:
        if not config_path.is_file():
            raise FileNotFoundError(f"--resume: {out} holds no run ({CONFIG_FILE} missing); train into it first")
        saved = json.loads(config_path.read_text())
        if saved["algo"] != args.algo:
            raise ValueError(f"--resume: {out} holds a {saved['algo']} run, not {args.algo}; pass --algo {saved['algo']}")
        env = _make_env(saved["case"], saved["reward_closer"], saved["max_cycles"], saved["observation"])
        learner = cls.load(checkpoint, env)
        record = {**saved, "episodes": saved["episodes"] + args.episodes}
    else:
        if config_path.exists() and not args.force:
            raise ValueError(f"{out} already holds a run: pass --resume to continue it, --force to overwrite it, "
                             "or another --out")
        from trainers.presets import preset_observation

        options = _learner_options(args.algo, args.preset, _overrides(args))
        args.observation = preset_observation(args.preset, args.algo, args.observation)
        env = _make_env(args.case, args.reward_closer, args.max_cycles, args.observation)
        learner = cls.from_options(env, options, seed=args.seed)
        record = {
            "algo": args.algo, "case": args.case, "episodes": args.episodes, "seed": args.seed,
            "preset": args.preset, "reward_closer": args.reward_closer, "max_cycles": args.max_cycles,
            "observation": args.observation,
            "options": _overrides(args), "config": dataclasses.asdict(learner.config),
            "checkpoint": checkpoint.name,
        }
    out.mkdir(parents=True, exist_ok=True)
    log = out / LOG_FILE
    if not args.resume and log.exists():
        log.unlink()
    learner.learn(args.episodes, log=log, progress=not args.quiet, tensorboard=args.tensorboard)
    learner.save(checkpoint)
    config_path.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {log}, {checkpoint}, {config_path}")
    if args.episodes:
        print(_summary(read_log(log), args.window, _optimum(env)))
    return 0


def evaluate(args: argparse.Namespace) -> int:
    """Greedy episodes of a trained run, without learning; write their rows to ``--out``."""
    from trainers.common import EpisodeLog
    from trainers.independent import check_int
    from trainers.registry import learner_class

    check_int("--episodes", args.episodes, minimum=1)
    run = Path(args.run)
    config_path = run / CONFIG_FILE
    if not config_path.is_file():
        raise FileNotFoundError(f"--run {run} holds no trained run ({CONFIG_FILE} missing); "
                                "give the --out folder of warehouse-rl train")
    saved = json.loads(config_path.read_text())
    cls = learner_class(saved["algo"])
    env = _make_env(saved["case"], saved["reward_closer"], saved["max_cycles"], saved["observation"])
    learner = cls.load(run / saved["checkpoint"], env)
    rows = learner.evaluate(args.episodes, seed=args.seed)
    out = Path(args.out) if args.out is not None else run / "evaluation"
    with EpisodeLog(out / LOG_FILE) as log:
        log.write(rows)
    print(f"wrote {out / LOG_FILE}")
    print(_summary(rows, args.episodes, _optimum(env)))
    return 0


def register(subparsers) -> None:
    """Add the ``train`` and ``evaluate`` sub-commands."""
    from trainers.presets import PRESETS, observation_defaults
    from trainers.registry import ALGORITHMS
    from warehouse_env.config import OBSERVATION_MODES

    parser = subparsers.add_parser(
        "train", help="train one learner on one of the report's cases",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--case", type=int, choices=(1, 2, 3, 4, 5), default=5,
                        help="the report's case (Table III): 1 one robot, 2-3 two robots, 4 four robots without "
                             "obstacles, 5 four robots with obstacles (default: %(default)s)")
    parser.add_argument("--algo", choices=tuple(ALGORITHMS), default="dqn",
                        help="the learner (trainers.registry): q independent tabular Q-learning, dqn independent "
                             "DQN (docs/trainers.md); the -shared ones train one Stable-Baselines3 policy for all "
                             "robots (docs/shared_policy.md) (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=None,
                        help="training episodes (default: 1000; ppo-shared: SharedPPOLearner.default_episodes)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seeds the learner and the env, and so every random draw (default: %(default)s)")
    parser.add_argument("--preset", choices=tuple(PRESETS), default="paper",
                        help="paper: the report's Table II; tuned: our measured settings (default: %(default)s)")
    parser.add_argument("--out", default="runs/train",
                        help="folder for episodes.csv, the checkpoint and config.json (default: %(default)s)")
    parser.add_argument("--reward-closer", type=float, default=0.0,
                        help="shaped reward (the report's future work): each move adds reward_closer * (distance "
                             "before - distance after) to the delivery point; 0 is off, the report's rewards "
                             "(default: %(default)s)")
    parser.add_argument("--max-cycles", type=int, default=500,
                        help="an episode is truncated after this many cycles (default: %(default)s)")
    parser.add_argument("--observation", choices=OBSERVATION_MODES, default=None,
                        help="what each robot sees (warehouse_env's observation modes): paper, the report's 0/1/2/3 "
                             "grid; channels, one-hot planes (obstacles, self, other robots, own delivery point), "
                             "with which independent DQN learns the four-robot cases (docs/results.md); local, "
                             f"an egocentric window (default: {observation_defaults()})")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its checkpoint for --episodes more episodes, appending "
                             "to its episodes.csv (its case, algorithm and options are kept)")
    parser.add_argument("--force", action="store_true", help="overwrite a run already in --out")
    parser.add_argument("--window", type=int, default=100,
                        help="episodes averaged in the summary printed at the end (default: %(default)s)")
    parser.add_argument("--tensorboard", default=None, metavar="DIR",
                        help="also write TensorBoard scalars to DIR (needs the tensorboard package)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_config_options(parser)
    parser.set_defaults(func=train)

    parser = subparsers.add_parser(
        "evaluate", help="greedy episodes of a trained run, without learning",
        description="Load the run that warehouse-rl train wrote to --run and play greedy episodes "
                    "(no exploration, no learning); write their episodes.csv to --out.",
    )
    parser.add_argument("--run", default="runs/train", help="folder of a trained run (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=1, help="greedy episodes (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the env's first episode (default: %(default)s)")
    parser.add_argument("--out", default=None, help="output folder (default: RUN/evaluation)")
    parser.set_defaults(func=evaluate)
