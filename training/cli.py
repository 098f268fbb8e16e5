"""A training script's command line: the options, ``--set`` overrides and ``--resume``
turned into a :class:`~.config.Config`, the run folder's lock, and the exit statuses (never a
traceback).

One writer per run folder: a run holds an ``flock`` on ``.usvauv-mj.lock`` in its folder
(:class:`usvauv_mj.safeio.FolderLock`) from before its first write to its end, so a second
``train``, ``train --resume`` or ``evaluate --out`` into the same folder is refused with the
holder's pid, host and command. ``--force`` replaces the whole run (:func:`~.checkpoints.
clear_run`: every file a run writes, and nothing else). ``--resume`` continues the run with
its own configuration: an option or ``--set`` that would change it is refused, naming what
differs, except the budget (``--episodes``, ``--frames``), the checkpoint interval and how
the run reports (``--logger``, ``--eval-video``), which are recorded in its ``config.json``
and announced; ``--allow-changes`` branches the run with
other values (recorded and announced the same way, and listed under ``_changed_on_resume``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from usvauv_mj.safeio import FolderLock

from .checkpoints import check_new_run_dir, check_resumable, clear_run
from .config import Config, override, parse_text, read_json
from .envs import hide_no_display_warning, quiet_torchrl
from .log_backends import add_logging_options, check_backends_installed, logging_overrides
from .loop import train

__all__ = ["make_parser", "make_config", "main", "cli_main", "train_or_print", "start_run",
           "RESUME_MAY_CHANGE"]

RESUME_MAY_CHANGE = ("collector.total_episodes", "collector.total_frames",
                     "logger.checkpoint_every_episodes", "logger.progress_bar",
                     "logger.tensorboard", "logger.backends", "logger.eval_video",
                     "logger.eval_video_frame_rate_hz", "logger.eval_video_steps",
                     "logger.eval_video_camera", "logger.eval_video_size")
"""What ``--resume`` may change in a run's config: its budget and how it reports (the
loggers, the evaluation video), not what it computes (the progress bar is not recorded; the
others are, in ``config.json``)."""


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
                   help="start a new run even if --output-dir holds one (removes every file "
                        "of that run, and nothing else)")
    p.add_argument("--allow-changes", action="store_true",
                   help="with --resume: continue the run with the values of the options, "
                        "--set and --config that differ from its own (a branch of the run; "
                        "the new values are written into its config.json and announced); "
                        "without it a resume refuses any change but the budget and how the "
                        "run reports (--logger, --eval-video)")
    p.add_argument("--sync", action="store_true", help="collect in-process (no second process)")
    p.add_argument("--checkpoint-every", type=int, help="logger.checkpoint_every_episodes")
    p.add_argument("--validate-every", type=int, help="logger.validation_every_episodes")
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    add_logging_options(p)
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
    file_data = _config_file(args, algorithm)
    saved = None
    if args.resume:
        saved, source = _resumed_config(args, algorithm)
        data = _merge(saved, file_data, source)
    elif args.config:
        data, source = file_data, f"--config {args.config!r}"
    else:
        data, source = {}, "the defaults"
    data = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for key, value in _option_overrides(args).items():
        if value is not None:
            section, _, name = key.partition(".")
            if not isinstance(data.setdefault(section, {}), dict):
                raise TypeError(f"{section} = {data[section]!r} in {source}; expected a JSON "
                                "object")
            data[section][name] = value
    cfg = override(Config.defaults(algorithm), data, source)
    args.resume_changes = []
    if args.resume:
        args.resume_changes = _resume_changes(args, algorithm, saved, cfg, source)
    elif args.allow_changes:
        raise ValueError("--allow-changes is an option of --resume (a new run takes any "
                         "value)")
    elif not args.print_config:
        if os.path.isdir(cfg.logger.output_dir):
            _refuse_if_busy(cfg.logger.output_dir)
        check_new_run_dir(cfg.logger.output_dir, args.force)
    if not args.print_config:
        check_backends_installed(cfg)  # before the run folder is touched
    return cfg, args


def _config_file(args: argparse.Namespace, algorithm: str) -> dict:
    """The ``--config`` file's object (``{}`` without one).

    Raises:
        ValueError: a config of another algorithm.
        TypeError: not a JSON object.
    """
    if not args.config:
        return {}
    file_data = read_json(args.config, "--config")
    theirs = (file_data.get("algorithm", algorithm) if isinstance(file_data, dict)
              else algorithm)
    if theirs != algorithm:
        raise ValueError(f"--config {args.config!r} is a {theirs!r} config; this is "
                         f"{algorithm}.py (remove its \"algorithm\" or run "
                         f"python -m training.{theirs})")
    if not isinstance(file_data, dict):
        raise TypeError(f"--config {args.config!r} = {file_data!r}; expected a JSON "
                        "object")
    return file_data


def _resumed_config(args: argparse.Namespace, algorithm: str) -> tuple[dict, str]:
    """The saved config of the ``--resume`` run and where it came from, after the checks
    that the run can be resumed by this command.

    Raises:
        FileNotFoundError: no such run folder.
        ValueError: ``--force`` or another ``--output-dir`` with it, another algorithm's run.
        TypeError: a saved config that is not a JSON object.
        FolderBusyError: another process writes the run.
    """
    if not os.path.isdir(args.resume):
        raise FileNotFoundError(f"--resume {args.resume!r}: no such run folder")
    if args.force:
        raise ValueError(f"--resume {args.resume} and --force: expected one (--resume "
                         "continues the run, --force replaces it with a new one)")
    if args.output_dir is not None and os.path.abspath(args.output_dir) != \
            os.path.abspath(args.resume):
        raise ValueError(f"--output-dir {args.output_dir} with --resume {args.resume}: a "
                         "resumed run writes into its own folder; leave out --output-dir")
    _refuse_if_busy(args.resume)
    saved = check_resumable(args.resume, algorithm)
    source = f"the run's config {os.path.join(args.resume, 'config.json')!r}"
    if not isinstance(saved, dict):
        raise TypeError(f"{source} = {saved!r}; expected a JSON object")
    return saved, source


def _option_overrides(args: argparse.Namespace) -> dict:
    """``section.key -> value`` of the command-line options and ``--set`` (None: not given;
    on ``--resume``, the run's own folder as ``logger.output_dir``)."""
    over = {
        "env.n_auvs": args.n_auvs, "env.sea": args.sea, "env.usv_planner": args.planner,
        "collector.total_episodes": args.episodes, "collector.total_frames": args.frames,
        "env.episode_steps": args.steps_per_episode,
        "collector.init_random_frames": args.learning_starts, "collector.seed": args.seed,
        "logger.output_dir": args.output_dir,
        "logger.checkpoint_every_episodes": args.checkpoint_every,
        "logger.validation_every_episodes": args.validate_every,
    }
    over.update(logging_overrides(args))
    if args.resume:  # the run's own folder; any other change is checked below
        over["logger.output_dir"] = args.resume
    for item in args.set:
        key, value = _parse_set(item)
        over[key] = value
    if args.sync:
        over["collector.async_collection"] = False
    if args.no_progress:
        over["logger.progress_bar"] = False
    return over


def _resume_changes(args: argparse.Namespace, algorithm: str, saved: dict, cfg: Config,
                    source: str) -> list[tuple]:
    """What ``cfg`` changes in the resumed run's config (but its folder and the progress
    bar): ``(key, in the run, asked)``.

    Raises:
        ValueError: a change a resume may not make, without ``--allow-changes``.
    """
    run = override(Config.defaults(algorithm), saved, source)
    # the folder it is in now (a run folder may have been moved or copied)
    changes = [c for c in _differences(run, cfg) if c[0] != "logger.output_dir"]
    refused = [c for c in changes if c[0] not in RESUME_MAY_CHANGE]
    if refused and not args.allow_changes:
        raise ValueError(
            f"--resume {args.resume}: the run was made with other values: "
            + "; ".join(f"{k} = {a!r} in the run, {b!r} asked" for k, a, b in refused)
            + ". A resumed run keeps its configuration (only --episodes, --frames, "
            "--checkpoint-every, --logger and --eval-video may change): start a new run "
            "(another --output-dir), "
            "or branch this one with --allow-changes")
    return [c for c in changes if c[0] != "logger.progress_bar"]


def _merge(saved: dict, over: dict, source: str) -> dict:
    """``saved`` with the sections of ``over`` (a ``--config`` file) merged into it."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in saved.items()}
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k].update(v)
        else:
            out[k] = v
    return out


def _differences(a: Config, b: Config) -> list[tuple[str, object, object]]:
    """``(section.key, value in a, value in b)`` for every config key that differs."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for section, va in da.items():
        vb = db.get(section)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += [(f"{section}.{k}", va[k], vb.get(k)) for k in va if va[k] != vb.get(k)]
        elif va != vb:
            out.append((section, va, vb))
    return out


def _refuse_if_busy(folder: str) -> None:
    """Raises :class:`FolderBusyError` (naming the holder) if a process writes ``folder``;
    otherwise the later checks would describe a run in progress as a finished one."""
    FolderLock(folder, "a check").acquire().release()


def start_run(cfg: Config, args: argparse.Namespace, prog: str) -> FolderLock:
    """Takes the run folder's lock, then (under it) checks the folder again and prepares
    it: ``--force`` removes the previous run's files, ``--resume`` records a new budget in
    ``config.json``. The caller releases the lock when the run ends.

    Raises:
        FolderBusyError: another process writes the folder (named).
        FileExistsError, FileNotFoundError, ValueError: as :func:`make_config`'s checks.
    """
    from usvauv_mj.safeio import atomic_write_text

    folder = cfg.logger.output_dir
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise NotADirectoryError(f"--output-dir {folder!r} is a file, not a folder")
    lock = FolderLock(folder, f"{prog} ({'--resume' if args.resume else 'a new run'})")
    lock.acquire()
    try:
        if args.resume:
            saved = check_resumable(args.resume, cfg.algorithm)  # still there, under the lock
            if args.resume_changes:
                for key, _, value in args.resume_changes:
                    section, _, name = key.partition(".")
                    saved.setdefault(section, {})[name] = value
                branched = [c for c in args.resume_changes if c[0] not in RESUME_MAY_CHANGE]
                if branched:  # the history of a branched run, as a comment key
                    history = saved.get("_changed_on_resume")
                    saved["_changed_on_resume"] = (
                        history if isinstance(history, list) else []) + [
                        f"{k}: {a!r} -> {b!r}" for k, a, b in branched]
                atomic_write_text(os.path.join(folder, "config.json"),
                                  json.dumps(saved, indent=2))
                print(f"{prog}: --resume {folder}: " + ", ".join(
                    f"{k} {a} -> {b}" for k, a, b in args.resume_changes)
                    + " (recorded in its config.json)", file=sys.stderr)
        else:
            check_new_run_dir(folder, args.force)
            if args.force:
                removed = clear_run(folder)
                if removed:
                    print(f"{prog}: --force: removed the previous run's {len(removed)} "
                          f"file(s) from {folder}", file=sys.stderr)
    except BaseException:
        lock.release()
        raise
    return lock


def train_or_print(cfg: Config, args: argparse.Namespace, learner_factory) -> dict | None:
    """Trains (the summary dict), or with ``--print-config`` prints the config as JSON."""
    if args.print_config:
        print(json.dumps(cfg.to_dict(), indent=2))
        return None
    return train(cfg, args, learner_factory)


def main(algorithm: str, learner_factory, argv=None) -> dict | None:
    """A script's ``main(argv)`` (``usvauv-mj train`` calls it): errors propagate; the run
    folder is locked while it trains."""
    cfg, args = make_config(algorithm, argv)
    if args.print_config:
        return train_or_print(cfg, args, learner_factory)
    lock = start_run(cfg, args, f"usvauv-mj train {algorithm}")
    try:
        return train(cfg, args, learner_factory)
    finally:
        lock.release()


def cli_main(algorithm: str, learner_factory, argv=None) -> int:
    """A training script's command line: every failure is a one-line message and an exit
    status (2 bad input or a checkpoint that cannot be read or written, 1 another failure
    while training, 130 Ctrl-C, 143 SIGTERM), never a traceback (``USVAUV_MJ_DEBUG=1``
    shows it). SIGTERM (a scheduler's stop) ends the run like Ctrl-C: the collector is shut
    down, the log closed, the last checkpoint kept.

    Returns:
        The exit status (0: trained; the summary is in ``summary.json``).
    """
    from usvauv_mj import interrupts

    hide_no_display_warning()
    quiet_torchrl()
    with interrupts.handled():
        return _cli_main(algorithm, learner_factory, argv, f"{algorithm}.py", interrupts)


def _cli_main(algorithm: str, learner_factory, argv, prog: str, interrupts) -> int:
    lock = None
    try:
        cfg, args = make_config(algorithm, argv)
        if not args.print_config:
            lock = start_run(cfg, args, prog)
    except KeyboardInterrupt as exc:
        print(f"{prog}: {interrupts.name(exc)}", file=sys.stderr)
        return interrupts.status(exc)
    except (ValueError, TypeError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    try:
        summary = train_or_print(cfg, args, learner_factory)
    except KeyboardInterrupt as exc:
        print(f"{prog}: {interrupts.name(exc)}; continue with --resume "
              f"{cfg.logger.output_dir} (from the last checkpoint)", file=sys.stderr)
        return interrupts.status(exc)
    except (ValueError, TypeError, OSError) as exc:  # a checkpoint that does not fit, a disk
        if os.environ.get("USVAUV_MJ_DEBUG"):
            raise
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - the CLI boundary
        if os.environ.get("USVAUV_MJ_DEBUG"):
            raise
        kind = "" if isinstance(exc, RuntimeError) else f"{type(exc).__name__}: "
        print(f"{prog}: error: {kind}{exc}", file=sys.stderr)
        return 1
    finally:
        if lock is not None:
            lock.release()
    if isinstance(summary, dict) and summary.get("outputs"):
        print(summary["outputs"])  # the last line: where the outputs went
    return 0
