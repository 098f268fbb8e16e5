"""The visual models change nothing physical, and sit where the physics says (no GL needed)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from usvauv_mj.control.allocation import BLUEROV2_HEAVY_THRUSTERS
from usvauv_mj.hydro.native import Hydrodynamics
from usvauv_mj.rendering.video import camera_choices, check_camera
from usvauv_mj.rendering.visuals import SceneVisuals, fill_rgba
from usvauv_mj.scene import SceneConfig, build_scene_xml, models_dir
from usvauv_mj.scene.world import OVERVIEW_CAMERA, WATER_GEOM
from usvauv_mj.sim import default_vehicle_params


def _visual_geoms(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom)
            if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0]


def _without_visuals(xml: str) -> mujoco.MjModel:
    """The same scene with every non-colliding geom, camera and light deleted."""
    spec = mujoco.MjSpec.from_string(xml)
    for g in list(spec.geoms):
        if g.contype == 0 and g.conaffinity == 0:
            spec.delete(g)
    for c in list(spec.cameras) + list(spec.lights):
        spec.delete(c)
    return spec.compile()


@pytest.mark.parametrize("n", [1, 4])
def test_visual_geoms_change_no_mass_inertia_or_hydro_parameter(n):
    xml = build_scene_xml(SceneConfig(n_auvs=n, visuals=True))
    full = mujoco.MjModel.from_xml_string(xml)
    bare = _without_visuals(xml)
    visual = _visual_geoms(full)
    # the AUV's frame, tubes, foam, 8 ducts ... and the USV's hulls, deck, mast, USBL: many
    assert len(visual) >= 20 * n + 12
    assert full.ngeom - bare.ngeom == len(visual)
    for g in visual:
        assert full.geom_group[g] <= 2, "visual geoms are in a group drawn by default"
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass",
                  "dof_armature", "actuator_gear", "site_pos", "site_quat"):
        np.testing.assert_array_equal(getattr(full, field), getattr(bare, field), err_msg=field)
    assert default_vehicle_params(full) == default_vehicle_params(bare)


def test_visual_geoms_leave_a_trajectory_bit_identical():
    xml = build_scene_xml(SceneConfig(n_auvs=2, visuals=True))
    models = [mujoco.MjModel.from_xml_string(xml), _without_visuals(xml)]
    hydros = [Hydrodynamics(m, default_vehicle_params(m)) for m in models]
    rng = np.random.default_rng(3)
    lo, hi = models[0].actuator_ctrlrange.T
    ctrls = rng.uniform(lo, hi, size=(20, models[0].nu)) * 0.5
    finals = []
    try:
        for m in models:
            d = mujoco.MjData(m)
            for c in ctrls:
                d.ctrl[:] = c
                mujoco.mj_step(m, d, 10)
            finals.append(d.qpos.copy())
    finally:
        for h in hydros:
            h.close()
    np.testing.assert_array_equal(finals[0], finals[1])


def _obj_vertices(path: Path) -> np.ndarray:
    return np.array([[float(v) for v in line.split()[1:4]]
                     for line in path.read_text().splitlines() if line.startswith("v ")])


def _quat_mat(q) -> np.ndarray:
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, np.asarray(q, float))
    return r.reshape(3, 3)


def test_the_eight_t200_ducts_sit_on_the_allocators_sites_and_directions():
    m = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=1, visuals=True)))
    obj = _obj_vertices(models_dir() / "bluerov2" / "assets" / "t200.obj")
    layout = BLUEROV2_HEAVY_THRUSTERS
    for i in range(8):
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"auv0_duct{i}")
        s = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"auv0_thr{i}")
        assert g >= 0 and s >= 0
        mesh = m.geom_dataid[g]
        a, nv = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
        # the rendered vertices, in the body frame ...
        drawn = m.mesh_vert[a : a + nv] @ _quat_mat(m.geom_quat[g]).T + m.geom_pos[g]
        # ... are the OBJ's, placed with the allocator's position and thrust direction
        R_site = _quat_mat(m.site_quat[s])
        np.testing.assert_allclose(m.site_pos[s], layout.positions_m[i], atol=1e-9)
        np.testing.assert_allclose(R_site[:, 0], layout.directions[i], atol=1e-8)
        want = obj @ R_site.T + m.site_pos[s]
        d1 = np.min(np.linalg.norm(drawn[:, None] - want[None], axis=-1), axis=1)
        d2 = np.min(np.linalg.norm(want[:, None] - drawn[None], axis=-1), axis=1)
        assert d1.max() < 1e-5 and d2.max() < 1e-5, f"duct {i} is off its site"


@pytest.mark.parametrize("n", [1, 2, 4])
def test_the_scene_has_the_named_cameras(n):
    m = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=n, visuals=True)))
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(m.ncam)}
    assert names == set(camera_choices(n)) - {"grid"}
    assert OVERVIEW_CAMERA in names
    with pytest.raises(ValueError, match="auv2_fpv"):
        check_camera("auv2_fpv", 2)


def test_the_usv_carries_a_gps_mast_and_a_usbl_transducer_at_its_sites():
    m = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=1, visuals=True)))

    def gid(name):
        return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)

    def sid(name):
        return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)

    np.testing.assert_allclose(m.geom_pos[gid("usv_usbl_transducer")], m.site_pos[sid("usv_usbl")])
    assert m.site_pos[sid("usv_usbl")][2] < -0.2  # under the hull
    ant = m.geom_pos[gid("usv_gps_antenna")]
    np.testing.assert_allclose(ant[:2], m.site_pos[sid("usv_gps")][:2])
    assert abs(ant[2] - m.site_pos[sid("usv_gps")][2]) < 0.02
    for side in ("left", "right"):
        assert m.geom_type[gid(f"usv_pontoon_{side}")] == mujoco.mjtGeom.mjGEOM_MESH


def test_the_water_surface_is_a_visual_height_field():
    m = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=1, visuals=True)))
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, WATER_GEOM)
    assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD
    assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
    assert m.geom_bodyid[g] == 0
    assert m.geom_rgba[g][3] < 1.0 or m.mat_rgba[m.geom_matid[g]][3] < 1.0  # see-through


def test_the_height_field_grid_covers_the_area_and_samples_the_sea():
    from usvauv_mj.hydro.seas import make_sea

    m = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=1, visuals=True)))
    v = SceneVisuals(m)
    xs, ys = v._grid
    assert xs.min() == pytest.approx(0.0) and xs.max() == pytest.approx(200.0)
    assert ys.min() == pytest.approx(0.0) and ys.max() == pytest.approx(200.0)
    sea = make_sea("extreme")
    sea.reset(np.random.RandomState(0), 0.0)
    sea.advance(0.0, 1.0)
    eta = SceneVisuals.elevation(sea, xs, ys, 0.5)
    assert eta.shape == xs.shape and np.ptp(eta) > 0.5  # waves, not a flat sheet
    np.testing.assert_allclose(eta[10, 20], sea.snapshot.eta_only(xs[10, 20], ys[10, 20], 0.5))


def test_node_colour_runs_from_green_empty_to_red_full():
    empty, half, full = fill_rgba(0.0), fill_rgba(0.5), fill_rgba(1.0)
    assert empty[1] > 0.8 > empty[0]
    assert full[0] > 0.9 and full[1] < 0.2
    assert half[0] > 0.9 and half[1] > 0.8


@pytest.mark.parametrize("n", [1, 3])
def test_the_physics_model_leaves_the_visuals_to_its_render_twin(n):
    """The environment steps a model without visual geoms, cameras or lights (they would cost
    it ~40 %); the render twin has the same state layout, bodies and actuators."""
    bare = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=n)))
    twin = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=n, visuals=True)))
    assert _visual_geoms(bare) == []
    assert bare.ncam == 0 and twin.ncam == 2 + 2 * n
    for f in ("nq", "nv", "nu", "na", "nbody", "nsite", "nsensor"):
        assert getattr(bare, f) == getattr(twin, f), f

    def names(m, obj, count):
        return [mujoco.mj_id2name(m, obj, i) for i in range(count)]

    assert names(bare, mujoco.mjtObj.mjOBJ_BODY, bare.nbody) == names(
        twin, mujoco.mjtObj.mjOBJ_BODY, twin.nbody)
    assert names(bare, mujoco.mjtObj.mjOBJ_ACTUATOR, bare.nu) == names(
        twin, mujoco.mjtObj.mjOBJ_ACTUATOR, twin.nu)
    for field in ("body_mass", "body_inertia", "body_pos", "site_pos", "actuator_gear",
                  "actuator_dynprm", "qpos0"):
        np.testing.assert_array_equal(getattr(bare, field), getattr(twin, field), err_msg=field)


def test_foxglove_draws_each_vehicle_with_its_mujoco_visual_shapes():
    from usvauv_mj.rendering.foxglove import vehicle_primitives

    m = mujoco.MjModel.from_xml_string(build_scene_xml(SceneConfig(n_auvs=1, visuals=True)))
    for body in ("usv", "auv0"):
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        geoms = [g for g in _visual_geoms(m) if m.geom_bodyid[g] == b]
        prims = vehicle_primitives(m, body)
        capsules = sum(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE for g in geoms)
        assert sum(len(v) for v in prims.values()) == len(geoms) + 2 * capsules
    auv = vehicle_primitives(m, "auv0")
    # the T200 meshes become their ducts: 100 mm cylinders along each thrust direction
    ducts = [c for c in auv["cylinders"] if abs(c["size"]["x"] - 0.100) < 0.002]
    assert len(ducts) == 8
    axes = []
    for c in ducts:
        q = c["pose"]["orientation"]
        axes.append(_quat_mat((q["w"], q["x"], q["y"], q["z"]))[:, 2])
    for d in BLUEROV2_HEAVY_THRUSTERS.directions:
        assert max(abs(float(np.dot(a, d))) for a in axes) > 0.999
    hulls = [c for c in vehicle_primitives(m, "usv")["cubes"]
             if sorted(c["size"].values())[-1] > 1.9]
    assert len(hulls) == 2  # the pontoons' 2 m boxes
    with pytest.raises(ValueError, match="auv7"):
        vehicle_primitives(m, "auv7")


def test_the_shipped_foxglove_layout_plots_fields_the_log_has(tmp_path):
    import json

    from usvauv_mj import suite
    from usvauv_mj.logging import McapLogger
    from usvauv_mj.logging.reader import read_log
    from usvauv_mj.policies import make_policy
    from usvauv_mj.rendering.foxglove import LAYOUT_FILE, make_layout

    layout = json.loads(LAYOUT_FILE.read_text())
    assert layout == make_layout()  # the file is the generator's output
    kinds = {k.split("!")[0] for k in layout["configById"]}
    assert {"3D", "Plot"} <= kinds
    env = suite.load("usv_auv", "data_collection", task_kwargs=dict(n_auvs=4, random=0))
    ts = env.reset()
    policy = make_policy("greedy", 4, 0)
    path = tmp_path / "ep.mcap"
    with McapLogger(path, env) as log:
        log.log_reset()
        for _ in range(2):
            ts = env.step(policy(ts))
            log.log_step()
    lg = read_log(path)
    for key, cfg in layout["configById"].items():
        if key.startswith("Plot"):
            for p in cfg["paths"]:
                topic, field = p["value"].split(".", 1)
                name, _, index = field.partition("[")
                msg = lg.topic(topic)[-1]
                assert name in msg, p["value"]
                if index:
                    assert int(index.rstrip("]")) < len(msg[name]), p["value"]
        else:
            for topic in cfg["topics"]:
                assert lg.topic(topic), topic
    scene = lg.topic("/scene")[0]["entities"]
    auv0 = next(e for e in scene if e["id"] == "auv0")
    assert len(auv0["cylinders"]) >= 8 and not any(
        c["size"] == {"x": 0.457, "y": 0.575, "z": 0.254} for c in auv0["cubes"])


def test_scene_config_visuals_must_be_a_bool():
    with pytest.raises(ValueError, match="visuals"):
        SceneConfig(visuals="yes")
