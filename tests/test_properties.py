"""Property-based tests (Hypothesis): arbitrary values for the configuration dataclasses, the
action and the command-line parsers either work or raise ``ValueError``/``TypeError`` that
names the field (never another exception, never a silent acceptance of NaN)."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usvauv_mj import suite
from usvauv_mj.apps import cli
from usvauv_mj.apps.runner import RunConfig
from usvauv_mj.control.autopilot import AutopilotConfig
from usvauv_mj.control.thrusters import AuvPowerConfig, T200Config
from usvauv_mj.hydro.fdm import BoundaryWave, ShallowWaterConfig
from usvauv_mj.hydro.params import (
    BLUEROV2_HEAVY,
    OTTER_USV,
    HullHydro,
    RigidBodyHydro,
    WaterParams,
)
from usvauv_mj.hydro.sea_params import SeaParameters, SeaRandomization
from usvauv_mj.hydro.seas import SeaConfig
from usvauv_mj.hydro.vortex import VortexConfig
from usvauv_mj.hydro.wind_sea import WindSeaConfig
from usvauv_mj.logging.mcap_log import LogConfig
from usvauv_mj.planning.planner import FimPlannerConfig
from usvauv_mj.scene import SceneConfig
from usvauv_mj.sensing.ekf import AuvEkfConfig
from usvauv_mj.sensing.navigation import AuvNavConfig, UsvNavConfig
from usvauv_mj.sensing.usbl import UsblConfig
from usvauv_mj.suite.actions import check_action
from usvauv_mj.suite.sensor_network import NetworkConfig, UplinkConfig
from usvauv_mj.suite.usv_auv import RewardWeights, TaskConfig

# The default suite draws the same 60 examples per test every run (reproducible);
# USVAUV_MJ_EXAMPLES=400 searches afresh with that many (a wider hunt, random each time).
SETTINGS = settings(max_examples=int(os.environ.get("USVAUV_MJ_EXAMPLES", "60")),
                    derandomize=not os.environ.get("USVAUV_MJ_EXAMPLES"), deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])

HOSTILE = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6),
    st.lists(st.floats(allow_nan=True), max_size=3), st.dictionaries(st.text(max_size=3),
                                                                      st.integers(), max_size=2))


def _near(default):
    """Values of the default's own kind (so that many examples pass the type checks)."""
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.integers(-3, max(10, 4 * default))
    if isinstance(default, float):
        return st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                         st.floats(-4 * abs(default) - 1, 4 * abs(default) + 1))
    if isinstance(default, tuple) and default and all(isinstance(x, float) for x in default):
        return st.lists(st.floats(allow_nan=True), min_size=len(default),
                        max_size=len(default)).map(tuple)
    return HOSTILE


def field_values(cls, skip=()):
    """A dict of some of ``cls``'s fields, each near its default or hostile."""
    fields = [f for f in dataclasses.fields(cls) if f.init and f.name not in skip]
    base = BASES.get(cls)

    @st.composite
    def draw(draw_):
        out = {}
        for f in draw_(st.lists(st.sampled_from(fields), min_size=1, max_size=3, unique=True)):
            default = (getattr(base, f.name) if base is not None
                       else f.default if f.default is not dataclasses.MISSING
                       else f.default_factory())
            out[f.name] = draw_(st.one_of(_near(default), HOSTILE))
        return out

    return draw()


BASES = {}
"""Instances to vary for the classes whose fields have no defaults."""


def assert_works_or_names_the_field(cls, kwargs):
    try:
        obj = (dataclasses.replace(BASES[cls], **kwargs) if cls in BASES else cls(**kwargs))
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        assert any(name in msg for name in kwargs), (cls.__name__, kwargs, msg)
        return None
    for name, v in kwargs.items():  # accepted: then no NaN slipped through
        if isinstance(v, float):
            assert not math.isnan(v), (cls.__name__, name, v)
    return obj


CONFIGS = [TaskConfig, RewardWeights, RunConfig, LogConfig, SceneConfig, FimPlannerConfig,
           NetworkConfig, UplinkConfig, AutopilotConfig, T200Config, AuvPowerConfig,
           BoundaryWave, ShallowWaterConfig, WaterParams, RigidBodyHydro, HullHydro, SeaConfig,
           VortexConfig, WindSeaConfig, AuvEkfConfig, AuvNavConfig, UsvNavConfig, UsblConfig,
           SeaParameters, SeaRandomization]
BASES.update({RigidBodyHydro: BLUEROV2_HEAVY, HullHydro: OTTER_USV,
              BoundaryWave: BoundaryWave(amplitude_m=0.5, period_s=60.0)})


@pytest.mark.parametrize("cls", CONFIGS, ids=lambda c: c.__name__)
@SETTINGS
@given(data=st.data())
def test_config_dataclasses_work_or_name_the_field(cls, data):
    kwargs = data.draw(field_values(cls))
    assert_works_or_names_the_field(cls, kwargs)


# -- the action ------------------------------------------------------------------------------
_ENV = {}


def _env():
    if "env" not in _ENV:
        env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
            n_auvs=2, sea="ideal", usv_planner="fixed_center", random=0, episode_steps=10**6))
        env.reset()
        _ENV["env"] = env
    return _ENV["env"]


ACTIONS = st.one_of(
    st.lists(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=3),
             min_size=0, max_size=3),
    st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4).map(lambda v: np.reshape(v, (2, 2))),
    HOSTILE)


@SETTINGS
@given(action=ACTIONS)
def test_actions_work_or_are_refused_before_any_state_change(action):
    env = _env()
    task = env.task
    try:
        a = check_action(action, task.n)
    except (ValueError, TypeError) as exc:
        assert "action" in str(exc)
        t = env.physics.data.time
        with pytest.raises((ValueError, TypeError), match="action"):
            env.step(action)
        assert env.physics.data.time == t  # refused before the physics moved
        return
    assert a.shape == (2, 2) and np.all(np.abs(a) <= 1.0)


# -- the command lines ------------------------------------------------------------------------
OPTIONS = {
    "run": ["--n-auvs", "--sea", "--planner", "--episodes", "--seed", "--steps"],
    "sea": ["--times", "--seed", "--depth", "--preset"],
    "fim-map": ["--resolution-m", "--nit", "--seed", "--depth-m", "--criterion"],
    "control-demo": ["--seconds"],
    "demo": ["--n-auvs", "--seconds", "--seed", "--sea"],
}
TOKENS = st.one_of(st.text(min_size=0, max_size=8),
                   st.integers(-(10**22), 10**22).map(str),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.sampled_from(["nan", "inf", "-inf", "1e400", "0", "-0", "", "1.5"]))


@st.composite
def argv(draw):
    command = draw(st.sampled_from(sorted(OPTIONS)))
    args = [command]
    if command == "fim-map":
        args += ["--auvs", "25,93"]
    for opt in draw(st.lists(st.sampled_from(OPTIONS[command]), max_size=3, unique=True)):
        args += [opt, draw(TOKENS)]
    return args


def _parse_or_refuse(parser, args):
    """Parsed args, or None after argparse refused them with exit status 2 and a message."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return parser.parse_args(args)
    except SystemExit as exc:
        assert exc.code == 2 and "error: argument" in err.getvalue(), err.getvalue()
        return None


@SETTINGS
@given(args=argv())
def test_cli_options_parse_or_are_refused_with_a_message(args):
    ns = _parse_or_refuse(cli.build_parser(), args)
    if ns is None or ns.command != "run":
        return
    kwargs = dict(n_auvs=ns.n_auvs, sea=ns.sea, planner=ns.planner, episodes=ns.episodes,
                  seed=ns.seed, steps=ns.steps)
    assert_works_or_names_the_field(RunConfig, kwargs)


@SETTINGS
@given(value=TOKENS, option=st.sampled_from(["--times", "--depth"]))
def test_sea_numbers_are_finite_and_in_range(value, option):
    ns = _parse_or_refuse(cli.build_parser(), ["sea", option, value])
    if ns is not None:
        v = ns.times[0] if option == "--times" else ns.depth
        assert math.isfinite(v) and 0 <= v <= (86_400 if option == "--times" else 120)


# -- the training configuration ------------------------------------------------------------------
try:
    import torch  # noqa: F401

    from training import config as train_config
except ImportError:  # pragma: no cover
    train_config = None

SECTIONS = ["env", "collector", "replay_buffer", "network", "optim", "exploration", "logger"]


@st.composite
def training_overrides(draw):
    cfg = train_config.Config()
    out = {}
    for section in draw(st.lists(st.sampled_from(SECTIONS), min_size=1, max_size=2,
                                 unique=True)):
        sec = getattr(cfg, section)
        fields = [f.name for f in dataclasses.fields(sec)]
        for name in draw(st.lists(st.sampled_from(fields), min_size=1, max_size=2,
                                  unique=True)):
            out.setdefault(section, {})[name] = draw(st.one_of(_near(getattr(sec, name)),
                                                               HOSTILE))
    return out


@pytest.mark.skipif(train_config is None, reason="training extras not installed")
@SETTINGS
@given(over=training_overrides())
def test_training_config_values_work_or_name_the_key(over):
    cfg = train_config.Config()
    try:
        train_config.override(cfg, over)
    except (ValueError, TypeError) as exc:
        keys = [f"{s}.{k}" for s, d in over.items() for k in d] + [
            k for d in over.values() for k in d]
        assert any(k in str(exc) for k in keys), (over, str(exc))
