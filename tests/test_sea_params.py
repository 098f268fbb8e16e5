"""The sea as parameters (``hydro.sea_params``): ranges refused with their reasons, presets
unchanged, each parameter changing the field it names, per-episode randomisation seeded and
within its ranges, and the reward's weights of any sign."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.hydro.ocean import StillWater
from usvauv_mj.hydro.sea_params import (
    MAX_CURRENT_M_S,
    SEA_PARAMETER_RANGES,
    SEA_PARAMETERS,
    SeaParameters,
    SeaRandomization,
    build_sea,
    max_wave_steepness,
    preset_config,
    resolve_sea_config,
)
from usvauv_mj.hydro.seas import EXTREME_SEA, SEA_PRESETS, Sea, SeaConfig
from usvauv_mj.suite.reward import REWARD_TERMS, RewardWeights
from usvauv_mj.suite.usv_auv import TaskConfig


def _reset(sea, seed=0):
    sea.reset(np.random.RandomState(seed), 0.0)
    return sea


# -- ranges ---------------------------------------------------------------------------------
def test_every_parameter_has_a_range_with_a_reason():
    assert set(SEA_PARAMETERS) == {f for f in SeaParameters.__dataclass_fields__}
    for name, r in SEA_PARAMETER_RANGES.items():
        assert r.lo < r.hi and len(r.reason) > 20, name


@pytest.mark.parametrize("name", SEA_PARAMETERS)
def test_values_outside_a_range_are_refused_naming_field_value_and_range(name):
    r = SEA_PARAMETER_RANGES[name]
    for bad in (r.lo - 1, r.hi + 1, math.nan, math.inf, "3", True):
        with pytest.raises(ValueError, match=name) as exc:
            SeaParameters(**{name: bad})
        msg = str(exc.value)
        assert repr(bad) in msg and f"{r.lo:g}" in msg and f"{r.hi:g}" in msg
    SeaParameters(**{name: r.lo})
    SeaParameters(**{name: r.hi})  # both ends allowed


def test_joint_limits_steepness_and_vortex_peak_speed():
    # Hs = 6.66 m is the steepness limit at Tp = 8 s (1/15, DNV-RP-C205)
    hs_max = max_wave_steepness(8.0) * 9.81 * 64.0 / (2 * math.pi)
    assert hs_max == pytest.approx(6.662, abs=1e-3)
    assert max_wave_steepness(15.0) == pytest.approx(1 / 25)
    resolve_sea_config(EXTREME_SEA, SeaParameters(hs_m=6.6, tp_s=8.0))
    with pytest.raises(ValueError, match=r"hs_m = 7.0 .*6.66 m at tp_s = 8 s"):
        resolve_sea_config(EXTREME_SEA, SeaParameters(hs_m=7.0))  # the preset's Tp = 8 s
    resolve_sea_config(EXTREME_SEA, SeaParameters(hs_m=7.0, tp_s=10.0))
    # peak speed 0.638 Gamma_max / (2 pi delta_min) <= 2.5 m/s
    with pytest.raises(ValueError, match="vortex_circulation_m2_s = 400.0.*peak speed"):
        resolve_sea_config(EXTREME_SEA, SeaParameters(vortex_circulation_m2_s=400.0))
    cfg = resolve_sea_config(EXTREME_SEA, SeaParameters(vortex_circulation_m2_s=400.0,
                                                        vortex_core_radius_m=40.0))
    assert cfg.vortex.peak_speed_max_m_s <= MAX_CURRENT_M_S


def test_task_config_refuses_bad_sea_options():
    with pytest.raises(ValueError, match="unknown sea parameter.*wave_height"):
        TaskConfig(sea_overrides={"wave_height": 2.0})
    with pytest.raises(ValueError, match="hs_m = 20"):
        TaskConfig(sea_overrides={"hs_m": 20})
    with pytest.raises(ValueError, match="no progressive long-wave"):
        TaskConfig(sea="tide", sea_overrides={"long_wave_amplitude_m": 1.0})
    with pytest.raises(ValueError, match="hs_m both fixed"):
        TaskConfig(sea_overrides={"hs_m": 2.0}, sea_ranges={"hs_m": (1.0, 2.0)})
    with pytest.raises(ValueError, match=r"sea_ranges\['tp_s'\].*lo <= hi"):
        TaskConfig(sea_ranges={"tp_s": (9.0, 8.0)})
    with pytest.raises(ValueError, match=r"sea_ranges\['hs_m'\] high end = 30"):
        TaskConfig(sea_ranges={"hs_m": (1.0, 30)})
    with pytest.raises(ValueError, match=r"sea_ranges\['hs_m'\]"):
        TaskConfig(sea_ranges={"hs_m": 2.0})
    # every draw the ranges allow must be a valid sea: the worst corner (Hs high, Tp low)
    with pytest.raises(ValueError, match="sea_ranges allow a draw.*hs_m"):
        TaskConfig(sea_ranges={"hs_m": (1.0, 9.0), "tp_s": (6.0, 12.0)})
    with pytest.raises(TypeError, match="sea = 3"):
        TaskConfig(sea=3)


# -- presets unchanged ----------------------------------------------------------------------
@pytest.mark.parametrize("name", SEA_PRESETS)
def test_without_parameters_a_preset_is_built_as_before(name):
    from usvauv_mj.hydro.seas import make_sea

    a, b = build_sea(name), make_sea(name)
    assert type(a) is type(b)
    if isinstance(a, Sea):
        assert a.config == b.config
        sa, sb = _reset(a, 3).advance(0.0, 1.0), _reset(b, 3).advance(0.0, 1.0)
        np.testing.assert_array_equal(sa.eta1, sb.eta1)
        np.testing.assert_array_equal(sa.vortices, sb.vortices)
        np.testing.assert_array_equal(sa.waves, sb.waves)
    assert resolve_sea_config(preset_config(name), SeaParameters()) is preset_config(name)


def test_setting_the_presets_own_values_changes_nothing():
    cfg = resolve_sea_config(EXTREME_SEA, SeaParameters(
        hs_m=3.0, tp_s=8.0, tide_amplitude_m=5.0, long_wave_amplitude_m=0.6,
        long_wave_period_s=60.0, vortex_count=4, vortex_circulation_m2_s=100.0,
        vortex_core_radius_m=17.5, current_speed_m_s=0.0))
    assert cfg == EXTREME_SEA


def test_task_with_the_presets_values_replays_the_presets_episode():
    def roll(**kw):
        env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
            n_auvs=1, sea="extreme", usv_planner="fixed_center", random=7, episode_steps=5,
            **kw))
        env.reset()
        out = [env.step(np.array([[0.3, 0.2]])).observation["state"] for _ in range(3)]
        out.append(env.physics.data.qpos.copy())
        return out

    for a, b in zip(roll(), roll(sea_overrides={"hs_m": 3.0, "vortex_count": 4}), strict=True):
        np.testing.assert_array_equal(a, b)


# -- each parameter changes its field -----------------------------------------------------------
def _eta_std(sea, seed=1):
    _reset(sea, seed)
    xs = np.linspace(0.0, 200.0, 21)
    gx, gy = np.meshgrid(xs, xs)
    etas = []
    for k in range(60):
        snap = sea.advance(float(k), 1.0)
        etas.append(snap.water(gx, gy, np.zeros_like(gx), k + 1.0)["eta"])
    e = np.asarray(etas)
    return float((e - e.mean()).std())


def test_doubling_hs_doubles_the_surface_elevation_std():
    s3 = _eta_std(build_sea("ideal", SeaParameters(hs_m=3.0, tp_s=9.0)))
    s6 = _eta_std(build_sea("ideal", SeaParameters(hs_m=6.0, tp_s=9.0)))
    assert s6 / s3 == pytest.approx(2.0, rel=1e-9)  # same phases: linear in Hs
    assert 4.0 * s3 == pytest.approx(3.0, rel=0.2)  # Hs = 4 sqrt(m0)
    assert _eta_std(build_sea("ideal", SeaParameters(hs_m=0.0))) == 0.0


def test_wind_sea_period_direction_and_spread():
    sea = _reset(build_sea("tide", SeaParameters(tp_s=12.0, wave_direction_deg=-45.0,
                                                 wave_spread_deg=0.0)))
    waves = sea.advance(0.0, 1.0).waves
    assert len(waves) == EXTREME_SEA.wind_sea.n_components  # taken from extreme
    omega = waves[:, 3]
    assert omega.min() > 0.7 * 2 * math.pi / 12.0 - 1e-12
    np.testing.assert_allclose(np.degrees(np.arctan2(waves[:, 2], waves[:, 1])), -45.0)


def test_tide_amplitude_and_period():
    sea = build_sea("tide", SeaParameters(tide_amplitude_m=2.0, tide_period_s=44712.0))
    (tide,) = sea.config.shallow_water.forcing
    assert (tide.amplitude_m, tide.period_s, tide.travel_deg) == (2.0, 44712.0, None)
    snap = _reset(sea).advance(0.0, 1.0)
    np.testing.assert_allclose(snap.eta0, 2.0, atol=1e-9)  # cos(0): high water
    ideal = build_sea("ideal", SeaParameters(tide_amplitude_m=1.0))  # the paper's FDM added
    assert ideal.config.shallow_water.forcing[0].amplitude_m == 1.0


def test_long_waves_scale_together():
    cfg = resolve_sea_config(EXTREME_SEA, SeaParameters(long_wave_amplitude_m=1.2,
                                                        long_wave_period_s=120.0))
    _, w1, w2 = cfg.shallow_water.forcing
    assert (w1.amplitude_m, w1.period_s) == (1.2, 120.0)
    assert (w2.amplitude_m, w2.period_s) == pytest.approx((0.8, 180.0))
    assert cfg.shallow_water.forcing[0] == EXTREME_SEA.shallow_water.forcing[0]  # tide kept
    # twice the amplitude (same periods): twice the eta difference across the domain (the
    # FDM is linear and its initial state is the forcing's exact solution)
    def spread(c):
        sea = _reset(Sea(dataclasses.replace(c, wind_sea=None, vortex=None)))
        return max(float(np.ptp(sea.advance(float(k), 1.0).eta1)) for k in range(30))

    double = resolve_sea_config(EXTREME_SEA, SeaParameters(long_wave_amplitude_m=1.2))
    assert spread(double) == pytest.approx(2.0 * spread(EXTREME_SEA), rel=1e-6)


def test_uniform_current_speed_and_direction():
    sea = _reset(build_sea("ideal", SeaParameters(current_speed_m_s=0.5,
                                                  current_direction_deg=90.0)))
    vel, _ = sea.sample_direct(50.0, 50.0, -60.0)
    np.testing.assert_allclose(vel, [0.0, 0.5, 0.0], atol=1e-12)
    assert isinstance(build_sea("ideal", SeaParameters(current_direction_deg=10.0)), Sea)


def test_vortex_count_circulation_and_radius():
    for n in (0, 2, 8):
        for seed in range(20):  # 8 vortices always fit (the separation shrinks with count)
            sea = _reset(build_sea("extreme", SeaParameters(vortex_count=n)), seed)
            assert len(sea.advance(0.0, 1.0).vortices) == n
    sea = _reset(build_sea("tide", SeaParameters(vortex_count=3, vortex_circulation_m2_s=50.0,
                                                 vortex_core_radius_m=30.0)))
    v = sea.advance(0.0, 1.0).vortices
    assert len(v) == 3
    assert np.all((np.abs(v[:, 4]) >= 40.0) & (np.abs(v[:, 4]) <= 60.0))  # 50 x [0.8, 1.2]
    lo, hi = 30.0 * 15.0 / 17.5, 30.0 * 20.0 / 17.5
    assert np.all((v[:, 5] >= lo) & (v[:, 5] <= hi))
    # the current scales with the circulation
    base = _reset(build_sea("extreme"), 4)
    strong = _reset(build_sea("extreme", SeaParameters(vortex_circulation_m2_s=200.0)), 4)
    vb, _ = base.sample_direct(100.0, 100.0, -60.0)
    vs, _ = strong.sample_direct(100.0, 100.0, -60.0)
    vort_b = base.vortices.velocity(100.0, 100.0, -60.0, 0.0)
    vort_s = strong.vortices.velocity(100.0, 100.0, -60.0, 0.0)
    np.testing.assert_allclose(np.array(vort_s), 2.0 * np.array(vort_b), rtol=1e-12)
    assert not np.allclose(vb, vs)


def test_a_sea_config_is_accepted_whole():
    cfg = SeaConfig(shallow_water=None, vortex=None, background_current_m_s=(0.2, 0.0, 0.0))
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=1, sea=cfg, usv_planner="fixed_center", random=0, episode_steps=3))
    env.reset()
    assert env.task.sea.config is cfg
    assert isinstance(build_sea("ideal"), StillWater)


# -- randomisation ------------------------------------------------------------------------------
RANGES = {"vortex_count": (1, 6), "hs_m": (1.0, 4.0), "current_speed_m_s": (0.0, 0.4),
          "tp_s": (7.0, 11.0)}


def test_draws_follow_the_canonical_order_whatever_the_dict_order():
    a = SeaRandomization.from_dict(RANGES)
    b = SeaRandomization.from_dict(dict(reversed(list(RANGES.items()))))
    assert a == b and a.names == ("hs_m", "tp_s", "current_speed_m_s", "vortex_count")
    r = np.random.RandomState(5)
    expect = dict(hs_m=r.uniform(1.0, 4.0), tp_s=r.uniform(7.0, 11.0),
                  current_speed_m_s=r.uniform(0.0, 0.4), vortex_count=r.randint(1, 7))
    assert a.draw(np.random.RandomState(5)).as_dict() == expect


def _episode_seas(seed, episodes, **kw):
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=1, sea="extreme", usv_planner="fixed_center", random=seed, episode_steps=2,
        sea_ranges=RANGES, **kw))
    out = []
    for _ in range(episodes):
        env.reset()
        env.step(np.zeros((1, 2)))
        snap = env.task.sea.snapshot
        out.append((env.task.sea_parameters, len(snap.vortices), snap.current_world.copy(),
                    env.physics.data.qpos.copy()))
    return out


def test_randomised_seas_are_reproducible_within_ranges_and_vary():
    a, b = _episode_seas(11, 4), _episode_seas(11, 4)
    for (pa, na, ca, qa), (pb, nb, cb, qb) in zip(a, b, strict=True):
        assert pa == pb and na == nb
        np.testing.assert_array_equal(ca, cb)
        np.testing.assert_array_equal(qa, qb)  # same seed -> same sea -> same episode
    for p, n, cur, _ in a:
        d = p.as_dict()
        for name, (lo, hi) in RANGES.items():
            assert lo <= d[name] <= hi
        assert n == d["vortex_count"]
        assert np.hypot(*cur[:2]) == pytest.approx(d["current_speed_m_s"])
    assert len({p.hs_m for p, *_ in a}) == 4  # a new sea every episode
    assert a[0][0] != _episode_seas(12, 1)[0][0]
    fixed = _episode_seas(11, 1, sea_overrides={"wave_spread_deg": 0.0})[0][0]
    assert fixed.wave_spread_deg == 0.0 and fixed.hs_m == a[0][0].hs_m


def test_gymnasium_make_passes_sea_and_reward_options():
    gymnasium = pytest.importorskip("gymnasium")
    import usvauv_mj.wrappers  # noqa: F401  (registers the id)
    from usvauv_mj.wrappers import GYMNASIUM_ID

    env = gymnasium.make(GYMNASIUM_ID, sea="extreme", seed=0, episode_steps=3,
                         sea_overrides={"hs_m": 1.0}, sea_ranges={"vortex_count": (0, 2)},
                         reward={"energy": 0.0, "border": -0.1})
    env.reset(seed=0)
    task = env.unwrapped.task
    assert task.sea.config.wind_sea.hs_m == 1.0 and 0 <= task.sea_parameters.vortex_count <= 2
    assert task.config.reward.energy == 0.0 and task.config.reward.border == -0.1
    env.step(np.zeros(2, np.float32))
    assert np.all(task.last_reward_terms["energy"] == 0.0)
    env.close()



_OPTS = dict(sea_overrides={"hs_m": 1.0}, sea_ranges={"vortex_count": (0, 2)},
             reward={"energy": 0.0, "border": -0.1})


def _check_options_reached_the_task(task) -> None:
    assert task.config.sea_overrides.as_dict() == {"hs_m": 1.0}
    assert task.config.sea_ranges.names == ("vortex_count",)
    assert task.sea.config.wind_sea.hs_m == 1.0 and 0 <= task.sea_parameters.vortex_count <= 2
    assert len(task.sea.snapshot.vortices) == task.sea_parameters.vortex_count
    assert task.config.reward.energy == 0.0 and task.config.reward.border == -0.1


def test_parallel_env_passes_sea_and_reward_options():
    pytest.importorskip("pettingzoo")
    from usvauv_mj.wrappers import parallel_env

    env = parallel_env(n_auvs=2, sea="extreme", seed=0, episode_steps=3, **_OPTS)
    env.reset(seed=0)
    env.step({a: np.zeros(2, np.float32) for a in env.agents})
    _check_options_reached_the_task(env.task)
    assert np.all(env.task.last_reward_terms["energy"] == 0.0)
    env.close()


def test_torchrl_env_passes_sea_and_reward_options():
    pytest.importorskip("torchrl")
    from usvauv_mj.wrappers import torchrl_env

    env = torchrl_env(n_auvs=2, sea="extreme", usv_planner="fixed_center", seed=0,
                      episode_steps=3, **_OPTS)
    env.rollout(1)
    _check_options_reached_the_task(env.task)
    assert np.all(env.task.last_reward_terms["energy"] == 0.0)
    env.close()


def test_usv_agent_env_passes_sea_and_reward_options():
    pytest.importorskip("torchrl")
    from usvauv_mj.wrappers.torchrl_usv import UsvAgentEnv

    env = UsvAgentEnv(n_auvs=1, sea="extreme", seed=0, auv_policy="greedy", episode_steps=12,
                      **_OPTS)
    env.rollout(1)
    _check_options_reached_the_task(env.task)
    env.close()


def test_a_sea_config_passes_through_the_wrappers():
    pytest.importorskip("pettingzoo")
    from usvauv_mj.wrappers import parallel_env

    cfg = SeaConfig(shallow_water=None, vortex=None, background_current_m_s=(0.2, 0.0, 0.0))
    env = parallel_env(n_auvs=1, sea=cfg, usv_planner="fixed_center", seed=0,
                       episode_steps=3, sea_overrides={"current_speed_m_s": 0.3})
    env.reset(seed=0)
    assert env.task.sea.config.background_current_m_s == pytest.approx((0.3, 0.0, 0.0))
    env.close()

# -- reward ---------------------------------------------------------------------------------------
def test_reward_weights_take_any_finite_sign():
    w = RewardWeights(energy=-1e-3, overflow=-0.05, failure=-5.0, collision_range_m=0.0)
    assert (w.energy, w.overflow, w.failure) == (-1e-3, -0.05, -5.0)
    for bad in (math.nan, math.inf, -math.inf, "1", True):
        with pytest.raises(ValueError, match="transmission"):
            RewardWeights(transmission=bad)
    with pytest.raises(ValueError, match="collision_range_m = -1.0"):
        RewardWeights(collision_range_m=-1.0)
    assert TaskConfig(reward="paper").reward == RewardWeights.paper()
    assert TaskConfig(reward="default").reward == RewardWeights()
    with pytest.raises(ValueError, match="reward = 'greedy'"):
        TaskConfig(reward="greedy")
    with pytest.raises(ValueError, match="reward"):
        TaskConfig(reward={"speed": 1.0})


def test_a_negative_weight_flips_its_term():
    def terms(w):
        env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
            n_auvs=2, sea="ideal", usv_planner="fixed_center", random=3, episode_steps=6,
            reward=w))
        env.reset()
        out = []
        for _ in range(5):
            env.step(np.array([[1.0, 0.0], [1.0, 0.5]]))
            out.append(dict(env.task.last_reward_terms))
        return out

    base = terms({})
    flip = terms({"energy": -2.5e-4, "target_distance": -0.6, "overflow": 0.0})
    for a, b in zip(base, flip, strict=True):
        assert set(a) == set(REWARD_TERMS)
        np.testing.assert_allclose(b["energy"], -a["energy"], rtol=1e-12)
        np.testing.assert_allclose(b["target_distance"], -a["target_distance"], rtol=1e-12)
        np.testing.assert_array_equal(b["overflow"], 0.0)
        assert np.all(a["energy"] < 0)  # a cost by default, a bonus when flipped


def test_the_log_records_the_episodes_sea_parameters(tmp_path):
    from usvauv_mj.apps import analysis
    from usvauv_mj.logging import McapLogger, read_log

    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(
        n_auvs=1, sea="extreme", usv_planner="fixed_center", random=1, episode_steps=2,
        sea_overrides={"vortex_count": 2}, sea_ranges={"hs_m": (1.0, 4.0)}))
    ts = env.reset()
    with McapLogger(tmp_path / "x.mcap", env) as log:
        log.log_reset()
        while not ts.last():
            ts = env.step(np.zeros((1, 2)))
            log.log_step()
    lg = read_log(tmp_path / "x.mcap")
    assert lg.start["sea_parameters"] == env.task.sea_parameters.as_dict()
    assert set(lg.start["sea_parameters"]) == {"hs_m", "vortex_count"}
    assert analysis.summarize(lg).sea.startswith("extreme (hs_m ")
