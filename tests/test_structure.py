"""The library's layers: the scene index, the stepping core and its observers, reseeding, the
task's parts, no import side effects, benchmarks without a circle."""

from __future__ import annotations

import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from usvauv_mj import suite
from usvauv_mj.domain import DOMAIN, Domain
from usvauv_mj.policies import make_policy
from usvauv_mj.scene import SceneConfig, SceneIndex, build_scene
from usvauv_mj.sim import Simulation


def _env(n=2, steps=20, seed=0, **kw):
    return suite.load("usv_auv", "data_collection",
                      task_kwargs=dict(n_auvs=n, random=seed, episode_steps=steps, **kw))


@pytest.mark.parametrize("n", [1, 4])
def test_scene_index_names_every_vehicle_part(n):
    model = build_scene(SceneConfig(n_auvs=n))
    idx = SceneIndex.from_model(model)
    assert idx.n_auvs == n and idx.names == ["usv"] + [f"auv{k}" for k in range(n)]
    name = lambda obj, i: mujoco.mj_id2name(model, obj, int(i))  # noqa: E731
    assert name(mujoco.mjtObj.mjOBJ_BODY, idx.usv_body) == "usv"
    for k in range(n):
        assert name(mujoco.mjtObj.mjOBJ_BODY, idx.auv_body[k]) == f"auv{k}"
        assert [name(mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in idx.auv_act[k]] == [
            f"auv{k}_thr{i}" for i in range(8)]
        j = model.body_jntadr[idx.auv_body[k]]
        assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
        assert (idx.auv_dof[k], idx.auv_qpos[k]) == (model.jnt_dofadr[j], model.jnt_qposadr[j])
    assert [name(mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in idx.usv_act] == ["usv_thr0",
                                                                           "usv_thr1"]
    assert all(name(mujoco.mjtObj.mjOBJ_SITE, i) == s for s, i in idx.sites.items())
    with pytest.raises(ValueError, match="auv2"):
        SceneIndex.from_model(build_scene(SceneConfig(n_auvs=2)), n_auvs=3)


def test_the_env_steps_through_one_simulation_core():
    env = _env()
    sim = env.physics.simulation
    assert isinstance(sim, Simulation)
    assert sim.model is env.physics.model.ptr and sim.data is env.physics.data.ptr
    assert env.physics.autopilot is sim.autopilot and env.physics.index is sim.index
    env.reset()
    env.step(np.zeros((2, 2)))
    assert sim.snapshot is not None  # the core refreshed the ocean
    np.testing.assert_array_equal(env.physics.energy_j, sim.energy_j)
    assert np.all(sim.energy_j > 0)


def test_observers_see_every_tick_and_change_nothing():
    def trace(observe):
        env = _env(steps=8, sea="extreme")
        seen = []
        if observe:
            env.physics.simulation.add_observer(
                lambda s: seen.append((float(s.data.time), s.data.ctrl.copy())))
        pol = make_policy("greedy", 2)
        ts = env.reset()
        out = []
        while not ts.last():
            ts = env.step(pol(ts))
            out.append(env.physics.data.ptr.qpos.copy())
        return np.array(out), seen, env

    plain, _, _ = trace(False)
    observed, seen, env = trace(True)
    np.testing.assert_array_equal(plain, observed)
    assert len(seen) == 8 * 10  # 10 Hz autopilot, 8 steps of 1 s
    times = [t for t, _ in seen]
    np.testing.assert_allclose(np.diff(times), 0.1, atol=1e-9)
    # an observer runs after the tick wrote the commands of that tick
    assert np.any(seen[-1][1] != 0)
    with pytest.raises(ValueError, match="callable"):
        env.physics.simulation.add_observer(3)


def test_reseed_is_the_public_way_to_reseed_a_task():
    def first_states(env, seed):
        env.task.reseed(seed)
        ts = env.reset()
        return ts.observation["position_estimate"].copy(), env.task.network.xy.copy()

    env = _env(seed=0)
    a = first_states(env, 11)
    b = first_states(_env(seed=11), 11)  # same seed, another env
    c = first_states(env, np.random.RandomState(12))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert np.abs(a[1] - c[1]).max() > 1.0
    for bad in (1.5, "3", None, True):
        with pytest.raises(ValueError, match="seed"):
            env.task.reseed(bad)


def test_the_step_record_is_what_the_task_computed():
    env = _env(steps=12, sea="extreme")
    pol = make_policy("greedy", 2)
    ts = env.reset()
    rec0 = env.task.last_record
    assert rec0.step == 0 and np.all(rec0.reward == 0)
    buffers0 = rec0.buffers_units.copy()
    while not ts.last():
        ts = env.step(pol(ts))
        rec = env.task.last_record
        np.testing.assert_array_equal(rec.reward, ts.reward)
        np.testing.assert_array_equal(rec.estimate_m, ts.observation["position_estimate"])
        np.testing.assert_array_equal(rec.auv_true_m, env.physics.auv_positions())
        assert rec.metrics == env.task.episode_metrics()
        assert rec.t_s == pytest.approx(rec.step * 1.0)
    # a record is a snapshot: the steps after it do not change it (the buffers did change)
    np.testing.assert_array_equal(rec0.buffers_units, buffers0)
    assert not np.array_equal(env.task.last_record.buffers_units, buffers0)
    # the task's per-step construction is the dataclass's: the same fields, frozen, and a
    # wrong set of fields is the constructor's TypeError
    import dataclasses

    from usvauv_mj.suite.record import StepRecord

    fields = {f.name: getattr(rec, f.name) for f in dataclasses.fields(StepRecord)}
    made = StepRecord.from_fields(dict(fields))
    assert type(made) is StepRecord and vars(made) == vars(StepRecord(**fields))
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.step = 3
    with pytest.raises(TypeError, match="step"):
        StepRecord.from_fields({k: v for k, v in fields.items() if k != "step"})
    with pytest.raises(TypeError, match="extra"):
        StepRecord.from_fields({**fields, "extra": 1})

    @dataclasses.dataclass(frozen=True, eq=False)
    class Annotated(StepRecord):  # a subclass is made by its own constructor
        note: str = "n"

        def __post_init__(self):
            object.__setattr__(self, "note", self.note.upper())

    assert Annotated.from_fields(dict(fields)).note == "N"


def test_domain_is_validated_and_shared():
    assert DOMAIN.area == ((0.0, 200.0), (0.0, 200.0)) and DOMAIN.seabed_z_m == -120.0
    np.testing.assert_array_equal(DOMAIN.outside([[-0.1, 5], [5, 5], [200.0, 200.0],
                                                  [5, 200.1]]), [True, False, False, True])
    with pytest.raises(ValueError, match="depth_m"):
        Domain(depth_m=0.0)
    from usvauv_mj.hydro.fdm import ShallowWaterConfig as FdmConfig
    from usvauv_mj.planning.planner import DEFAULT_AREA
    from usvauv_mj.suite.sensor_network import NetworkConfig

    assert DEFAULT_AREA == DOMAIN.area
    assert (FdmConfig().length_x_m, FdmConfig().depth_m) == (DOMAIN.x_m, DOMAIN.depth_m)
    assert NetworkConfig().seabed_z_m == DOMAIN.seabed_z_m


def test_the_planner_models_the_tasks_usbl():
    env = _env()
    assert env.task.planner.config.usbl is env.task.usbl.config


def test_importing_the_package_sets_no_environment_variable():
    code = ("import os, usvauv_mj, usvauv_mj.suite, usvauv_mj.apps.cli, usvauv_mj.apps.bench, "
            "usvauv_mj.logging, usvauv_mj.sensing, usvauv_mj.apps.analysis; "
            "print(sorted(set(os.environ) - before))")
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    out = subprocess.run([sys.executable, "-c", "import os; before = set(os.environ); " + code],
                         capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_bench_env_prints_its_profile(capsys):
    from usvauv_mj.apps.bench import bench_env

    result = bench_env(rounds=1, steps=12, n_auvs=(1, 2))
    assert set(result["per_n"]) == {"1", "2"}
    for r in result["per_n"].values():
        prof = r["profile_ms_per_step"]
        assert set(prof) == {"physics", "planner", "usbl_ekf", "fields", "task"}
        assert all(v > 0 for v in prof.values())
        assert sum(prof.values()) == pytest.approx(r["ms_per_step"], rel=1e-2)
        assert r["env_over_physics"] == pytest.approx(r["ms_per_step"] / r["bare_ms_per_step"],
                                                      rel=1e-2)
    assert result["ms_per_step_n2"] == result["per_n"]["2"]["ms_per_step"]
    out = capsys.readouterr().out
    assert "FIM planner" in out and "USBL" in out and "full step / bare physics (N = 1)" in out


def test_task_config_takes_the_sensor_configs_and_checks_them():
    from usvauv_mj.sensing import UsblConfig, UsvNavConfig

    env = _env(n=2, usbl=UsblConfig(frequencies_hz=(20e3, 22e3)),
               usv_nav=UsvNavConfig.preset("dgps"))
    assert env.task.usbl.config.frequencies_hz == (20e3, 22e3)
    assert env.task.planner.config.frequencies_hz == (20e3, 22e3)
    assert env.task.nav.config.gps_horizontal_std_m == 0.5
    with pytest.raises(ValueError, match="USBL channels"):
        _env(n=3, usbl=UsblConfig(frequencies_hz=(20e3, 22e3)))
    with pytest.raises(ValueError, match="usv_nav"):
        _env(usv_nav={"gps": "rtk"})
    with pytest.raises(ValueError, match="TaskConfig.usbl"):
        _env(planner_kwargs={"usbl": UsblConfig()})
