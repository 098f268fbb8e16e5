"""The ``usvauv-mj`` command line."""

from __future__ import annotations

import argparse
import os
import sys

from usvauv_mj import hide_no_display_warning, interrupts
from usvauv_mj.apps.command import CommandUnavailable, run_command
from usvauv_mj.apps.training_scripts import ALGORITHMS

__all__ = ["main"]

hide_no_display_warning()


def _int_in(lo: int, hi: int):
    from usvauv_mj.safeio import arg_int

    return arg_int(lo, hi)


def _cmd_demo(args: argparse.Namespace) -> int:
    """A short simulation that prints the vehicles' state."""
    import numpy as np

    from usvauv_mj.scene import SceneConfig
    from usvauv_mj.sim import Simulation

    sim = Simulation(SceneConfig(n_auvs=args.n_auvs), sea=_make_sea(args.sea))
    sim.reset(np.random.RandomState(args.seed))
    rng = np.random.RandomState(args.seed)
    lo, hi = sim.model.actuator_ctrlrange.T
    print(f"{'t (s)':>6} {'body':>5} {'x (m)':>8} {'y (m)':>8} {'z (m)':>8} {'speed (m/s)':>11}")
    for step in range(int(args.seconds)):
        ctrl = rng.uniform(lo, hi) * 0.2
        sim.advance(1.0, ctrl=ctrl)
        if (step + 1) % max(1, int(args.seconds) // 5) == 0:
            for name, bid in sim.hydro.body_ids.items():
                a = sim.hydro.dof_adr[name]
                x, y, z = sim.data.xpos[bid]
                speed = np.linalg.norm(sim.data.qvel[a : a + 3])
                print(f"{sim.data.time:6.1f} {name:>5} {x:8.2f} {y:8.2f} {z:8.2f} {speed:11.3f}")
    return 0


def _make_sea(name: str):
    try:
        from usvauv_mj.hydro.seas import make_sea
    except ImportError:  # pragma: no cover - sea fields not installed
        from usvauv_mj.hydro.ocean import StillWater

        if name != "ideal":
            raise SystemExit(f"sea preset {name!r} needs usvauv_mj.hydro.seas") from None
        return StillWater()
    return make_sea(name)


def _cmd_bench(args: argparse.Namespace) -> int:
    from usvauv_mj.apps.bench import BENCHES as registry

    fn = registry.get(args.what)
    if fn is None:
        raise SystemExit(f"unknown benchmark {args.what!r}; known: {', '.join(registry)}")
    fn()
    return 0


BENCHES = {  # the keys of usvauv_mj.apps.bench.BENCHES, with what each measures
    "physics": "native hydro vs bare MuJoCo vs the NumPy reference (steps/s)",
    "sea": "advancing the sea fields vs the physics of one control step",
    "control": "autopilots in the loop vs fixed thrusts",
    "planner": "one FIM optimisation, the native DE kernel vs scipy's differential_evolution",
    "ping": "one USBL ping with navigation sensors and EKF, compiled vs its NumPy oracle",
    "env": "a full environment step vs its bare physics",
    "run": "usvauv-mj run's default episode with its log and figures vs the same stepped bare",
    "train": "TD3 training throughput and the paper protocol's projected wall time",
    "log": "an episode with vs without MCAP logging",
    "render": "frames rendered from the render twin vs the physics they show (needs MUJOCO_GL)",
    "vec": "environments in their own processes (gymnasium.make_vec) vs one alone",
}


# commands that run the compiled kernels (train/evaluate build them once their imports work)
_NEEDS_KERNELS = ("demo", "sea", "control-demo", "bench")  # run: once its options are valid


def _training(name: str):
    from usvauv_mj.apps.training_scripts import load_script

    return load_script(name)


def _cmd_train(args: argparse.Namespace) -> int:
    """``usvauv-mj train {td3,ddpg,sac} [options]``: the training scripts of ``training/``."""
    from usvauv_mj.apps.training_scripts import train

    return train(args.algorithm, args.options)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    """``usvauv-mj evaluate [options]``: ``python -m training.evaluate``."""
    from usvauv_mj.apps.training_scripts import evaluate

    return evaluate(args.options)


def _cmd_experiment(args: argparse.Namespace) -> int:
    """``usvauv-mj experiment NAME``: one of the paper's artefacts as a Ray grid."""
    from usvauv_mj.apps import experiments

    budget = experiments.parse_budget(args.budget)
    seeds = experiments.parse_seeds(args.seeds)
    if args.list or args.name is None:
        if args.name is not None:
            experiments.resolve(args.name)  # an unknown name is still an error
        print(experiments.list_specs(budget, seeds, args.cpus, args.episodes, args.records,
                                     args.policy))
        return 0
    specs = experiments.resolve(args.name)
    common = dict(out=args.out, trials_dir=args.trials_dir, force=args.force,
                  records_dir=args.records, policy=args.policy, eval_episodes=args.episodes)
    if args.report:  # nothing runs: neither Ray nor the training stack is needed
        return _experiment_summary(args, budget, seeds, experiments.run_experiment(
            args.name, budget, seeds, report_only=True, **common))
    if args.cpus is not None and (args.address or os.environ.get("RAY_ADDRESS")):
        raise ValueError(f"--cpus {args.cpus} sizes the local Ray; with --address (or "
                         "RAY_ADDRESS) the cluster's own CPUs are used: expected one of the two")
    try:
        import ray  # noqa: F401 - fail with what to install before anything is planned
    except ModuleNotFoundError:
        raise CommandUnavailable("ray is not installed: pip install 'usvauv_mj[experiments]' "
                             "(ray[default] 2.60)") from None
    import importlib.util

    if any(s.kind == "training" for s in specs):
        _training("evaluate")  # the training scripts, and torch (not imported here)
        if importlib.util.find_spec("torch") is None:
            from usvauv_mj.apps.training_scripts import TRAINING_EXTRAS_HINT

            raise CommandUnavailable(f"torch is not installed: {TRAINING_EXTRAS_HINT}")
    from usvauv_mj.apps.native_build import ensure_built

    ensure_built()
    result = experiments.run_experiment(args.name, budget, seeds, address=args.address,
                                        num_cpus=args.cpus, **common)
    return _experiment_summary(args, budget, seeds, result)


def _experiment_summary(args: argparse.Namespace, budget, seeds, result) -> int:
    """What ``experiment`` did, its files and its failures; the exit status."""
    done = {}
    for action in result.actions.values():
        done[action] = done.get(action, 0) + 1
    if done:
        from usvauv_mj.apps import experiments

        kinds = {s.kind for s in experiments.resolve(args.name)}
        what = (f"{budget.describe()}; seeds {', '.join(map(str, seeds))}"
                if "training" in kinds else "evaluation only (--seeds does not apply)")
        print(f"experiment {args.name}: {what}; trials and rows "
              f"{', '.join(f'{v} {k}' for k, v in sorted(done.items()))}; "
              f"{result.wall_s:.0f} s")
    else:
        print(f"experiment {args.name}: no training (no budget or seeds apply); "
              f"{result.wall_s:.0f} s")
    for name, files in result.outputs.items():
        print(f"wrote {name}: {', '.join(str(f) for f in files)}")
    folders = list(dict.fromkeys(str(f.parent) for fs in result.outputs.values() for f in fs))
    if folders:  # the last line: where the outputs went
        print(f"outputs in {', '.join(folders)}")
    for f in result.failures:
        print(f"usvauv-mj experiment: error: {f}", file=sys.stderr)
    return 1 if result.failures else 0


def _cmd_run(args: argparse.Namespace) -> int:
    """The main job: episodes of the full system, logged to MCAP, with table and figures."""
    from usvauv_mj.apps.native_build import ensure_built
    from usvauv_mj.apps.runner import RunConfig, RunInterrupted, run

    cfg = RunConfig(n_auvs=args.n_auvs, sea=args.sea, planner=args.planner,
                    criterion=args.criterion, nit=args.nit, policy=args.policy,
                    episodes=args.episodes, seed=args.seed, steps=args.steps, out_dir=args.out,
                    physics_log=args.physics_log, figures=not args.no_figures,
                    progress=not args.no_progress, video=args.video, video_camera=args.camera,
                    video_fps=args.fps, video_frame_rate_hz=args.frame_rate,
                    video_size=args.video_size)
    ensure_built()  # after the options are checked: a bad one fails at once
    try:
        result = run(cfg)
    except RunInterrupted as exc:
        r = exc.result
        if r.episodes:
            print(r.terminal_table)
        for note in r.notes:
            print(f"usvauv-mj run: warning: {note}", file=sys.stderr)
        print(f"usvauv-mj run: {interrupts.name(exc)}; wrote {r.run_dir}/ "
              f"({', '.join(f.name for f in r.files) or 'the unfinished log only'})",
              file=sys.stderr)
        return interrupts.status(exc)
    print(f"policy: {result.policy}")
    print(f"N = {cfg.n_auvs}, sea {cfg.sea}, planner {cfg.planner}, {cfg.episodes} episode(s) "
          f"of {cfg.steps} steps, seed {cfg.seed}")
    print(result.terminal_table)
    for note in result.notes:
        print(f"usvauv-mj run: warning: {note}", file=sys.stderr)
    print(f"wrote {result.run_dir}/ ({', '.join(f.name for f in result.files)}) "
          f"in {result.wall_s:.1f} s")
    return 0


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT in pixels, e.g. 640x480, got "
                                         f"{text!r}") from None
    if w < 16 or h < 16 or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"expected even sizes of at least 16 pixels, got {text!r}")
    return w, h


def _cmd_render(args: argparse.Namespace) -> int:
    """A still of an episode at simulated time T."""
    from usvauv_mj.apps.native_build import ensure_built
    from usvauv_mj.apps.still import StillConfig, render_still

    cfg = StillConfig(out=args.out, camera=args.camera, time_s=args.time, size=args.size,
                      n_auvs=args.n_auvs, sea=args.sea, planner=args.planner,
                      policy=args.policy, seed=args.seed, overlay=not args.no_overlay,
                      force=args.force)
    ensure_built()  # after the options are checked: a bad one fails at once
    path = render_still(cfg)
    print(f"wrote {path} ({cfg.camera}, t = {cfg.time_s:g} s)")
    return 0


def _cmd_analyze(args: argparse.Namespace) -> int:
    """Metrics table and figures from MCAP logs; errors are messages, never tracebacks."""
    from pathlib import Path

    try:
        from usvauv_mj.apps.analysis import analyze

        out = Path(args.out) if args.out else Path(args.logs[0]).parent / "analysis"
        report = analyze(args.logs, out, figures=not args.no_figures, force=args.force)
        for note in report.notes:
            print(f"usvauv-mj analyze: warning: {note}", file=sys.stderr)
        print(report.terminal_table)
        print(f"wrote {', '.join(str(f) for f in report.files)}")
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `| head`: the reader left; stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt as exc:
        print(f"usvauv-mj analyze: {interrupts.name(exc)}", file=sys.stderr)
        return interrupts.status(exc)
    except Exception as exc:  # noqa: BLE001 - the CLI boundary: a message, exit 2
        print(f"usvauv-mj analyze: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _cmd_log_repair(args: argparse.Namespace) -> int:
    """Rewrites a damaged or unfinished log into a complete one beside it."""
    from pathlib import Path

    from usvauv_mj.logging.reader import repair_log

    src = Path(args.log)
    dst = Path(args.out) if args.out else src.with_name(src.stem + ".repaired.mcap")
    res = repair_log(src, dst)
    state = "complete" if res["complete"] else "unfinished"
    print(f"{src} ({state}): copied {res['messages']} messages and {res['metadata']} metadata "
          f"records to {dst}" + (f"; the copy ended at: {res['problem']}" if res["problem"]
                                 else ""))
    return 0


def _cmd_control_demo(args: argparse.Namespace) -> int:
    from usvauv_mj.apps.control_demo import plot_control_demo, step_metrics

    out = plot_control_demo(args.out, duration_s=args.seconds, force=args.force)
    print("| step | overshoot | settling (2 %) |\n|---|---|---|")
    for name, over, settle in step_metrics(args.seconds):
        print(f"| {name} | {over:.1f} % | {settle:.1f} s |")
    print(f"wrote {out}")  # the last line: where the output went
    return 0


def _add_demo(sub) -> None:
    """Adds a short simulation of the vehicles."""
    p = sub.add_parser("demo", help="a short simulation that prints the vehicles' state")
    from usvauv_mj.hydro.seas import SEA_PRESETS

    p.add_argument("--n-auvs", type=_int_in(1, 4), default=2, metavar="N",
                   help="AUVs, 1..4 (default 2)")
    p.add_argument("--sea", default="ideal", choices=SEA_PRESETS,
                   help="sea preset (default ideal)")
    p.add_argument("--seconds", type=_int_in(1, 86_400), default=20,
                   help="simulated seconds (1..86400)")
    p.add_argument("--seed", type=_int_in(0, 2**32 - 1), default=0,
                   help="seed of the placement and thrusts")
    p.set_defaults(func=_cmd_demo)


def _add_figure_commands(sub) -> None:
    """Adds the figure commands: sea, fim-map, control-demo."""
    from usvauv_mj.apps.control_demo import MAX_DURATION_S
    from usvauv_mj.apps.fim_plot import add_fim_map_arguments, run_fim_map
    from usvauv_mj.apps.sea_plot import add_sea_arguments, run_sea

    p = sub.add_parser("sea", help="draw surface elevation and currents at several times")
    add_sea_arguments(p)
    p.set_defaults(func=run_sea)

    p = sub.add_parser("fim-map", help="draw the FIM criterion over the area (paper Fig. 9)")
    add_fim_map_arguments(p)
    p.set_defaults(func=run_fim_map)

    p = sub.add_parser("control-demo", help="plot the autopilots' step responses")

    p.add_argument("--out", default="control.png", help="image path (default control.png)")
    p.add_argument("--seconds", type=_int_in(1, int(MAX_DURATION_S)), default=40,
                   help=f"simulated seconds (1..{MAX_DURATION_S:g})")
    p.add_argument("--force", action="store_true",
                   help="replace --out even if this command did not make it")
    p.set_defaults(func=_cmd_control_demo)


def _add_run(sub) -> None:
    """Adds the main job."""
    from usvauv_mj.apps.runner import MAX_EPISODES, MAX_STEPS
    from usvauv_mj.hydro.seas import SEA_PRESETS
    from usvauv_mj.planning.planner import RUN_PLANNERS
    from usvauv_mj.policies.resolve import POLICY_NAMES

    p = sub.add_parser("run", help="the main job: episodes of the full system, MCAP log, "
                                   "metrics table and figures in runs/<timestamp>/")
    # n_auvs and seed: RunConfig checks them and names the field
    p.add_argument("--n-auvs", type=int, default=2, metavar="N", help="AUVs, 1..4 (default 2)")
    p.add_argument("--sea", choices=SEA_PRESETS, default="extreme",
                   help="sea preset (default extreme)")
    p.add_argument("--planner", choices=RUN_PLANNERS, default="fim", help="USV planner")
    p.add_argument("--criterion", choices=("aopt", "dopt", "paper"), default=None,
                   help="the FIM planner's criterion (default aopt; paper: the paper's det J)")
    p.add_argument("--nit", type=_int_in(1, 1000), default=None,
                   help="the FIM planner's differential-evolution generations (default 24)")
    p.add_argument("--policy", default="auto", metavar="POLICY",
                   help=f"{', '.join(POLICY_NAMES)}, or an actor checkpoint file (default auto: "
                        f"the shipped actor for N, usvauv_mj/assets/policies.json, whatever "
                        f"the planner; else greedy, said on stderr)")
    p.add_argument("--episodes", type=_int_in(1, MAX_EPISODES), default=1,
                   help=f"episodes (1..{MAX_EPISODES})")
    p.add_argument("--seed", type=int, default=0, help="seed of episode 0 (episode e: seed + e)")
    p.add_argument("--steps", type=_int_in(1, MAX_STEPS), default=1000,
                   help=f"episode length (steps, 1..{MAX_STEPS})")
    p.add_argument("--out", default="runs", help="parent folder of the run (default runs)")
    p.add_argument("--physics-log", action="store_true",
                   help="also log the vehicles at every autopilot tick (10 Hz)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--video", nargs="?", const="", default=None, metavar="PATH.mp4",
                   help="film each episode (default <run folder>/episode_000.mp4); needs "
                        "MUJOCO_GL=egl or osmesa on a machine without a display")
    p.add_argument("--camera", default="overview",
                   help="video camera: overview, usv_track, auv<k>_track, auv<k>_fpv or grid "
                        "(default overview)")
    p.add_argument("--fps", type=_int_in(1, 120), default=30,
                   help="video playback frames per second (default 30)")
    p.add_argument("--frame-rate", type=float, default=10.0, metavar="HZ",
                   help="video frames per simulated second, taken inside the 1 s steps at the "
                        "10 Hz autopilot ticks: 1, 2, 5 or 10 (default 10: waves, roll and "
                        "heave show; 1 = one frame per step)")
    p.add_argument("--video-size", type=_size, default=(640, 480), metavar="WxH",
                   help="video frame size in pixels (default 640x480)")
    p.set_defaults(func=_cmd_run)


def _add_render(sub) -> None:
    """Adds a still of an episode."""
    from usvauv_mj.hydro.seas import SEA_PRESETS
    from usvauv_mj.planning.planner import RUN_PLANNERS
    p = sub.add_parser("render", help="a still of an episode at a given time (PNG)")
    p.add_argument("--camera", default="overview",
                   help="overview, usv_track, auv<k>_track, auv<k>_fpv or grid")
    p.add_argument("--time", type=float, default=0.0, metavar="T",
                   help="simulated time of the still (s, a whole number of 1 s steps)")
    p.add_argument("--out", required=True, metavar="PNG", help="output file (must not exist)")
    p.add_argument("--size", type=_size, default=(640, 480), metavar="WxH",
                   help="picture size in pixels (default 640x480)")
    p.add_argument("--n-auvs", type=int, default=2, metavar="N", help="AUVs, 1..4 (default 2)")
    p.add_argument("--sea", choices=SEA_PRESETS, default="extreme",
                   help="sea preset (default extreme)")
    p.add_argument("--planner", choices=RUN_PLANNERS, default="fim",
                   help="USV planner (default fim)")
    p.add_argument("--policy", default="auto", metavar="POLICY",
                   help="AUV policy: auto (the shipped actor for N, else greedy), greedy, "
                        "random or an .npz actor")
    p.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    p.add_argument("--no-overlay", action="store_true", help="no text on the picture")
    p.add_argument("--force", action="store_true",
                   help="replace --out even if another command made it")
    p.set_defaults(func=_cmd_render)


def _add_log_commands(sub) -> None:
    """Adds what reads logs: analyze, log repair."""
    p = sub.add_parser("analyze", help="metrics table and figures from MCAP logs")
    p.add_argument("logs", nargs="+", metavar="RUN.mcap", help="MCAP logs of usvauv-mj run")
    p.add_argument("--out", default=None, help="output folder (default: analysis/ beside the "
                                               "first log)")
    p.add_argument("--no-figures", action="store_true", help="only the metrics table")
    p.add_argument("--force", action="store_true",
                   help="replace files in --out that analyze did not make (e.g. a run's own "
                        "metrics.csv)")
    p.set_defaults(func=_cmd_analyze)

    p = sub.add_parser("log", help="log tools: repair")
    log_sub = p.add_subparsers(dest="log_command", required=True)
    q = log_sub.add_parser("repair", help="rewrite a damaged or unfinished log (e.g. from a "
                                          "killed run) into a complete one with a summary")
    q.add_argument("log", metavar="RUN.mcap", help="the log to repair")
    q.add_argument("--out", default=None, help="the new file (default RUN.repaired.mcap; "
                                               "never an existing file)")
    q.set_defaults(func=_cmd_log_repair)


def _add_bench_and_train(sub) -> None:
    """Adds the benchmarks and the training scripts."""
    p = sub.add_parser("bench", help="benchmarks (each prints a ratio to its baseline)",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="benchmarks:\n" + "\n".join(
                           f"  {k:<8} {v}" for k, v in BENCHES.items()))
    p.add_argument("what", choices=list(BENCHES), help="which benchmark (listed above)")
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser("train", help="train TD3, DDPG or SAC (training/; needs the training "
                                     "extras)",
                       usage="usvauv-mj train {td3,ddpg,sac} [options]")
    p.add_argument("algorithm", choices=ALGORITHMS,
                   help="the algorithm; `usvauv-mj train td3 --help` lists its options")
    p.add_argument("options", nargs=argparse.REMAINDER,
                   help="options of the algorithm's script (--episodes, --n-auvs, --sea, ...)")
    p.set_defaults(func=_cmd_train)


def _add_experiment(sub) -> None:
    """Adds the paper's artefacts as Ray grids, and ``table5``: ``experiment table5``."""
    p = sub.add_parser("experiment", help="the paper's tables and figures as Ray grids "
                                          "(needs the experiments and training extras)")
    p.add_argument("name", nargs="?", default=None,
                   help="table3, fig5, fig6, table4, shared, fig8, fig9, fig10, table5, "
                        "table6 or all (--list describes them)")
    p.add_argument("--list", action="store_true",
                   help="list the artefacts, their grid sizes and projected cost")
    _add_experiment_options(p, seeds=True)
    p.set_defaults(func=_cmd_experiment)

    p = sub.add_parser("table5", help="paper Table V and Fig. 11: the USV planners on the "
                                      "same held-out seeds (usvauv-mj experiment table5)",
                       description="An alias of `usvauv-mj experiment table5`, with the same "
                                   "options: nothing is trained, so --seeds does not apply.")
    _add_experiment_options(p, seeds=False)
    p.set_defaults(func=_cmd_experiment, name="table5", list=False, seeds="3")


def _add_experiment_options(p: argparse.ArgumentParser, seeds: bool) -> None:
    """The options of ``experiment``: its ``table5`` alias has all but ``--seeds``."""
    p.add_argument("--budget", default="paper",
                   help="paper (450 x 1000 steps, the default), smoke (seconds, for tests) "
                        "or a number of training episodes")
    if seeds:
        p.add_argument("--seeds", default="3",
                       help="a count K (seeds 0..K-1, default 3) or a list, e.g. 0,4,7")
    p.add_argument("--out", default=None,
                   help="output folder (default results/<name>/, at a budget other than "
                        "the paper's results/<name>/budget-<K>/; with all, DIR/<name>/)")
    p.add_argument("--trials-dir", default=None,
                   help="trial directories: checkpoints, logs, evaluations (default "
                        "runs/experiments/, outside git; on a cluster a shared folder)")
    p.add_argument("--address", default=None,
                   help="a Ray cluster to join (default RAY_ADDRESS, else a local Ray "
                        "started on the local machine's cores)")
    p.add_argument("--cpus", type=_int_in(1, 4096), default=None,
                   help="CPUs of the local Ray (default: all of the local machine's)")
    p.add_argument("--force", action="store_true",
                   help="replace output files that this command did not make")
    p.add_argument("--report", action="store_true",
                   help="run nothing: write the tables and figures from the records so far "
                        "(interim results of a grid still running; from a clone, the "
                        "committed tables and figures, byte for byte)")
    p.add_argument("--records", default=None,
                   help="the records tree that tables and figures are built from (default "
                        "results/records/, in git)")
    p.add_argument("--policy", default="auto",
                   help="evaluation-only artefacts (table5, table6, fig8, fig10): the trained "
                        "actor (.npz) of every row; default auto, the shipped one for each N")
    p.add_argument("--episodes", type=_int_in(1, 10_000), default=None,
                   help="evaluation-only artefacts: paired held-out episodes per row "
                        "(default 20; 2 with --budget smoke)")


def _add_evaluate(sub) -> None:
    """Adds the evaluation script, every option its own."""
    p = sub.add_parser("evaluate", help="deterministic evaluation of trained and scripted "
                                        "policies (Table III style)", add_help=False,
                       usage="usvauv-mj evaluate [options]")
    p.add_argument("options", nargs=argparse.REMAINDER,
                   help="options of the evaluation; `usvauv-mj evaluate --help` lists them")
    p.set_defaults(func=_cmd_evaluate)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="usvauv-mj",
        description="MuJoCo USV + multi-AUV simulator for extreme seas.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_add_demo, _add_figure_commands, _add_run, _add_render,
                _add_log_commands, _add_bench_and_train, _add_experiment, _add_evaluate):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Runs one command; every failure is a one-line message and a non-zero exit status.

    Exit status: 0 success, 2 bad input or an output that cannot or may not be written,
    130 interrupted (Ctrl-C), 143 terminated (SIGTERM), 1 any other failure
    (``USVAUV_MJ_DEBUG=1`` shows its traceback).
    """
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["evaluate"]:  # every option, --help included, is evaluate.py's own
        args = argparse.Namespace(command="evaluate", options=argv[1:], func=_cmd_evaluate)
    else:
        args = parser.parse_args(argv)

    def command() -> int:
        if args.command in _NEEDS_KERNELS:
            from usvauv_mj.apps.native_build import ensure_built

            ensure_built()
        return int(args.func(args) or 0)

    return run_command(args.command, command)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
