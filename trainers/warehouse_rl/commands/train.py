"""``warehouse-rl train``: one learner on one of the report's cases.

Writes into ``--out``: ``config.json`` (every option used, and the learner's
full config; first), ``episodes.csv`` (one row per episode and agent:
episode, agent, return, moves, collisions, delivered, truncated; appended to
after every episode) and ``checkpoint.pt`` or ``checkpoint.npz`` (everything
needed to continue training; every ``--checkpoint-every`` episodes, on Ctrl-C
and at the end). A folder that already holds a run is refused unless
``--resume`` (continue it) or ``--force`` (replace it) is given.

Every field of the learner's config is an option (``--alpha``, ``--gamma``,
...); left out, it takes the value of ``--preset``: ``paper`` is the report's
Table II, ``tuned`` our measured settings (``warehouse_rl.experiments.presets``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from warehouse_env.validation import check_int
from warehouse_rl import determinism
from warehouse_rl.commands.helpers import make_env, optimum, summary
from warehouse_rl.commands.options import CONFIG_FILE, LOG_FILE, add_config_options, config_overrides
from warehouse_rl.common import require
from warehouse_rl.experiments.runs import DEFAULT_CHECKPOINT_EVERY

RUN_DEFAULTS = {"algo": "dqn", "case": 5, "seed": 0, "preset": "paper", "reward_closer": 0.0, "max_cycles": 500}
"""The defaults of the options that ``--resume`` takes from the run instead."""


def _learner_options(algorithm: str, preset: str, overrides: dict) -> dict:
    """The preset's fields with the command line's on top, checked against the algorithm's config."""
    from warehouse_rl.experiments import presets
    from warehouse_rl.experiments.registry import learner_class

    known = {f.name for f in dataclasses.fields(learner_class(algorithm).Config)}
    foreign = sorted(set(overrides) - known)
    if foreign:
        names = ", ".join("--" + n.replace("_", "-") for n in foreign)
        raise ValueError(f"{names} do(es) not apply to --algo {algorithm}; its options are the fields "
                         f"{', '.join(sorted(known))}")
    return {**presets.preset_options(preset, algorithm), **overrides}


def _resolve(args: argparse.Namespace) -> None:
    """Fill in the defaults of the options that ``--resume`` takes from the run instead."""
    for name, default in RUN_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, default)


def _refuse_changes(args: argparse.Namespace, saved: dict, config_path: Path) -> None:
    """``--resume`` keeps the run's settings: an error for any given option that differs from them."""
    given = {name: getattr(args, name) for name in (*RUN_DEFAULTS, "observation") if getattr(args, name) is not None}
    given.update({f"config.{k}": v for k, v in config_overrides(args).items()})
    for name, value in given.items():
        kept = saved["config"].get(name[7:]) if name.startswith("config.") else saved.get(name)
        if isinstance(kept, list):
            kept = tuple(kept)
        if value != kept:
            option = "--" + name.removeprefix("config.").replace("_", "-")
            raise ValueError(f"--resume keeps the settings of the run ({config_path} has {option} {kept}); "
                             f"leave out {option} {value}, or train a new run into another --out")


def _check_machine(saved: dict | None, config_path: Path) -> None:
    """``--resume`` runs in the determinism mode the run began in; on another CPU in the fast mode it says so."""
    if saved is None:  # a run from before the machine was recorded
        return
    now = determinism.machine()
    if saved["mode"] != now["mode"]:
        raise ValueError(f"{config_path} began in determinism mode {saved['mode']!r} and this process computes in "
                         f"{now['mode']!r}: resume it with warehouse-rl --determinism {saved['mode']} train --resume")
    if saved["mode"] == "fast" and (saved.get("cpu"), saved.get("capability")) != (now["cpu"], now.get("capability")):
        print(f"note: {config_path} began on {saved['cpu']} ({saved.get('capability')}) and continues on "
              f"{now['cpu']} ({now.get('capability')}): in the fast mode a run repeats bit for bit only on one kind "
              "of CPU", file=sys.stderr)


def train(args: argparse.Namespace) -> int:
    """Train (or, with ``--resume``, continue) one learner; write the log, checkpoint and config."""
    from warehouse_rl.common import read_log, tensorboard_writer_class
    from warehouse_rl.defaults import DEFAULT_EPISODES
    from warehouse_rl.experiments.registry import learner_class
    from warehouse_rl.experiments.runs import (
        StopRequest,
        check_folder,
        read_run_config,
        refuse_existing,
        remove,
        resume_learner,
        train_to,
    )
    from warehouse_rl.files import write_text

    require("tqdm")  # the progress bar of every learner: before anything is written
    if args.episodes is not None:
        check_int("--episodes", args.episodes, minimum=0)
    check_int("--checkpoint-every", args.checkpoint_every, minimum=0)
    check_int("--window", args.window, minimum=1)
    if args.tensorboard is not None:
        try:
            tensorboard_writer_class()
        except ImportError as err:
            raise ValueError(f"--tensorboard: {err}") from None
    out = check_folder(args.out)
    config_path, log = out / CONFIG_FILE, out / LOG_FILE
    if args.resume:
        if args.force:
            raise ValueError("--resume continues the run in --out and --force replaces it: give one of them")
        record = read_run_config(config_path)
        _refuse_changes(args, record, config_path)
        _check_machine(record.get("machine"), config_path)
        cls = learner_class(record["algo"])
        env = make_env(record["case"], record["reward_closer"], record["max_cycles"], record["observation"])
        checkpoint = out / record["checkpoint"]
        learner = resume_learner(cls, checkpoint, log, env)
        if learner is None:  # stopped before its first checkpoint: start it again from its settings
            options = {k: tuple(v) if isinstance(v, list) else v for k, v in record["config"].items()}
            learner = cls(env, cls.Config(**options), seed=record["seed"])
        target = record["episodes"] if args.episodes is None else learner.episodes_done + args.episodes
        if learner.episodes_done >= target:
            print(f"{out} already holds all {target} episodes of its run: pass --episodes N to train N more")
            return 0
    else:
        _resolve(args)
        cls = learner_class(args.algo)
        check_int("--seed", args.seed, minimum=0)
        existing = refuse_existing(out, [LOG_FILE, CONFIG_FILE, "checkpoint.*"], force=args.force, resume=False)
        from warehouse_rl.experiments.presets import preset_observation

        options = _learner_options(args.algo, args.preset, config_overrides(args))
        args.observation = preset_observation(args.preset, args.algo, args.observation)
        env = make_env(args.case, args.reward_closer, args.max_cycles, args.observation)
        learner = cls.from_options(env, options, seed=args.seed)
        target = DEFAULT_EPISODES[args.algo] if args.episodes is None else args.episodes
        checkpoint = out / f"checkpoint{cls.checkpoint_suffix}"
        record = {
            "algo": args.algo, "case": args.case, "episodes": target, "seed": args.seed,
            "preset": args.preset, "reward_closer": args.reward_closer, "max_cycles": args.max_cycles,
            "observation": args.observation,
            "options": config_overrides(args), "config": dataclasses.asdict(learner.config),
            "checkpoint": checkpoint.name, "machine": determinism.machine(),
        }
        remove(existing)
    record = {**record, "episodes": target, "episodes_done": learner.episodes_done}

    def write_record() -> None:
        record["episodes_done"] = learner.episodes_done
        write_text(config_path, json.dumps(record, indent=2) + "\n")

    write_record()
    with StopRequest() as stop:
        finished = train_to(learner, target, checkpoint=checkpoint, log=log, checkpoint_every=args.checkpoint_every,
                            should_stop=lambda: stop.requested, progress=not args.quiet,
                            tensorboard=args.tensorboard, on_checkpoint=write_record)
    if not finished:
        print(f"stopped after episode {learner.episodes_done} of {target}: {log}, {checkpoint} and {config_path} "
              f"agree; continue with: warehouse-rl train --resume --out {out}")
        return 130
    print(f"wrote {log}, {checkpoint}, {config_path}")
    if target:
        print(summary(read_log(log), args.window, optimum(env)))
    return 0


def register(subparsers) -> None:
    """Add the ``train`` sub-command."""
    from warehouse_env.config import OBSERVATION_MODES
    from warehouse_env.report import CASE_NUMBERS, case_help
    from warehouse_rl.defaults import DEFAULT_EPISODES
    from warehouse_rl.experiments.presets import PRESETS, observation_defaults, preset_help

    parser = subparsers.add_parser(
        "train", help="train one learner on one of the report's cases",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--case", type=int, choices=CASE_NUMBERS, default=None,
                        help=f"{case_help()} (default: {RUN_DEFAULTS['case']})")
    parser.add_argument("--algo", choices=tuple(DEFAULT_EPISODES), default=None,
                        help=f"the learner (warehouse_rl.experiments.registry): q independent tabular Q-learning, dqn independent "
                             "DQN (docs/trainers.md); the -shared ones train one Stable-Baselines3 policy for all "
                             f"robots (docs/shared_policy.md) (default: {RUN_DEFAULTS['algo']})")
    parser.add_argument("--episodes", type=int, default=None,
                        help=f"training episodes (default: {DEFAULT_EPISODES['q']}; ppo-shared: "
                             f"{DEFAULT_EPISODES['ppo-shared']}); with --resume: this many more")
    parser.add_argument("--seed", type=int, default=None,
                        help="seeds the learner and the env, and so every random draw (default: "
                             f"{RUN_DEFAULTS['seed']})")
    parser.add_argument("--preset", choices=tuple(PRESETS), default=None,
                        help=f"{preset_help()} (default: {RUN_DEFAULTS['preset']})")
    parser.add_argument("--out", default="runs/train",
                        help="folder for episodes.csv, the checkpoint and config.json (default: %(default)s)")
    parser.add_argument("--reward-closer", type=float, default=None,
                        help="shaped reward (the report's future work): each move adds reward_closer * (distance "
                             "before - distance after) to the delivery point; 0 is off, the report's rewards "
                             f"(default: {RUN_DEFAULTS['reward_closer']})")
    parser.add_argument("--max-cycles", type=int, default=None,
                        help=f"an episode is truncated after this many cycles (default: {RUN_DEFAULTS['max_cycles']})")
    parser.add_argument("--observation", choices=OBSERVATION_MODES, default=None,
                        help="what each robot sees (warehouse_env's observation modes): paper, the report's 0/1/2/3 "
                             "grid; channels, one-hot planes (obstacles, self, other robots, own delivery point), "
                             "with which independent DQN learns the four-robot cases (docs/results.md); local, "
                             f"an egocentric window (default: {observation_defaults()})")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its last checkpoint: up to the episodes it was started "
                             "with, or --episodes more; its episodes.csv is cut back to the checkpoint and appended "
                             "to (its case, algorithm and options are kept)")
    parser.add_argument("--force", action="store_true",
                        help="replace a run already in --out (its episodes.csv, checkpoint and config.json)")
    parser.add_argument("--checkpoint-every", type=int, default=DEFAULT_CHECKPOINT_EVERY, metavar="N",
                        help="write the checkpoint every N episodes, so that a killed run loses at most N; 0: only "
                             "at the end and when stopped (Ctrl-C) (default: %(default)s)")
    parser.add_argument("--window", type=int, default=100,
                        help="episodes averaged in the summary printed at the end (default: %(default)s)")
    parser.add_argument("--tensorboard", default=None, metavar="DIR",
                        help="also write TensorBoard scalars to DIR (needs the tensorboard package)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_config_options(parser)
    parser.set_defaults(func=train)
