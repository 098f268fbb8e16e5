"""A training script's command line: the options, ``--set`` overrides and ``--resume``
turned into a :class:`~.config.Config`, and the exit statuses (never a traceback)."""

from __future__ import annotations

import argparse
import json
import os
import sys

from .checkpoints import check_new_run_dir, check_resumable
from .config import Config, override, parse_text, read_json
from .envs import hide_no_display_warning, quiet_torchrl
from .loop import train

__all__ = ["make_parser", "make_config", "main", "cli_main", "train_or_print"]


def _parse_set(item: str) -> tuple[str, object]:
    """``--set section.key=value`` -> (key, value converted by the field's type)."""
    key, sep, text = item.partition("=")
    if not sep or not key:
        raise ValueError(f"--set {item!r}; expected KEY=VALUE, e.g. optim.tau=0.005")
    return key, parse_text(key.strip(), text)


def make_parser(algorithm: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=f"{algorithm.upper()} on usv_auv/data_collection. Defaults: the config "
                    "dataclasses of training/config.py (paper Table II); "
                    "--print-config shows them as JSON.")
    p.add_argument("--config", metavar="FILE",
                   help="optional JSON file of config values to change (any subset of the "
                        "sections, e.g. {\"optim\": {\"tau\": 0.005}}); the command-line "
                        "options and --set apply on top of it")
    p.add_argument("--print-config", action="store_true",
                   help="print the resulting config as JSON and exit (a template for --config)")
    p.add_argument("--n-auvs", type=int, help="number of AUVs (env.n_auvs)")
    p.add_argument("--sea", help="sea preset (env.sea)")
    p.add_argument("--planner", help="USV planner (env.usv_planner)")
    p.add_argument("--episodes", type=int, help="training episodes (collector.total_episodes)")
    p.add_argument("--frames", type=int, help="total environment steps (collector.total_frames)")
    p.add_argument("--steps-per-episode", type=int, help="env.episode_steps")
    p.add_argument("--learning-starts", type=int, help="collector.init_random_frames")
    p.add_argument("--seed", type=int, help="collector.seed")
    p.add_argument("--output-dir", help="logger.output_dir")
    p.add_argument("--resume", metavar="DIR", help="resume the run in DIR from its last.pt")
    p.add_argument("--force", action="store_true",
                   help="start a new run even if --output-dir holds one (replaces its files)")
    p.add_argument("--sync", action="store_true", help="collect in-process (no second process)")
    p.add_argument("--checkpoint-every", type=int, help="logger.checkpoint_every_episodes")
    p.add_argument("--validate-every", type=int, help="logger.validation_every_episodes")
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any config key, converted by the field's type: --set env.sea=ideal, "
                        "--set network.shared=true, --set optim.actor_lr=1e-4; lists and "
                        "dicts in JSON: --set 'network.actor_hidden=[256, 256]'")
    return p


def make_config(algorithm: str, argv=None) -> tuple[Config, argparse.Namespace]:
    """The run's config: the dataclasses' defaults (:meth:`Config.defaults`), then the
    ``--config`` file if any, then the options and ``--set``; on ``--resume`` the run's own
    saved config instead of the defaults and the file (the options other than the budget are
    ignored then). All changes are applied at once, so that their order does not matter, and
    the result is validated as a whole.

    Raises:
        ValueError, TypeError: a bad option or config value (the message names it).
        FileNotFoundError: a missing ``--config`` or ``--resume`` run.
        FileExistsError: ``--output-dir`` holds a run and neither ``--resume`` nor
            ``--force`` was given.
    """
    args = make_parser(algorithm).parse_args(argv)
    if args.resume:
        data = check_resumable(args.resume, algorithm)
        source = f"the run's config {os.path.join(args.resume, 'config.json')!r}"
    elif args.config:
        data = read_json(args.config, "--config")
        source = f"--config {args.config!r}"
        theirs = data.get("algorithm", algorithm) if isinstance(data, dict) else algorithm
        if theirs != algorithm:
            raise ValueError(f"--config {args.config!r} is a {theirs!r} config; this is "
                             f"{algorithm}.py (remove its \"algorithm\" or run "
                             f"python -m training.{theirs})")
    else:
        data, source = {}, "the defaults"
    if not isinstance(data, dict):
        raise TypeError(f"{source} = {data!r}; expected a JSON object")
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    over = {
        "env.n_auvs": args.n_auvs, "env.sea": args.sea, "env.usv_planner": args.planner,
        "collector.total_episodes": args.episodes, "collector.total_frames": args.frames,
        "env.episode_steps": args.steps_per_episode,
        "collector.init_random_frames": args.learning_starts, "collector.seed": args.seed,
        "logger.output_dir": args.output_dir,
        "logger.checkpoint_every_episodes": args.checkpoint_every,
        "logger.validation_every_episodes": args.validate_every,
    }
    if args.resume:  # a resumed run keeps its environment and seed; the budget may grow
        over = {k: v for k, v in over.items() if k.startswith("collector.total")}
        over["logger.output_dir"] = args.resume
    for item in args.set:
        key, value = _parse_set(item)
        over[key] = value
    if args.sync:
        over["collector.async_collection"] = False
    if args.no_progress:
        over["logger.progress_bar"] = False
    for key, value in over.items():
        if value is not None:
            section, _, name = key.partition(".")
            if not isinstance(data.setdefault(section, {}), dict):
                raise TypeError(f"{section} = {data[section]!r} in {source}; expected a JSON "
                                "object")
            data[section][name] = value
    cfg = override(Config.defaults(algorithm), data, source)
    if not args.resume and not args.print_config:
        check_new_run_dir(cfg.logger.output_dir, args.force)
    return cfg, args


def train_or_print(cfg: Config, args: argparse.Namespace, learner_factory) -> dict | None:
    """Trains (the summary dict), or with ``--print-config`` prints the config as JSON."""
    if args.print_config:
        print(json.dumps(cfg.to_dict(), indent=2))
        return None
    return train(cfg, args, learner_factory)


def main(algorithm: str, learner_factory, argv=None) -> dict | None:
    """A script's ``main(argv)`` (``usvauv-mj train`` calls it): errors propagate."""
    cfg, args = make_config(algorithm, argv)
    return train_or_print(cfg, args, learner_factory)


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def cli_main(algorithm: str, learner_factory, argv=None) -> int:
    """A training script's command line: every failure is a one-line message and an exit
    status (2 bad input, 1 a failure while training, 130 interrupted), never a traceback
    (``USVAUV_MJ_DEBUG=1`` shows it).

    Returns:
        The exit status (0: trained; the summary is in ``summary.json``).
    """
    import signal

    hide_no_display_warning()
    quiet_torchrl()
    prog = f"{algorithm}.py"
    try:  # SIGTERM (a scheduler's stop) ends the run like Ctrl-C: the worker is shut down
        signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:  # not the main thread
        pass
    try:
        cfg, args = make_config(algorithm, argv)
    except (ValueError, TypeError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    try:
        train_or_print(cfg, args, learner_factory)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; continue with --resume {cfg.logger.output_dir} (from the "
              "last checkpoint)", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI boundary
        if os.environ.get("USVAUV_MJ_DEBUG"):
            raise
        kind = "" if isinstance(exc, OSError | RuntimeError) else f"{type(exc).__name__}: "
        print(f"{prog}: error: {kind}{exc}", file=sys.stderr)
        return 1
    return 0
