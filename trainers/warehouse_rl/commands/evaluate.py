"""``warehouse-rl evaluate``: greedy episodes of a trained run, without learning.

Loads the run that ``warehouse-rl train`` wrote to ``--run`` and plays greedy
episodes (no exploration, no learning); writes their ``episodes.csv`` (the
columns of training) to ``--out``, by default ``RUN/evaluation``. It never
writes into the training run's own folder, and replaces an earlier
evaluation only with ``--force``.

The episodes are played through the AEC API, each robot in its turn seeing
the moves made before it in the cycle (the numbers the docs quote). With
``--parallel`` they are played in the parallel env instead, every robot
deciding from the cycle's first observation, all in one batched ``predict``
per cycle: faster, and the episodes can differ.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from warehouse_rl.commands.helpers import check_new_file, make_env, optimum, summary
from warehouse_rl.commands.options import CONFIG_FILE, LOG_FILE


def evaluate(args: argparse.Namespace) -> int:
    """Greedy episodes of a trained run, without learning; write their rows to ``--out``."""
    from warehouse_env.validation import check_int
    from warehouse_rl.common import write_log
    from warehouse_rl.experiments.registry import learner_class
    from warehouse_rl.experiments.runs import check_folder, read_run_config, refuse_existing

    check_int("--episodes", args.episodes, minimum=1)
    run = check_folder(args.run, "--run")
    saved = read_run_config(run / CONFIG_FILE)
    out = check_folder(run / "evaluation" if args.out is None else args.out)
    if out.resolve() == run.resolve() or (out / CONFIG_FILE).exists():
        raise ValueError(f"--out {out} holds a training run: evaluation never writes over a run's files; "
                         "leave --out out (RUN/evaluation) or give another folder")
    refuse_existing(out, [LOG_FILE], force=args.force, resume=None)
    if args.parallel and (args.gif is not None or args.html is not None):
        raise ValueError("--gif and --html replay the AEC episode, not the --parallel one: leave out --parallel "
                         "or the replay")
    for option, path, suffix in (("--gif", args.gif, ".gif"), ("--html", args.html, ".html")):
        check_new_file(option, path, suffix, force=args.force)
    checkpoint = run / saved["checkpoint"]
    if not checkpoint.exists():
        raise FileNotFoundError(f"{checkpoint} is missing: the run stopped before its first checkpoint; "
                                f"continue it with warehouse-rl train --resume --out {run}")
    cls = learner_class(saved["algo"])
    env = make_env(saved["case"], saved["reward_closer"], saved["max_cycles"], saved["observation"])
    learner = cls.load(checkpoint, env)
    rows = learner.evaluate(args.episodes, seed=args.seed, parallel=args.parallel)
    write_log(out / LOG_FILE, rows)
    print(f"wrote {out / LOG_FILE}")
    if args.gif is not None or args.html is not None:
        _write_replays(learner, saved, args)
    print(summary(rows, args.episodes, optimum(env)))
    return 0


def _write_replays(learner, saved: dict, args: argparse.Namespace) -> None:
    """The first evaluation episode (the same seed, greedy actions) as a GIF and/or an HTML replay."""
    import dataclasses

    import warehouse_env
    from warehouse_rl.commands.animation import episode_frames, write_episode_gif
    from warehouse_rl.commands.replay_html import write_episode_html

    shared = getattr(learner, "env_config", None)  # the shared policies see their own "channels" view
    env = warehouse_env.env(dataclasses.replace(shared, render_mode="rgb_array")) if shared is not None else \
        make_env(saved["case"], saved["reward_closer"], saved["max_cycles"], saved["observation"], "rgb_array")
    records = episode_frames(env, learner.act, seed=args.seed)
    if args.gif is not None:
        write_episode_gif(records, args.gif, list(env.possible_agents))
        print(f"wrote {args.gif} (episode 0, greedy)")
    if args.html is not None:
        title = f"{saved['algo']} on case {saved['case']}, seed {saved['seed']}: greedy episode, env seed {args.seed}"
        write_episode_html(records, args.html, config=env.unwrapped.config, title=title)
        print(f"wrote {args.html} (episode 0, greedy)")


def register(subparsers) -> None:
    """Add the ``evaluate`` sub-command."""
    parser = subparsers.add_parser(
        "evaluate", help="greedy episodes of a trained run, without learning",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--run", default="runs/train", help="folder of a trained run (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=1, help="greedy episodes (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="seeds the env's first episode (default: %(default)s)")
    parser.add_argument("--parallel", action="store_true",
                        help="play the parallel env: every robot decides from the cycle's first observation, "
                             "one batched predict per cycle (faster; the episodes can differ from the default "
                             "turn-by-turn play, whose numbers the docs quote)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder; never the run's own (default: RUN/evaluation)")
    parser.add_argument("--force", action="store_true",
                        help="replace the episodes.csv of an earlier evaluation (and the --gif and --html files)")
    parser.add_argument("--gif", type=Path, default=None, metavar="PATH",
                        help="also write the first episode as an animated GIF: one frame per cycle, robots "
                             "labelled by index, blocked moves outlined in red (needs Pillow)")
    parser.add_argument("--html", type=Path, default=None, metavar="PATH",
                        help="also write the first episode as one self-contained HTML page: play, pause, step, "
                             "scrub, each robot's return and collisions")
    parser.set_defaults(func=evaluate)
