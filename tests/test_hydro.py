"""The hydrodynamic forces against physics: one test per law, each with an analytic oracle."""

from __future__ import annotations

import ctypes
import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from usvauv_mj.hydro import reference
from usvauv_mj.hydro.native import Hydrodynamics, callback_installed, registered_model_count
from usvauv_mj.hydro.ocean import OceanSnapshot, UniformCurrent
from usvauv_mj.hydro.params import BLUEROV2_HEAVY, OTTER_USV, SEAWATER, RigidBodyHydro
from usvauv_mj.hydro.wind_sea import WindSeaConfig, draw_components
from usvauv_mj.scene import SceneConfig, build_scene, models_dir
from usvauv_mj.sim import Simulation, SimulationDiverged, default_vehicle_params

RHO = SEAWATER.density_kg_m3
G = 9.81


def _auv_sim(params=BLUEROV2_HEAVY, sea=None, z=-30.0, timestep=0.005):
    sim = Simulation(SceneConfig(n_auvs=1, auv_positions_m=((100.0, 100.0, z),),
                                 timestep_s=timestep), sea=sea)
    if params is not BLUEROV2_HEAVY:
        sim.hydro.close()
        sim.hydro = Hydrodynamics(sim.model, {"usv": OTTER_USV, "auv0": params})
    sim.reset()
    return sim


def _native_qfrc(sim, name):
    """The generalised hydro force on one vehicle's free joint, from the native kernel."""
    m, d = sim.model, sim.data
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_comVel(m, d)
    d.qfrc_passive[:] = 0.0
    d.qacc_warmstart[:] = 0.0  # no previous-step acceleration: only velocity/pose terms
    sim.hydro.apply(d)
    a = sim.hydro.dof_adr[name]
    return d.qfrc_passive[a : a + 6].copy()


def _set_free(sim, name, pos=None, quat=None, qvel=None):
    bid = sim.hydro.body_ids[name]
    j = sim.model.body_jntadr[bid]
    qa, da = sim.model.jnt_qposadr[j], sim.model.jnt_dofadr[j]
    if pos is not None:
        sim.data.qpos[qa : qa + 3] = pos
    if quat is not None:
        sim.data.qpos[qa + 3 : qa + 7] = quat
    if qvel is not None:
        sim.data.qvel[da : da + 6] = qvel


def _no_added_mass(p, **kw):
    return dataclasses.replace(p, added_mass=(0.0,) * 6, **kw)


# --------------------------------------------------------------------------- restoring forces
@pytest.mark.parametrize("vehicle", ["auv", "usv", "usv_deep"])
def test_buoyancy_equals_rho_g_v_at_the_centre_of_buoyancy(vehicle):
    sim = _auv_sim()
    if vehicle == "auv":
        name, p = "auv0", BLUEROV2_HEAVY
        qf = _native_qfrc(sim, name)
        expected = RHO * G * p.volume_m3
        cob = np.asarray(p.r_cob_body_m)
    else:
        name, p = "usv", OTTER_USV
        # keels submerged 6 cm (inside the section polynomial) or 20 cm (wall-sided above T)
        s = 0.06 if vehicle == "usv" else 0.20
        cols = np.asarray(p.columns_body_m)
        keel = cols[0, 2]
        _set_free(sim, name, pos=(100, 100, -keel - s), quat=(1, 0, 0, 0), qvel=np.zeros(6))
        qf = _native_qfrc(sim, name)
        # independent: integrate each column's section a(h) numerically
        h = np.linspace(0.0, s, 20001)
        T = p.section_height_m
        vols, moms = [], []
        for k in range(len(cols)):
            e = np.minimum(h, T) / T
            a = p.column_area_m2[k] * np.polynomial.polynomial.polyval(e, p.column_sections[k])
            vols.append(np.trapezoid(a, h))
            moms.append(np.trapezoid(a * h, h))
        vols, moms = np.array(vols), np.array(moms)
        expected = RHO * G * vols.sum()
        cob = np.array([(vols * cols[:, 0]).sum(), (vols * cols[:, 1]).sum(),
                        (vols * keel + moms).sum()]) / vols.sum()
    assert qf[2] == pytest.approx(expected, rel=1e-7)
    np.testing.assert_allclose(qf[:2], 0.0, atol=1e-9)
    # moment about the body origin = r_B x F (upright: body = world axes)
    np.testing.assert_allclose(qf[3:], np.cross(cob, [0, 0, expected]), atol=1e-6)


@pytest.mark.parametrize("roll_rad", [0.1, 0.4, -0.7])
def test_restoring_moment_of_a_tilted_auv(roll_rad):
    sim = _auv_sim()
    quat = np.array([np.cos(roll_rad / 2), np.sin(roll_rad / 2), 0, 0])
    _set_free(sim, "auv0", quat=quat, qvel=np.zeros(6))
    qf = _native_qfrc(sim, "auv0")
    bg = BLUEROV2_HEAVY.r_cob_body_m[2]
    # Fossen eq. 4.16 with z_G = 0: K = -rho g V z_B sin(phi) about the body x axis.
    assert qf[3] == pytest.approx(-RHO * G * BLUEROV2_HEAVY.volume_m3 * bg * np.sin(roll_rad),
                                  rel=1e-9)
    np.testing.assert_allclose(qf[4:], 0.0, atol=1e-9)


def test_neutrally_trimmed_auv_stays_put_for_60_s():
    sim = _auv_sim()
    assert sim.model.body_mass[sim.hydro.body_ids["auv0"]] == pytest.approx(
        RHO * BLUEROV2_HEAVY.volume_m3, rel=1e-9)
    start = sim.data.xpos[sim.hydro.body_ids["auv0"]].copy()
    for _ in range(60):
        sim.advance(1.0)
    drift = np.linalg.norm(sim.data.xpos[sim.hydro.body_ids["auv0"]] - start)
    assert drift < 1e-6


# --------------------------------------------------------------------------- damping
@pytest.mark.parametrize("vehicle", ["auv0", "usv"])
def test_damping_always_dissipates(vehicle):
    sim = Simulation(SceneConfig(n_auvs=1))
    sim.hydro.close()
    sim.hydro = Hydrodynamics(sim.model, {"usv": _no_added_mass(OTTER_USV),
                                          "auv0": _no_added_mass(BLUEROV2_HEAVY)},
                              ocean=OceanSnapshot(current_world=[0.3, -0.2, 0.0]))
    sim.reset()
    rng = np.random.default_rng(1)
    for _ in range(50):
        quat = rng.normal(size=4) * [1, 0.1, 0.1, 1]
        _set_free(sim, vehicle, quat=quat / np.linalg.norm(quat), qvel=np.zeros(6))
        sim.data.qvel[:] = 0.0
        # still-water part at the same pose (buoyancy) removed -> velocity-dependent part only
        qf0 = _native_qfrc(sim, vehicle)
        qv = rng.normal(scale=[1, 1, 1, 0.5, 0.5, 0.5])
        _set_free(sim, vehicle, qvel=qv)
        qf = _native_qfrc(sim, vehicle)
        _, parts = reference.body_wrench_terms(sim.model, sim.data, sim.hydro, vehicle)
        nu_r = parts["relative_velocity_body"]
        assert parts["damping_body"] @ nu_r <= 0.0
        # power of the drag on the motion relative to the water: with the current moving the
        # water, what dissipates is the relative motion (force . relative velocity)
        bid = sim.hydro.body_ids[vehicle]
        R = sim.data.xmat[bid].reshape(3, 3)
        v_rel_world_gen = np.concatenate([R @ nu_r[:3], nu_r[3:]])
        f = qf - qf0
        power = f[:3] @ v_rel_world_gen[:3] + f[3:] @ nu_r[3:]
        assert power <= 1e-12


@pytest.mark.parametrize("dof", [0, 1, 2])
def test_quadratic_damping_quadruples_at_double_relative_speed(dof):
    p = _no_added_mass(BLUEROV2_HEAVY, linear_damping=(0.0,) * 6)
    sim = _auv_sim(params=p)
    forces = []
    for speed in (0.4, 0.8):
        qv = np.zeros(6)
        qv[dof] = speed
        _set_free(sim, "auv0", quat=(1, 0, 0, 0), qvel=qv)
        f = _native_qfrc(sim, "auv0")[dof]
        if dof == 2:
            f -= RHO * G * p.volume_m3  # remove buoyancy
        forces.append(f)
    assert forces[1] == pytest.approx(4.0 * forces[0], rel=1e-12)
    assert forces[0] == pytest.approx(-p.quadratic_damping[dof] * 0.4**2, rel=1e-12)


def test_terminal_surge_speed_is_the_root_of_the_damping_law():
    sim = _auv_sim()
    force = 30.0  # N, applied at the centre of gravity along the body x (= world x) axis
    bid = sim.hydro.body_ids["auv0"]
    sim.data.xfrc_applied[bid, 0] = force
    for _ in range(60):
        sim.advance(1.0)
    dl, dq = BLUEROV2_HEAVY.linear_damping[0], BLUEROV2_HEAVY.quadratic_damping[0]
    u_terminal = (-dl + np.sqrt(dl * dl + 4 * dq * force)) / (2 * dq)
    assert sim.data.qvel[sim.hydro.dof_adr["auv0"]] == pytest.approx(u_terminal, rel=1e-3)


def test_unpowered_auv_drifts_with_a_uniform_current():
    current = np.array([0.5, -0.3, 0.0])
    sim = _auv_sim(sea=UniformCurrent(current))
    for _ in range(60):
        sim.advance(1.0)
    a = sim.hydro.dof_adr["auv0"]
    np.testing.assert_allclose(sim.data.qvel[a : a + 3], current, atol=5e-3)


# --------------------------------------------------------------------------- added mass
@pytest.mark.parametrize("dof", [0, 1, 2])
def test_initial_acceleration_under_a_step_force_includes_added_mass(dof):
    sim = _auv_sim()
    bid = sim.hydro.body_ids["auv0"]
    force = 20.0
    sim.data.xfrc_applied[bid, dof] = force
    dt = sim.timestep_s
    n = 10
    mujoco.mj_step(sim.model, sim.data, nstep=n)
    a = sim.data.qvel[sim.hydro.dof_adr["auv0"] + dof] / (n * dt)
    m = sim.model.body_mass[bid]
    expected = force / (m + BLUEROV2_HEAVY.added_mass[dof])
    assert a == pytest.approx(expected, rel=0.05)
    # and the step is nowhere near F/m (no added mass)
    assert abs(a - force / m) > 0.1 * force / m


def test_added_mass_is_stable_at_the_timestep_with_heave_added_mass_above_body_mass():
    assert BLUEROV2_HEAVY.added_mass[2] > 13.735
    sim = _auv_sim(timestep=0.01)
    rng = np.random.default_rng(3)
    for _ in range(20):
        sim.advance(1.0, ctrl=rng.uniform(-40, 51, size=sim.model.nu))
    assert np.abs(sim.data.qvel).max() < 5.0


# --------------------------------------------------------------------------- the USV
def test_usv_floats_at_its_design_draft_and_heaves_with_eta():
    sim = Simulation(SceneConfig(n_auvs=1))
    sim.reset()
    bid = sim.hydro.body_ids["usv"]
    for _ in range(20):
        sim.advance(1.0)
    # Otter's hydrostatics (otter.py): the CO on the still waterline, level, with the keels
    # at the draft T = m / (rho 2 C_b B_pont L) = 0.134 m.
    mass = sim.model.body_mass[bid]
    draft = mass / (RHO * 2 * 0.4 * 0.25 * 2.0)
    assert -OTTER_USV.columns_body_m[0][2] == pytest.approx(draft, rel=1e-9)
    z_design = 0.0
    assert sim.data.xpos[bid, 2] == pytest.approx(z_design, abs=1e-4)
    np.testing.assert_allclose(sim.data.xquat[bid], [1, 0, 0, 0], atol=1e-6)
    # a prescribed uniform rise of the surface by 0.5 m lifts it by 0.5 m
    ones = np.ones((3, 3))
    t0 = sim.data.time
    sim.hydro.set_ocean(OceanSnapshot(grid_origin_m=(0, 0), grid_spacing_m=(100, 100),
                                      grid_t_s=(t0, t0 + 1e6), u0=0 * ones, v0=0 * ones,
                                      eta0=0.5 * ones, u1=0 * ones, v1=0 * ones,
                                      eta1=0.5 * ones))
    for _ in range(20):
        sim.advance(1.0, refresh_ocean=False)
    assert sim.data.xpos[bid, 2] == pytest.approx(z_design + 0.5, abs=1e-3)


def test_usv_follows_a_slow_swell():
    """Surface oscillating at 0.2 rad/s (period 31 s, far below the 7.5 rad/s heave
    resonance): the hull heave follows eta with near-unit gain."""
    sim = Simulation(SceneConfig(n_auvs=1))
    sim.reset()
    bid = sim.hydro.body_ids["usv"]
    ones = np.ones((3, 3))
    zs, etas = [], []
    z_rest = None
    for k in range(60):
        t0, t1 = float(k), float(k + 1)
        e0, e1 = 0.8 * np.sin(0.2 * t0), 0.8 * np.sin(0.2 * t1)
        sim.hydro.set_ocean(OceanSnapshot(grid_origin_m=(0, 0), grid_spacing_m=(100, 100),
                                          grid_t_s=(t0, t1), u0=0 * ones, v0=0 * ones,
                                          eta0=e0 * ones, u1=0 * ones, v1=0 * ones,
                                          eta1=e1 * ones))
        sim.advance(1.0, refresh_ocean=False)
        if z_rest is None:
            z_rest = sim.data.xpos[bid, 2] - e1
        zs.append(sim.data.xpos[bid, 2])
        etas.append(e1)
    np.testing.assert_allclose(np.array(zs) - z_rest, etas, atol=0.05)


# --------------------------------------------------------------------------- native kernel
def _random_ocean(rng, t):
    g = lambda: rng.normal(scale=0.3, size=(51, 51))  # noqa: E731
    return OceanSnapshot(
        current_world=rng.normal(scale=0.2, size=3), grid_origin_m=(0, 0),
        grid_spacing_m=(4, 4), grid_t_s=(t - 0.4, t + 0.6), u0=g(), v0=g(), eta0=g(),
        u1=g(), v1=g(), eta1=g(),
        vortices=[[100, 95, 0.1, -0.05, 80.0, 15.0], [60, 130, 0.0, 0.1, -50.0, 10.0]],
        vortex_decay_depth_m=60.0,
        waves=draw_components(WindSeaConfig(hs_m=2.0, tp_s=6.0), 120.0,
                              np.random.RandomState(int(rng.integers(1 << 30)))),
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_native_kernel_equals_numpy_reference(seed):
    rng = np.random.default_rng(seed)
    sim = Simulation(SceneConfig(n_auvs=3))
    sim.reset()
    d = sim.data
    d.time = 12.3
    for name in sim.hydro.vehicles:
        q = rng.normal(size=4)
        z = 0.02 if name == "usv" else rng.uniform(-30, -0.1)
        _set_free(sim, name, pos=(rng.uniform(0, 200), rng.uniform(0, 200), z),
                  quat=q / np.linalg.norm(q), qvel=rng.normal(size=6))
    d.qacc_warmstart[:] = rng.normal(size=sim.model.nv)
    sim.hydro.set_ocean(_random_ocean(rng, d.time))
    mujoco.mj_kinematics(sim.model, d)
    mujoco.mj_comPos(sim.model, d)
    d.qfrc_passive[:] = 0.0
    sim.hydro.apply(d)
    ref = reference.passive_forces(sim.model, d, sim.hydro)
    np.testing.assert_allclose(d.qfrc_passive, ref, rtol=0, atol=1e-9)
    assert np.abs(ref).max() > 1.0  # the comparison is not vacuous


def test_callback_adds_to_qfrc_passive_and_is_idempotent():
    sim = _auv_sim(sea=UniformCurrent([0.4, 0.0, 0.0]))
    sim.refresh_ocean(1.0)
    mujoco.mj_forward(sim.model, sim.data)
    first = sim.data.qfrc_passive.copy()
    mujoco.mj_forward(sim.model, sim.data)
    np.testing.assert_array_equal(sim.data.qfrc_passive, first)
    assert np.abs(first).max() > 0.0


def _trajectory(sim, steps, seed):
    rng = np.random.RandomState(seed)
    out = []
    for _ in range(steps):
        sim.advance(0.5, ctrl=rng.uniform(-30, 40, size=sim.model.nu))
        out.append(sim.data.qpos.copy())
    return np.array(out)


def test_two_models_in_one_process_stay_independent():
    def make(current):
        s = Simulation(SceneConfig(n_auvs=2), sea=UniformCurrent(current))
        s.reset()
        return s

    alone_a = _trajectory(make([0.3, 0, 0]), 20, 0)
    alone_b = _trajectory(make([0, -0.5, 0]), 20, 1)
    a, b = make([0.3, 0, 0]), make([0, -0.5, 0])
    ra, rb = np.random.RandomState(0), np.random.RandomState(1)
    ta, tb = [], []
    for _ in range(20):
        a.advance(0.5, ctrl=ra.uniform(-30, 40, size=a.model.nu))
        b.advance(0.5, ctrl=rb.uniform(-30, 40, size=b.model.nu))
        ta.append(a.data.qpos.copy())
        tb.append(b.data.qpos.copy())
    np.testing.assert_array_equal(np.array(ta), alone_a)
    np.testing.assert_array_equal(np.array(tb), alone_b)


def test_install_restores_the_previous_callback_and_unregisters():
    before = registered_model_count()
    sim = _auv_sim()
    assert registered_model_count() == before + 1
    assert mujoco.get_mjcb_passive() is not None
    sim.close()
    assert registered_model_count() == before
    with callback_installed() as fn:
        assert mujoco.get_mjcb_passive() is fn
    if before == 0:
        assert mujoco.get_mjcb_passive() is None


def test_an_unregistered_model_gets_no_hydro_forces():
    sim = _auv_sim()  # keeps the callback installed
    other = build_scene(SceneConfig(n_auvs=1))
    d = mujoco.MjData(other)
    mujoco.mj_forward(other, d)
    np.testing.assert_array_equal(d.qfrc_passive, 0.0)
    assert sim.hydro.model is not other


# --------------------------------------------------------------------------- scenes
def _scene_files():
    return sorted(models_dir().glob("*/scene*.xml"))


@pytest.mark.parametrize("path", _scene_files(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_scene_xml_compiles_and_steps_under_random_thrusts(path: Path):
    model = mujoco.MjModel.from_xml_path(str(path))
    sim = Simulation(model=model)
    sim.reset()
    rng = np.random.RandomState(0)
    lo, hi = model.actuator_ctrlrange.T
    for _ in range(10):
        sim.advance(0.5, ctrl=rng.uniform(lo, hi))
    assert all(sim.data.warning[w].number == 0 for w in range(len(sim.data.warning)))


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_built_scenes_compile_with_named_vehicles(n):
    model = build_scene(SceneConfig(n_auvs=n))
    names = [model.body(i).name for i in range(model.nbody)]
    assert names == ["world", "usv"] + [f"auv{k}" for k in range(n)]
    assert model.opt.density == 0 and model.opt.viscosity == 0
    assert model.nu == 2 + 8 * n
    assert all(model.actuator(i).name.startswith(("usv_", "auv")) for i in range(model.nu))
    seabed = model.geom("seabed")
    assert seabed.pos[2] == -120.0


def test_halving_the_timestep_changes_a_60_s_trajectory_by_under_1_percent():
    def run(dt):
        sim = _auv_sim(sea=UniformCurrent([0.2, 0.1, 0.0]), timestep=dt)
        ctrl = np.zeros(sim.model.nu)
        ctrl[2:6] = [30, 30, 25, 25]  # auv0 horizontal thrusters: surge and some yaw
        ctrl[6:10] = [-2.0, -2.0, 2.0, 2.0]  # keep the pitch trimmed against the thrust
        path = []
        for _ in range(60):
            sim.advance(1.0, ctrl=ctrl)
            path.append(sim.data.xpos[sim.hydro.body_ids["auv0"]].copy())
        return np.array(path)

    coarse, fine = run(0.01), run(0.005)
    travelled = np.linalg.norm(np.diff(fine, axis=0), axis=1).sum()
    assert travelled > 10.0
    assert np.abs(coarse - fine).max() < 0.01 * travelled


# --------------------------------------------------------------------------- bad input
def test_a_body_without_hydrodynamic_parameters_is_refused():
    model = build_scene(SceneConfig(n_auvs=2))
    params = default_vehicle_params(model)
    del params["auv1"]
    with pytest.raises(ValueError, match="auv1"):
        Hydrodynamics(model, params)


def test_negative_mass_or_volume_is_refused():
    with pytest.raises(ValueError, match="volume_m3"):
        dataclasses.replace(BLUEROV2_HEAVY, volume_m3=-0.01)
    with pytest.raises(ValueError, match="added_mass"):
        dataclasses.replace(BLUEROV2_HEAVY, added_mass=(1, 1, -1, 0, 0, 0))
    model = build_scene(SceneConfig(n_auvs=1))
    model.body_mass[model.body("auv0").id] = -1.0
    with pytest.raises(ValueError, match="auv0.*mass"):
        Hydrodynamics(model, default_vehicle_params(model))


@pytest.mark.parametrize("n", [0, 5, -1, 2.5])
def test_n_auvs_outside_1_to_4_is_refused(n):
    with pytest.raises(ValueError, match="n_auvs"):
        SceneConfig(n_auvs=n)


def test_a_diverging_state_is_raised_not_passed_on():
    sim = _auv_sim()
    sim.data.qvel[sim.hydro.dof_adr["auv0"]] = np.nan
    with pytest.raises(SimulationDiverged):
        sim.advance(0.1)


def test_a_missing_model_file_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("USVAUV_MJ_MODELS", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="bluerov2"):
        build_scene(SceneConfig(n_auvs=1))


def test_rigid_body_params_validate_shapes():
    with pytest.raises(ValueError, match="linear_damping"):
        RigidBodyHydro(volume_m3=0.01, height_m=0.2, r_cob_body_m=(0, 0, 0),
                       added_mass=(0,) * 6, linear_damping=(1, 2), quadratic_damping=(0,) * 6)


def test_the_usv_model_carries_the_usbl_array_the_simulator_uses():
    from usvauv_mj.sensing import UsblConfig

    m = mujoco.MjModel.from_xml_path(str(models_dir() / "usv" / "usv.xml"))
    cfg = UsblConfig()
    np.testing.assert_allclose(m.site("usbl").pos, cfg.array_offset_body_m, atol=1e-12)
    centre = m.site("usbl").pos
    offsets = np.array([m.site(f"usbl_h{i}").pos - centre for i in range(4)])
    # four hydrophones at +-d/2 on x and y, just below the transducer centre
    np.testing.assert_allclose(np.sort(np.abs(offsets[:, :2]).max(axis=1)), [cfg.spacing_m / 2] * 4)


def test_bench_physics_runs_and_restores_every_callback(capsys):
    """The benchmark toggles the process-global callbacks per run; afterwards the callbacks
    are what they were before (other live simulations of this process keep theirs)."""
    import gc

    from usvauv_mj.apps.bench.throughput import bench_physics

    gc.collect()

    def getters():
        return [ctypes.cast(f(), ctypes.c_void_p).value if f() is not None else None
                for f in (mujoco.get_mjcb_passive, mujoco.get_mjcb_act_dyn,
                          mujoco.get_mjcb_act_gain)]

    before = getters()
    res = bench_physics(steps=200, numpy_steps=10, repeats=1)
    gc.collect()
    assert res["hydro_over_bare"] > 0 and res["bare_without_actuator_callbacks_steps_per_s"] > 0
    assert getters() == before
    assert "x bare" in capsys.readouterr().out
