"""A training script's command line: the options, ``--set`` overrides and ``--resume``
turned into a :class:`~.config.Config`, and the exit statuses (never a traceback)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys

from .checkpoints import check_new_run_dir, check_resumable
from .config import CONFIG_DIR, Config, coerce, merge, read_json
from .envs import hide_no_display_warning, quiet_torchrl
from .loop import train

__all__ = ["make_parser", "make_config", "cli_main"]


def _parse_set(item: str) -> tuple[str, object]:
    key, sep, value = item.partition("=")
    if not sep or not key:
        raise ValueError(f"--set {item!r}; expected KEY=VALUE, e.g. optim.tau=0.005")
    if value[:1] in "[{0123456789-tfn" or value[:1] == '"':
        try:
            return key, json.loads(value)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--set {item!r}: the value is not valid JSON ({exc})") from None
    return key, value


def make_parser(algorithm: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=f"{algorithm.upper()} on usv_auv/data_collection")
    p.add_argument("--config", default=os.path.join(CONFIG_DIR, f"{algorithm}.json"),
                   help="JSON config (defaults: paper Table II)")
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
                   help="any config key, e.g. --set optim.tau=0.005 (JSON value)")
    return p


def make_config(algorithm: str, argv=None) -> tuple[Config, argparse.Namespace]:
    """The run's config: the JSON file, then the command line; on ``--resume`` the run's own
    saved config (command-line overrides other than the budget are ignored then).

    Raises:
        ValueError, TypeError: a bad option or config value (the message names it).
        FileNotFoundError: a missing ``--config`` or ``--resume`` run.
        FileExistsError: ``--output-dir`` holds a run and neither ``--resume`` nor
            ``--force`` was given.
    """
    args = make_parser(algorithm).parse_args(argv)
    cfg = Config(algorithm=algorithm)
    if args.resume:
        merge(cfg, check_resumable(args.resume, algorithm))
        cfg.logger.output_dir = args.resume
    else:
        merge(cfg, read_json(args.config, "--config"))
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
    for item in args.set:
        key, value = _parse_set(item)
        over[key] = value
    for key, value in over.items():
        if value is None:
            continue
        head, _, leaf = key.rpartition(".")
        obj = cfg
        for part in filter(None, head.split(".")):
            obj = getattr(obj, part, None)
            if not dataclasses.is_dataclass(obj):
                raise ValueError(f"unknown config key {key!r}")
        if not hasattr(obj, leaf) or dataclasses.is_dataclass(getattr(obj, leaf)) or (
                leaf.startswith("_")):
            raise ValueError(f"unknown config key {key!r}")
        setattr(obj, leaf, coerce(key, getattr(obj, leaf), value))
    if args.sync:
        cfg.collector.async_collection = False
    if args.no_progress:
        cfg.logger.progress_bar = False
    cfg.validate()
    if not args.resume:
        check_new_run_dir(cfg.logger.output_dir, args.force)
    return cfg, args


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
        train(cfg, args, learner_factory)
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
