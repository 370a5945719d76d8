"""The options the commands share: the learners' config fields, the run options of reproduce and sweep.

Every field of every registered learner's config is a ``train`` option
(:func:`add_config_options`), one argument group per learner, its help the
field's documentation (:func:`field_docs`), its type
and choices its annotation: nothing is written twice. ``reproduce`` and
``sweep`` share :func:`add_run_options` and :func:`check_run_options`.
"""

from __future__ import annotations

import argparse
import dataclasses
import textwrap

from warehouse_env.config import OBSERVATION_MODES, WarehouseConfig
from warehouse_env.validation import check_int, choices, doc_of, field_hints, parse_bool

CONFIG_FILE = "config.json"
"""The run's settings, in every run folder that ``train`` writes."""
LOG_FILE = "episodes.csv"
"""The run's episode log, in every run folder that ``train`` writes."""

DEFAULT_SEEDS = 2
"""Seeds per case by default, few enough for the default run to take minutes on 2 cores (the
measured CPU times are in docs/results.md)."""


def parse_int_list(text: str, name: str) -> list[int]:
    """``"1,2,5"`` as ``[1, 2, 5]``, or a clear error naming ``name``."""
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise ValueError(f"--{name} takes comma-separated integers such as 1,2,5; got {text!r}") from None
    if not values:
        raise ValueError(f"--{name} is empty: give at least one value, such as 1,2,5")
    if len(set(values)) != len(values):
        raise ValueError(f"--{name} lists a value twice: {text!r}")
    return values


def field_docs(config_cls) -> dict[str, str]:
    """The documentation of each field of a config dataclass: its :func:`setting` metadata."""
    return {f.name: doc_of(f) for f in dataclasses.fields(config_cls)}


def _bool_option(text: str) -> bool:
    try:
        return parse_bool(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _learner_configs() -> dict[str, type]:
    """The config class of every registered learner whose extras are installed, by name."""
    from warehouse_rl.experiments.registry import ALGORITHMS

    configs = {}
    for name in ALGORITHMS:
        try:
            configs[name] = ALGORITHMS[name].Config
        except ImportError:
            continue
    return configs


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """One argument group per learner with an option per config field (``dest`` ``opt_<field>``).

    A field that several learners share (``--alpha``) is in the group of the
    first; its help lists the default of each learner that has it.
    """
    configs = _learner_configs()
    defaults: dict[str, dict] = {}
    for algorithm, config in configs.items():
        for f in dataclasses.fields(config):
            defaults.setdefault(f.name, {})[algorithm] = f.default
    added: set[str] = set()
    for algorithm, config in configs.items():
        fields = dataclasses.fields(config)
        shared = [f"--{f.name.replace('_', '-')}" for f in fields if f.name in added]
        note = (f"; also {', '.join(shared)} (above)" if shared else
                "; left out, each takes the --preset's value (the defaults shown are the report's, i.e. "
                "--preset paper)")
        group = parser.add_argument_group(f"{algorithm} options",
                                          textwrap.fill(f"fields of {config.__name__}{note}", 78))
        docs, hints = field_docs(config), field_hints(config)
        for f in fields:
            if f.name in added:
                continue
            added.add(f.name)
            kwargs: dict = {"default": None, "dest": f"opt_{f.name}"}
            options = choices(hints[f.name])
            if options is not None:
                kwargs["choices"] = options
            elif isinstance(f.default, bool):
                kwargs.update(type=_bool_option, metavar="{true,false}")
            else:
                kwargs.update(type=type(f.default), metavar=type(f.default).__name__.upper())
            where = ", ".join(f"{name}: {value}" for name, value in defaults[f.name].items())
            doc = docs.get(f.name, "").replace("%", "%%")
            group.add_argument(f"--{f.name.replace('_', '-')}", help=f"{doc} [{where}]", **kwargs)


def config_overrides(args: argparse.Namespace) -> dict:
    """The config fields given on the command line (those of :func:`add_config_options`)."""
    return {k[4:]: v for k, v in vars(args).items() if k.startswith("opt_") and v is not None}


def add_run_options(parser: argparse.ArgumentParser, *, seeds: int | None, out: str, several: bool = False) -> None:
    """The options ``reproduce`` and ``sweep`` share: seeds, preset, budget, window, env, processes, output.

    ``several``: ``--preset`` takes a comma-separated list.
    """
    from warehouse_rl.experiments.presets import PRESETS, observation_defaults, preset_help

    seeds_help = (f"seeds per run setting (default: {DEFAULT_SEEDS}; with several presets, those of "
                  "MAIN_JOB_SEEDS)" if seeds is None else "seeds per run setting (default: %(default)s)")
    parser.add_argument("--seeds", type=int, default=seeds, help=seeds_help)
    parser.add_argument("--seed", type=int, default=0, help="first seed; runs use seed, seed+1, ... (default: 0)")
    if several:
        parser.add_argument("--preset", default="paper",
                            help=preset_help() + "; several, comma-separated, run side by side (default: %(default)s)")
    else:
        parser.add_argument("--preset", choices=tuple(PRESETS), default="paper",
                            help=preset_help() + " (default: %(default)s)")
    parser.add_argument("--episodes", type=int, default=1000, help="training episodes per run (default: %(default)s)")
    parser.add_argument("--window", type=int, default=100,
                        help="episodes at the end of each run averaged (default: %(default)s)")
    parser.add_argument("--max-cycles", type=int, default=WarehouseConfig().max_cycles,
                        help="cycles after which an episode is truncated (default: %(default)s)")
    parser.add_argument("--observation", choices=OBSERVATION_MODES, default=None,
                        help="what each robot sees: paper, the report's 0/1/2/3 grid; channels, one-hot planes "
                             f"(see warehouse-rl train --help) (default: {observation_defaults()})")
    parser.add_argument("--jobs", type=int, default=2, help="parallel processes (default: %(default)s)")
    parser.add_argument("--out", default=out, help="output folder (default: %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--resume", action="store_true",
                        help="continue an earlier call with the same --out and settings: finished runs are kept, "
                             "unfinished ones go on from their last checkpoint")
    parser.add_argument("--force", action="store_true",
                        help="replace the runs, tables and figures an earlier call left in --out")


def check_run_options(args: argparse.Namespace) -> None:
    """Clear errors for bad shared options, before anything runs."""
    for name in ("seeds", "episodes", "window"):
        check_int(f"--{name}", getattr(args, name), minimum=1)
    check_int("--seed", args.seed, minimum=0)
    check_int("--jobs", args.jobs, minimum=1)
