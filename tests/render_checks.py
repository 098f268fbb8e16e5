"""Renders what tests/test_rendering.py checks, in a process whose MUJOCO_GL the test chose.

Run as ``MUJOCO_GL=egl python tests/render_checks.py OUT.json``: dm_control picks its GL
backend when it is first imported, and the package never sets MUJOCO_GL, so the rendering
tests run here, in a child process, and read the measurements back.
"""

from __future__ import annotations

import json
import sys

import mujoco
import numpy as np

from usvauv_mj import suite
from usvauv_mj.policies import make_policy
from usvauv_mj.rendering import visuals

H, W = 96, 128


def _env(seed: int = 0, n: int = 2):
    return suite.load("usv_auv", "data_collection",
                      task_kwargs=dict(n_auvs=n, sea="extreme", random=seed))


def overview(env) -> dict:
    img = env.physics.render(H, W, camera_id="overview").astype(float)
    from dm_control.mujoco.wrapper import MjvOption

    opt = MjvOption()
    opt.geomgroup[:] = 0  # nothing of the model, no decorations: the empty scene (sky)
    empty = visuals.render(env.physics, H, W, "overview", source=None,
                           scene_option=opt).astype(float)
    diff = np.abs(img - empty).max(axis=-1)
    return {"std": float(img.std()), "empty_std": float(empty.std()),
            "mean_abs_diff": float(diff.mean()), "changed_share": float((diff > 30).mean())}


def auv_share(env) -> dict:
    seg = env.physics.render(H, W, camera_id="auv0_track", segmentation=True)
    m = visuals.render_twin(env.physics).model.ptr  # the drawn model: geoms of the visuals
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "auv0")
    geom = seg[..., 0]
    is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    auv = np.zeros_like(is_geom)
    auv[is_geom] = m.geom_bodyid[geom[is_geom]] == body
    rows, cols = np.nonzero(auv)
    return {"share": float(auv.mean()),
            "centre": [float(rows.mean() / H), float(cols.mean() / W)] if rows.size else None}


def water_probe(env, policy, ts, x0: float = 30.0, y0: float = 170.0) -> dict:
    """The rendered surface height above (x0, y0) against eta there, at several times."""
    # transparent geoms write no depth: make the water opaque for the probe (its shape is what
    # is measured here, not its colour)
    alpha, visuals.WATER_ALPHA = visuals.WATER_ALPHA, 1.0
    out = []
    for _ in range(3):
        for _ in range(8):
            ts = env.step(policy(ts))
        t = float(env.physics.data.time)
        eta = float(visuals.SceneVisuals.elevation(env.task.sea, np.array([x0]),
                                                   np.array([y0]), t)[0])
        dist = 30.0
        depth = env.physics.render(33, 33, camera_id=dict(lookat=(x0, y0, 0.0), distance=dist,
                                                          azimuth=0.0, elevation=-89.99),
                                   depth=True)
        out.append({"t": t, "eta": eta, "rendered": dist - float(depth[16, 16])})
    visuals.WATER_ALPHA = alpha
    return {"probes": out}, ts


def node_colour(env, policy, ts) -> dict:
    """A full node's colour before and after AUV 0 empties it (the task's own service)."""
    task = env.task
    net = task.network
    node = int(net.target[0])
    net.buffers[node] = net.config.capacity_units
    p = net.positions[node]

    def colour() -> list[float]:
        img = env.physics.render(65, 65, camera_id=dict(lookat=tuple(p), distance=15.0,
                                                        azimuth=0.0, elevation=-89.99))
        # a ring 2-4 m from the node: its service disc, clear of the beacon and the target ring
        yy, xx = np.mgrid[:65, :65]
        r = np.hypot(yy - 32, xx - 32)
        return img[(r > 10) & (r < 18)].reshape(-1, 3).mean(axis=0).tolist()

    before = colour()
    fill_before = float(net.buffers[node] / net.config.capacity_units)
    for _ in range(600):
        ts = env.step(policy(ts))
        if net.buffers[node] == 0.0 or ts.last():
            break
    fill_after = float(net.buffers[node] / net.config.capacity_units)
    return {"node": node, "fill_before": fill_before, "fill_after": fill_after,
            "rgb_before": before, "rgb_after": colour()}, ts


def no_effect_on_the_episode() -> dict:
    """The same seed without rendering, rendering every step, and rendering inside the steps
    at every autopilot tick (as a 10 Hz video does): identical states and rewards."""
    runs = []
    for render in ("none", "steps", "ticks"):
        env = _env(seed=5)
        policy = make_policy("greedy", 2, 5)
        if render == "ticks":
            env.physics.simulation.add_observer(
                lambda sim, env=env: env.physics.render(48, 64, camera_id="usv_track"))
        ts = env.reset()
        rewards = []
        for _ in range(10):
            ts = env.step(policy(ts))
            rewards.append(ts.reward.tolist())
            if render == "steps":
                env.physics.render(48, 64, camera_id="overview")
                env.physics.render(48, 64, camera_id="auv0_fpv")
        runs.append((env.physics.data.qpos.copy(), rewards))
    return {"qpos_equal": all(bool(np.array_equal(runs[0][0], r[0])) for r in runs[1:]),
            "rewards_equal": all(runs[0][1] == r[1] for r in runs[1:])}


def fpv_view() -> dict:
    """What AUV 0's camera sees with AUV 1 8 m ahead at its depth and a node 20 m ahead on
    the seabed: shares of the frame that are seabed and AUV 1, the seabed's texture, and the
    pixels the node changes."""
    env = _env(seed=2)
    env.reset()
    task, phys = env.task, env.physics
    p0 = phys.auv_positions()[0]
    p0[:2] = (60.0, 100.0)
    phys.set_auv_positions(np.array([p0, p0 + (8.0, 0.0, 0.0)]))
    mujoco.mj_forward(phys.model.ptr, phys.data.ptr)
    net = task.network
    net.positions = net.positions.copy()
    net.positions[0, :2] = p0[:2] + (20.0, 0.0)
    h, w = 120, 160
    seg = phys.render(h, w, camera_id="auv0_fpv", segmentation=True)
    m = visuals.render_twin(phys).model.ptr
    is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    names = np.full(seg.shape[:2], "", dtype=object)
    names[is_geom] = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g)) or ""
                      for g in seg[..., 0][is_geom]]
    auv1_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "auv1")
    auv1 = np.zeros(seg.shape[:2], bool)
    auv1[is_geom] = m.geom_bodyid[seg[..., 0][is_geom]] == auv1_body
    seabed = names == "seabed_relief"
    rgb = phys.render(h, w, camera_id="auv0_fpv").astype(float)
    bare = visuals.render(phys, h, w, "auv0_fpv", source=None).astype(float)
    node_px = int((np.abs(rgb - bare).max(axis=-1) > 25).sum())
    return {"seabed_share": float(seabed.mean()), "auv1_pixels": int(auv1.sum()),
            "seabed_std": float(rgb[seabed].std()), "node_pixels": node_px}


def gymnasium_frame() -> dict:
    """The Gymnasium wrapper's rgb_array frame is the render path's frame, pixel for pixel."""
    from usvauv_mj.rendering.video import render_frame
    from usvauv_mj.wrappers.gymnasium_api import DataCollectionEnv

    env = DataCollectionEnv(sea="extreme", seed=3, render_mode="rgb_array")
    env.reset(seed=3)
    for _ in range(2):
        env.step(np.zeros(2, np.float32))
    frame = env.render()
    same = render_frame(env.dm_env, "overview", 480, 640)
    env.close()
    return {"shape": list(frame.shape), "dtype": str(frame.dtype),
            "equal": bool(np.array_equal(frame, same)), "std": float(frame.std())}


def main(path: str) -> None:
    env = _env()
    policy = make_policy("greedy", 2, 0)
    ts = env.reset()
    for _ in range(3):
        ts = env.step(policy(ts))
    res = {"overview": overview(env), "auv0_track": auv_share(env)}
    res["water"], ts = water_probe(env, policy, ts)
    res["node"], ts = node_colour(env, policy, ts)
    res["episode"] = no_effect_on_the_episode()
    res["fpv"] = fpv_view()
    res["gymnasium"] = gymnasium_frame()
    with open(path, "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1])
