"""The training config: the dataclasses are the only defaults, ``--config FILE`` is optional,
``--set section.key=value`` converts by the field's type, bad values are one-line messages."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import pytest

try:
    import torch  # noqa: F401

    from training import cli, config
    from training.td3 import TD3
except ImportError:  # pragma: no cover - installed without the training extras
    cli = config = TD3 = None

pytestmark = pytest.mark.skipif(cli is None, reason="training extras not installed")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = dict(os.environ, MUJOCO_GL="disable", RL_LOGGING_LEVEL="WARNING", OMP_NUM_THREADS="1",
           PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _cfg(tmp_path, *argv):
    cfg, _ = cli.make_config("td3", [*argv, "--output-dir", str(tmp_path / "run")])
    return cfg


def test_the_dataclasses_hold_the_defaults_and_the_algorithms_differences():
    td3, ddpg, sac = (config.Config.defaults(a) for a in ("td3", "ddpg", "sac"))
    assert td3 == config.Config()  # the sections' own defaults are TD3's (paper Table II)
    assert (td3.optim.policy_delay, ddpg.optim.policy_delay, sac.optim.policy_delay) == (2, 1, 1)
    assert [c.logger.output_dir for c in (td3, ddpg, sac)] == ["runs/td3", "runs/ddpg",
                                                               "runs/sac"]
    # besides those, the three are the same config (nothing hides in a JSON file)
    same = [dataclasses.replace(c, algorithm="td3", optim=td3.optim, logger=td3.logger)
            for c in (ddpg, sac)]
    assert same == [td3, td3]
    # a config file is only ever an input: the parser reads none by default
    assert cli.make_parser("td3").get_default("config") is None
    with pytest.raises(ValueError, match="algorithm = 'ppo'; expected one of td3, ddpg, sac"):
        config.Config.defaults("ppo")
    with pytest.raises(dataclasses.FrozenInstanceError):
        td3.optim.tau = 0.5  # type: ignore[misc]


def test_make_config_without_a_file_gives_the_algorithms_defaults(tmp_path):
    cfg, _ = cli.make_config("ddpg", ["--output-dir", str(tmp_path / "r")])
    assert cfg == config.override(config.Config.defaults("ddpg"),
                                  {"logger": {"output_dir": str(tmp_path / "r")}})


@pytest.mark.parametrize("item,key,want", [
    ("env.sea=ideal", "env.sea", "ideal"),
    ("env.sea=tide", "env.sea", "tide"),  # a JSONDecodeError before (t... read as JSON)
    ('env.sea="ideal"', "env.sea", "ideal"),  # the JSON spelling still works
    ("env.observation=team", "env.observation", "team"),
    ("network.shared=true", "network.shared", True),
    ("network.shared=False", "network.shared", False),
    ("optim.actor_lr=1e-4", "optim.actor_lr", 1e-4),
    ("optim.gamma=1", "optim.gamma", 1.0),
    ("replay_buffer.size=2e5", "replay_buffer.size", 200_000),
    ("replay_buffer.size=20_000", "replay_buffer.size", 20_000),
    ("network.actor_hidden=[64, 64]", "network.actor_hidden", [64, 64]),
    ('env.reward={"energy": 1e-4}', "env.reward", {"energy": 1e-4}),
])
def test_set_converts_by_the_fields_type(tmp_path, item, key, want):
    cfg = _cfg(tmp_path, "--set", item)
    section, name = key.split(".")
    got = getattr(getattr(cfg, section), name)
    assert got == want and type(got) is type(want)


def test_set_values_apply_at_once_whatever_their_order(tmp_path):
    # actor_init = greedy needs action_frame = target: given first, it must not be refused
    cfg = _cfg(tmp_path, "--set", "network.actor_init=greedy", "--set", "env.action_frame=target",
               "--set", "env.observation=team", "--set", "network.shared=true")
    assert (cfg.network.actor_init, cfg.env.action_frame, cfg.network.shared) == (
        "greedy", "target", True)
    with pytest.raises(ValueError, match="needs env.action_frame = 'target'"):
        _cfg(tmp_path, "--set", "network.actor_init=greedy")


def test_a_config_file_is_an_optional_partial_input(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"_comment": "mine", "optim": {"tau": 0.005},
                                "env": {"sea": "ideal"}}))
    cfg = _cfg(tmp_path, "--config", str(path), "--sea", "extreme")
    assert cfg.optim.tau == 0.005 and cfg.env.sea == "extreme"  # options win over the file
    assert cfg.optim.gamma == config.OptimConfig().gamma  # the rest: the dataclass defaults
    path.write_text(json.dumps({"algorithm": "sac"}))
    with pytest.raises(ValueError, match="is a 'sac' config; this is td3.py"):
        _cfg(tmp_path, "--config", str(path))
    path.write_text(json.dumps({"optim": {"taux": 1}}))
    with pytest.raises(ValueError, match="unknown config key 'optim.taux'"):
        _cfg(tmp_path, "--config", str(path))


def test_print_config_is_a_template_for_config(tmp_path, capsys):
    rc = cli.cli_main("sac", TD3, ["--print-config", "--set", "optim.tau=0.01",
                                   "--output-dir", str(tmp_path / "r")])
    assert rc == 0 and not (tmp_path / "r").exists()
    printed = json.loads(capsys.readouterr().out)
    assert printed["optim"]["tau"] == 0.01 and printed["optim"]["policy_delay"] == 1
    (tmp_path / "c.json").write_text(json.dumps(printed))
    cfg, _ = cli.make_config("sac", ["--config", str(tmp_path / "c.json")])
    assert cfg.to_dict() == printed


def test_a_bad_set_value_through_usvauv_mj_train_is_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "usvauv_mj.apps.cli", "train", "td3", "--set",
                           "env.sea=typhoon", "--output-dir", str(tmp_path / "r")], env=ENV,
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2, proc.stderr
    assert "env.sea = 'typhoon'; expected one of ideal, tide, extreme" in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()
