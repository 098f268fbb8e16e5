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
    """The same seed with and without rendering every step: identical states and rewards."""
    runs = []
    for render in (False, True):
        env = _env(seed=5)
        policy = make_policy("greedy", 2, 5)
        ts = env.reset()
        rewards = []
        for _ in range(10):
            ts = env.step(policy(ts))
            rewards.append(ts.reward.tolist())
            if render:
                env.physics.render(48, 64, camera_id="overview")
                env.physics.render(48, 64, camera_id="auv0_fpv")
        runs.append((env.physics.data.qpos.copy(), rewards))
    return {"qpos_equal": bool(np.array_equal(runs[0][0], runs[1][0])),
            "rewards_equal": runs[0][1] == runs[1][1]}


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
    with open(path, "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1])
