"""The training logs: the task's reward terms summed over an episode, per-agent returns and
reward terms in ``train.csv``, TensorBoard and the ``torchrl.record.loggers`` CSV backend,
``--logger`` and its refusals (a missing package is one line naming it and its extra), the
evaluation video (skipped without GL; filmed with EGL or OSMesa where they work), and the
last line of the commands, which names their outputs."""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.suite.reward import REWARD_TERMS

try:
    import torch  # noqa: F401

    from training import checkpoints
    from training import cli as train_cli
    from training.td3 import TD3
except ImportError:  # pragma: no cover - installed without the training extras
    train_cli = None

needs_torch = pytest.mark.skipif(train_cli is None, reason="training extras not installed")
ROOT = Path(__file__).resolve().parent.parent
TINY = ["--frames", "20", "--steps-per-episode", "10", "--learning-starts", "10", "--sync",
        "--checkpoint-every", "1", "--validate-every", "0", "--no-progress"]
"""A real training run of a few seconds: 2 episodes of 10 steps (N = 2), a checkpoint after
each (the smallest run of tests/test_faults_runs.py)."""


def _rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _floats(cell: str) -> list[float]:
    return [float(x) for x in cell.split()]


def test_episode_reward_terms_sum_the_steps_and_add_up_to_the_return():
    env = suite.load("usv_auv", "data_collection",
                     task_kwargs=dict(n_auvs=2, sea="ideal", random=3, episode_steps=12))
    with pytest.raises(RuntimeError, match="call env.reset"):
        env.task.episode_reward_terms()
    rng = np.random.default_rng(0)
    for _ in range(2):  # the second episode starts again from zero
        ts = env.reset()
        assert env.task.episode_reward_terms() == {k: [0.0, 0.0] for k in REWARD_TERMS}
        sums = {k: np.zeros(2) for k in REWARD_TERMS}
        ret = np.zeros(2)
        while not ts.last():
            ts = env.step(rng.uniform(-1, 1, (2, 2)))
            for k in REWARD_TERMS:
                sums[k] = sums[k] + env.task.last_reward_terms[k]
            ret += ts.reward
        got = env.task.episode_reward_terms()
        assert list(got) == list(REWARD_TERMS)
        for k in REWARD_TERMS:
            np.testing.assert_array_equal(got[k], sums[k])
        assert all(v < 0 for v in got["energy"]) and any(got["target_distance"])
        np.testing.assert_allclose(np.sum([got[k] for k in REWARD_TERMS], axis=0), ret,
                                   rtol=1e-12, atol=1e-9)


@needs_torch
def test_train_logs_reward_terms_and_agent_returns_to_csv_tensorboard_and_the_csv_logger(
        tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "disable")
    run = tmp_path / "run"
    argv = [*TINY, "--output-dir", str(run), "--logger", "tensorboard", "csv", "--eval-video"]
    assert train_cli.cli_main("td3", TD3, argv) == 0
    out, err = capsys.readouterr()
    # the video is skipped with one line that says what to set, and the run goes on
    assert "eval video: skipped: rendering is disabled (MUJOCO_GL=disable)" in err
    assert "MUJOCO_GL=egl" in err and not (run / "eval_video.mp4").exists()
    # the last line names the outputs
    last = out.strip().splitlines()[-1]
    assert last.startswith(f"wrote {run}/: config.json, train.csv, summary.json, actor.npz")
    assert f"TensorBoard {run}/tb/" in last and f"CSV logger {run}/csv/" in last
    assert "checkpoints/last.pt" in last

    rows = _rows(run / "train.csv")
    assert len(rows) == 2
    for r in rows:
        agents = _floats(r["agent_returns"])
        terms = [float(r[f"reward_{t}"]) for t in REWARD_TERMS]
        assert len(agents) == 2
        # the terms are the mean AUV's, so they add up to the return (per agent), as the
        # per-agent returns do (6 significant digits in the CSV, float32 rewards)
        assert sum(terms) == pytest.approx(float(r["return"]), rel=1e-4, abs=1e-4)
        assert np.mean(agents) == pytest.approx(float(r["return"]), rel=1e-4, abs=1e-4)
        assert float(r["reward_energy"]) < 0

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(run / "tb"))
    ea.Reload()
    tags = set(ea.Tags()["scalars"])
    want = {"train/return", "train/SSN", "return/auv0", "return/auv1"}
    want |= {f"reward/{t}" for t in REWARD_TERMS}
    want |= {f"reward_auv{k}/{t}" for k in (0, 1) for t in REWARD_TERMS}
    assert want <= tags
    assert not {t for t in tags if t.startswith("train/reward_")}  # not twice
    for k in (0, 1):
        got = [e.value for e in ea.Scalars(f"return/auv{k}")]
        assert got == pytest.approx([_floats(r["agent_returns"])[k] for r in rows], rel=1e-5)
        per_term = np.array([[e.value for e in ea.Scalars(f"reward_auv{k}/{t}")]
                             for t in REWARD_TERMS])
        assert per_term.sum(axis=0) == pytest.approx(got, rel=1e-4, abs=1e-3)
    energy = [e.value for e in ea.Scalars("reward/energy")]
    assert energy == pytest.approx([float(r["reward_energy"]) for r in rows], rel=1e-5)

    # torchrl's CSVLogger got the same scalars under the same tags, step = the episode
    scalars = run / "csv" / "scalars"
    for tag in ("train/return", "return/auv1", "reward/energy", "reward_auv0/transmission"):
        lines = (scalars / f"{tag}.csv").read_text().splitlines()
        assert [int(ln.split(",")[0]) for ln in lines] == [1, 2]
        assert [float(ln.split(",")[1]) for ln in lines] == pytest.approx(
            [e.value for e in ea.Scalars(tag)], rel=1e-6)
    hparams = next((run / "csv" / "texts").glob("hparams*.txt")).read_text()
    assert "optim.tau: 0.001" in hparams and "logger.backends: [\"csv\"]" in hparams

    # resume: the CSV logger's rows after the checkpoint are dropped, none written twice
    with open(scalars / "return" / "auv0.csv", "a") as f:
        f.write("3,123.0\n")  # a run killed after logging episode 3, before its checkpoint
    assert train_cli.cli_main("td3", TD3, ["--resume", str(run), "--frames", "30",
                                            "--no-progress"]) == 0
    capsys.readouterr()
    lines = (scalars / "return" / "auv0.csv").read_text().splitlines()
    assert [int(ln.split(",")[0]) for ln in lines] == [1, 2, 3]
    assert float(lines[2].split(",")[1]) != 123.0
    assert [r["agent_returns"] for r in _rows(run / "train.csv")[:2]] == [
        r["agent_returns"] for r in rows]


@needs_torch
def test_a_usv_learner_logs_its_return_and_not_the_auvs_terms(tmp_path):
    """With ``env.agent = usv`` the learner's reward is the USV's: ``return/usv`` only."""
    from training.config import Config, override
    from training.train_log import Logger

    cfg = override(Config.defaults("td3"), {"env": {"agent": "usv"}, "logger": {
        "output_dir": str(tmp_path), "tensorboard": False, "backends": ["csv"]}})
    log = Logger(cfg, None)
    log.add_rewards(np.array([[0.25], [0.5]], dtype=np.float32))
    log.add_rewards(np.array([[1.0]], dtype=np.float32))
    log.log({"episode": 1, "return": 1.75,
             "reward_terms": {t: [1.0, 2.0] for t in REWARD_TERMS}})  # the AUVs' (N = 2)
    log.add_rewards(np.array([[-1.0]], dtype=np.float32))  # the next episode starts at 0
    log.log({"episode": 2, "return": -1.0})
    log.close()
    rows = _rows(tmp_path / "train.csv")
    assert [r["agent_returns"] for r in rows] == ["1.75", "-1"]
    assert all(r[f"reward_{t}"] == "" for r in rows for t in REWARD_TERMS)
    tags = {str(p.relative_to(tmp_path / "csv" / "scalars")) for p in
            (tmp_path / "csv" / "scalars").rglob("*.csv")}
    assert tags == {"train/return.csv", "return/usv.csv"}


@needs_torch
def test_logger_option_sets_tensorboard_and_backends():
    cfg, _ = train_cli.make_config("td3", ["--logger", "csv", "--print-config"])
    assert (cfg.logger.tensorboard, cfg.logger.backends) == (False, ["csv"])
    cfg, _ = train_cli.make_config("td3", ["--logger", "tensorboard,csv", "--print-config"])
    assert (cfg.logger.tensorboard, cfg.logger.backends) == (True, ["csv"])
    cfg, _ = train_cli.make_config("td3", ["--logger", "none", "--print-config"])
    assert (cfg.logger.tensorboard, cfg.logger.backends) == (False, [])
    cfg, _ = train_cli.make_config("td3", ["--print-config"])  # today's default
    assert (cfg.logger.tensorboard, cfg.logger.backends, cfg.logger.eval_video) == (
        True, [], False)
    cfg, _ = train_cli.make_config("td3", ["--eval-video", "5", "--print-config"])
    assert cfg.logger.eval_video and cfg.logger.eval_video_frame_rate_hz == 5.0
    cfg, _ = train_cli.make_config("td3", ["--eval-video", "--print-config"])
    assert cfg.logger.eval_video and cfg.logger.eval_video_frame_rate_hz == 10.0


@needs_torch
@pytest.mark.parametrize("argv,message", [
    (["--logger", "tensorbord"], "--logger tensorbord; expected one or more of tensorboard, "
                                 "csv, wandb, mlflow, none"),
    (["--logger", "none", "csv"], "none means train.csv only"),
    (["--set", 'logger.backends=["tensorboard"]'], "TensorBoard is logger.tensorboard"),
    (["--set", 'logger.backends=["csv", "csv"]'], "expected each name once"),
    (["--eval-video", "3"], "logger.eval_video_frame_rate_hz = 3.0; frames are taken at the "
                            "autopilot's ticks (10 Hz): expected one of 1, 2, 5, 10"),
    (["--eval-video", "200"], "logger.eval_video_frame_rate_hz: frame_rate_hz = 200.0"),
    (["--eval-video", "0"], "logger.eval_video_frame_rate_hz: frame_rate_hz = 0.0"),
    (["--eval-video", "1", "--set", "env.agent=usv"], "= 1 with env.agent = 'usv'"),
    (["--set", "logger.eval_video_camera=auv3_fpv"], "camera 'auv3_fpv' is not in the scene"),
    (["--set", "logger.eval_video_size=[641, 480]"], "width = 641; expected an even integer"),
    (["--set", "logger.eval_video_size=[640]"], "expected [width, height] in pixels"),
    (["--set", "logger.eval_video_steps=-1"], "logger.eval_video_steps"),
])
def test_bad_logging_options_are_one_line(tmp_path, capsys, argv, message):
    run = tmp_path / "run"
    rc = train_cli.cli_main("td3", TD3, [*TINY, "--output-dir", str(run), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and message in err, err
    assert len(err.strip().splitlines()) == 1 and not run.exists()


@needs_torch
@pytest.mark.parametrize("backend,extra", [("wandb", "wandb"), ("mlflow", "mlflow")])
def test_a_backend_whose_package_is_missing_is_refused_naming_it(tmp_path, capsys, monkeypatch,
                                                                 backend, extra):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == backend else real(name, *a))
    run = tmp_path / "run"
    rc = train_cli.cli_main("td3", TD3, [*TINY, "--output-dir", str(run), "--logger",
                                         "tensorboard", backend])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert (f"--logger {backend}: the {backend} package is not installed: pip install "
            f"'usvauv_mj[{extra}]'") in err
    assert not run.exists()  # refused before the run folder is made
    # the extra exists
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    assert any(d.startswith(backend) for d in extras[extra])


class _FakeWandbRun:
    def __init__(self, **kw):
        self.init, self.logged, self.finished = kw, [], False
        self.url = "https://wandb.example/run"
        self.config = type("Config", (dict,), {"update": lambda s, d, **k: dict.update(s, d)})()

    def log(self, payload, **kw):
        self.logged.append(payload)

    def define_metric(self, *args, **kwargs):
        pass

    def finish(self):
        self.finished = True


def _fake_modules(monkeypatch, calls: list):
    """Stand-ins for the ``wandb`` and ``mlflow`` packages that record what torchrl's loggers
    (and ours) call, for a test without either installed."""
    import types

    import torchrl.record.loggers.mlflow as tl_mlflow
    import torchrl.record.loggers.wandb as tl_wandb

    wandb = types.ModuleType("wandb")
    wandb.init = lambda **kw: calls.append(("wandb.init", kw)) or _FakeWandbRun(**kw)
    wandb.Video = lambda video, fps, format: ("Video", tuple(video.shape), fps, format)
    mlflow = types.ModuleType("mlflow")
    for name in ("set_tracking_uri", "set_experiment", "log_metric", "log_metrics",
                 "log_params", "log_artifact", "end_run"):
        setattr(mlflow, name, lambda *a, _n=name, **k: calls.append((f"mlflow.{_n}", a, k)))
    mlflow.get_experiment_by_name = lambda name: None
    mlflow.create_experiment = lambda **kw: calls.append(("mlflow.create_experiment", kw)) or "7"
    mlflow.start_run = lambda **kw: calls.append(("mlflow.start_run", kw)) or object()
    monkeypatch.setitem(sys.modules, "wandb", wandb)
    monkeypatch.setitem(sys.modules, "mlflow", mlflow)
    monkeypatch.setattr(tl_wandb, "_has_wandb", True)
    monkeypatch.setattr(tl_wandb, "_has_moviepy", True)
    monkeypatch.setattr(tl_mlflow, "_has_mlflow", True)


@needs_torch
def test_wandb_and_mlflow_get_the_scalars_hparams_and_video_through_torchrl(tmp_path,
                                                                           monkeypatch):
    """With stand-in packages: both backends get the config, one call of every episode's
    scalars under TensorBoard's tags at step = episode, and the video; closing ends both runs."""
    from training.config import Config, override
    from training.train_log import Logger

    calls = []
    _fake_modules(monkeypatch, calls)
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.setenv("WANDB_PROJECT", "my-project")
    cfg = override(Config.defaults("td3"), {"env": {"n_auvs": 1}, "logger": {
        "output_dir": str(tmp_path / "run"), "tensorboard": False,
        "backends": ["wandb", "mlflow"]}})
    log = Logger(cfg, None)
    wb = log.backends[0].logger.experiment
    assert wb.init["project"] == "my-project" and wb.init["name"] == "run"
    assert wb.init["dir"] == str(tmp_path / "run")
    assert wb.config["optim.tau"] == 0.001 and wb.config["env.n_auvs"] == 1
    created = next(c for c in calls if c[0] == "mlflow.create_experiment")[1]
    assert created["name"] == "usvauv-mj"
    assert created["artifact_location"] == (tmp_path / "run" / "mlflow_artifacts").as_uri()
    uri = next(c for c in calls if c[0] == "mlflow.set_tracking_uri")[1][0]
    assert uri == f"sqlite:///{tmp_path / 'run' / 'mlflow.db'}"
    params = next(c for c in calls if c[0] == "mlflow.log_params")[1][0]
    assert params["optim.tau"] == 0.001 and params["logger.backends"] == '["wandb", "mlflow"]'

    log.add_rewards(np.array([[1.5], [2.0]], dtype=np.float32))
    log.log({"episode": 1, "return": 3.5, "SSN": 2,
             "reward_terms": {t: [0.5] for t in REWARD_TERMS}})
    tags = {"train/return", "train/SSN", "return/auv0"}
    tags |= {f"reward/{t}" for t in REWARD_TERMS} | {f"reward_auv0/{t}" for t in REWARD_TERMS}
    (logged,) = wb.logged
    assert {k for k in logged if not k.endswith("step")} == tags
    assert logged["return/auv0"] == 3.5 and logged["return/step"] == 1
    (metrics,) = [c for c in calls if c[0] == "mlflow.log_metrics"]
    assert set(metrics[1][0]) == tags and metrics[2] == {"step": 1}

    video = tmp_path / "run" / "eval_video.mp4"
    video.write_bytes(b"mp4")
    frames = np.zeros((3, 8, 10, 3), np.uint8)
    where = log.log_video(frames, str(video), 10.0, 1)
    assert where == ["eval/video in W&B", "videos/eval_video.mp4 in MLflow"]
    assert wb.logged[-1]["eval/video"] == ("Video", (1, 3, 3, 8, 10), 10, "mp4")
    assert ("mlflow.log_artifact", (str(video), "videos"), {}) in calls
    assert log.outputs() == ["W&B https://wandb.example/run", f"MLflow {uri}"]
    log.close()
    assert wb.finished and calls[-1][0] == "mlflow.end_run"


@needs_torch
def test_force_removes_what_the_loggers_and_the_video_wrote_and_nothing_else(tmp_path):
    run = tmp_path / "run"
    for rel in ("config.json", "train.csv", "eval_video.mp4", "mlflow.db",
                "csv/scalars/train/return.csv", "csv/texts/hparams0.txt",
                "wandb/run-1/files/config.yaml", "mlflow_artifacts/1/videos/eval_video.mp4",
                "csv/notes.md", "mine.txt"):
        (run / rel).parent.mkdir(parents=True, exist_ok=True)
        (run / rel).write_text("x")
    removed = checkpoints.clear_run(str(run))
    assert "eval_video.mp4" in removed and "csv/scalars/train/return.csv" in removed
    left = sorted(str(p.relative_to(run)) for p in run.rglob("*") if p.is_file())
    assert left == ["csv/notes.md", "mine.txt"]  # what a run does not write stays
    assert not (run / "wandb").exists() and not (run / "mlflow_artifacts").exists()


def _gl_backend() -> str | None:
    probe = ("from dm_control import mujoco; mujoco.Physics.from_xml_string('<mujoco>"
             "<worldbody><geom size=\"1\"/></worldbody></mujoco>').render(8, 8)")
    for backend in ("egl", "osmesa"):
        env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend
                   if backend == "osmesa" else os.environ.get("PYOPENGL_PLATFORM", ""))
        if subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                          timeout=120).returncode == 0:
            return backend
    return None


@needs_torch
@pytest.mark.slow  # a training process of its own (dm_control picks GL when imported): ~30 s
def test_eval_video_is_filmed_into_the_run_and_tensorboard(tmp_path):
    backend = _gl_backend()
    if backend is None:
        pytest.skip("no headless OpenGL backend: install Debian's libegl1 libegl-mesa0 "
                    "libgl1-mesa-dri (MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa), e.g. "
                    "sh scripts/headless-gl.sh")
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        pytest.skip("the video needs imageio and imageio-ffmpeg (pip install -e '.[video]')")
    run = tmp_path / "run"
    env = dict(os.environ, MUJOCO_GL=backend, PYTHONPATH=str(ROOT), RL_LOGGING_LEVEL="WARNING",
               OMP_NUM_THREADS="1")
    if backend == "osmesa":
        env["PYOPENGL_PLATFORM"] = "osmesa"
    proc = subprocess.run([sys.executable, "-m", "training.td3", *TINY, "--output-dir",
                           str(run), "--eval-video", "5", "--set", "logger.eval_video_steps=4",
                           "--set", "logger.eval_video_size=[160, 120]"],
                          env=env, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    last = proc.stdout.strip().splitlines()[-1]
    assert last.endswith(f"; video {run}/eval_video.mp4 (eval/video in {run}/tb)"), last
    import imageio.v2 as imageio

    frames = imageio.mimread(str(run / "eval_video.mp4"))
    assert len(frames) == 4 * 5 + 1 and frames[0].shape == (120, 160, 3)  # 5 per second
    assert np.std(frames[0]) > 5  # a picture, not a blank frame
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(run / "tb"), size_guidance={"images": 0})
    ea.Reload()
    (image,) = ea.Images("eval/video")
    assert image.step == 2 and (image.width, image.height) == (160, 120)
    import io

    from PIL import Image

    gif = Image.open(io.BytesIO(image.encoded_image_string))
    assert gif.format == "GIF" and gif.n_frames == 21
    summary = json.loads((run / "summary.json").read_text())
    assert summary["episodes"] == 2


@pytest.mark.parametrize("command", [["sea", "--preset", "ideal", "--times", "0"],
                                     ["control-demo", "--seconds", "2"]])
def test_commands_that_write_a_file_end_with_a_line_naming_it(tmp_path, capsys, command):
    from usvauv_mj.apps import cli

    out = tmp_path / "x.png"
    assert cli.main([*command, "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"wrote {out}"
    assert out.is_file()
