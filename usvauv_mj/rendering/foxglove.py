"""The vehicles' MuJoCo visuals as Foxglove scene primitives, and the shipped Foxglove layout.

:func:`vehicle_primitives` reads a body's visual geoms (``contype = conaffinity = 0``) from the
render twin's model and turns each into the Foxglove primitive of the same shape, in the body
frame (which ``/tf`` moves): box -> cube, sphere -> sphere, cylinder -> cylinder (Foxglove's
axis is z, as MuJoCo's), capsule -> cylinder + two spheres, mesh -> an indexed triangle list
of the mesh as MuJoCo compiled it. So ``/scene`` draws what the MuJoCo camera shows.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

__all__ = ["LAYOUT_FILE", "make_layout", "vehicle_primitives", "write_layout"]

LAYOUT_FILE = Path(__file__).resolve().parent / "foxglove_layout.json"
"""The Foxglove layout shipped with the package (3-D scene, positioning error, SDR, buffers)."""


def _pose(pos, quat_wxyz) -> dict:
    return {"position": {"x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2])},
            "orientation": {"x": float(quat_wxyz[1]), "y": float(quat_wxyz[2]),
                            "z": float(quat_wxyz[3]), "w": float(quat_wxyz[0])}}


def _color(rgba) -> dict:
    return {"r": float(rgba[0]), "g": float(rgba[1]), "b": float(rgba[2]), "a": float(rgba[3])}


def _vec(x, y, z) -> dict:
    return {"x": float(x), "y": float(y), "z": float(z)}


def _geom_rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    mat = model.geom_matid[g]
    return model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]


def vehicle_primitives(model: mujoco.MjModel, body: str) -> dict[str, list[dict]]:
    """Foxglove primitives (``cubes``, ``spheres``, ``cylinders``, ``triangles``) of the visual
    geoms of ``body``, posed in the body's frame.

    Args:
        model: a model with visuals (``SceneConfig(visuals=True)``).
        body: the body's name (``usv``, ``auv0``, ...).

    Raises:
        ValueError: no such body.
    """
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if b < 0:
        raise ValueError(f"no body {body!r} in the model")
    out: dict[str, list[dict]] = {"cubes": [], "spheres": [], "cylinders": [], "triangles": []}
    G = mujoco.mjtGeom
    for g in np.flatnonzero(model.geom_bodyid == b):
        if model.geom_contype[g] or model.geom_conaffinity[g]:
            continue  # a collision geom: not drawn
        pos, quat, size = model.geom_pos[g], model.geom_quat[g], model.geom_size[g]
        color, t = _color(_geom_rgba(model, g)), int(model.geom_type[g])
        if t == int(G.mjGEOM_BOX):
            out["cubes"].append({"pose": _pose(pos, quat), "size": _vec(*(2 * size)),
                                 "color": color})
        elif t == int(G.mjGEOM_SPHERE):
            d = 2 * size[0]
            out["spheres"].append({"pose": _pose(pos, quat), "size": _vec(d, d, d),
                                   "color": color})
        elif t in (int(G.mjGEOM_CYLINDER), int(G.mjGEOM_CAPSULE)):
            d = 2 * size[0]
            out["cylinders"].append({"pose": _pose(pos, quat), "size": _vec(d, d, 2 * size[1]),
                                     "bottom_scale": 1.0, "top_scale": 1.0, "color": color})
            if t == int(G.mjGEOM_CAPSULE):
                R = np.zeros(9)
                mujoco.mju_quat2Mat(R, quat)
                axis = R.reshape(3, 3)[:, 2] * size[1]
                for end in (pos + axis, pos - axis):
                    out["spheres"].append({"pose": _pose(end, quat), "size": _vec(d, d, d),
                                           "color": color})
        elif t == int(G.mjGEOM_MESH):
            mesh = model.geom_dataid[g]
            va, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            fa, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
            verts = np.round(model.mesh_vert[va : va + nv], 5)
            faces = model.mesh_face[fa : fa + nf].ravel()
            out["triangles"].append({
                "pose": _pose(pos, quat), "points": [_vec(*v) for v in verts.tolist()],
                "color": color, "colors": [], "indices": faces.astype(int).tolist()})
    return out


def _plot(title: str, paths: list[tuple[str, str]]) -> dict:
    return {"title": title, "paths": [{"value": v, "enabled": True, "label": label,
                                       "timestampMethod": "receiveTime"} for v, label in paths],
            "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True,
            "legendDisplay": "floating", "isSynced": True, "xAxisVal": "timestamp"}


def make_layout(n_auvs: int = 4, n_nodes: int = 30) -> dict:
    """The Foxglove layout (the format of Foxglove's "Export layout"): a 3-D panel on
    ``/scene`` and ``/tf`` beside plots of the USBL positioning error per AUV, the SDR and
    SSN, and the node buffers. Message times are simulated time (the log time)."""
    three_d = {
        "cameraState": {"distance": 260.0, "perspective": True, "phi": 55.0,
                        "thetaOffset": 35.0, "target": [100.0, 100.0, -60.0],
                        "targetOffset": [0.0, 0.0, 0.0], "targetOrientation": [0.0, 0.0, 0.0, 1.0],
                        "fovy": 45.0, "near": 0.5, "far": 5000.0},
        "followMode": "follow-none", "followTf": "world",
        "scene": {"enableStats": False, "backgroundColor": "#1b2a38"},
        "transforms": {"labelSize": 0.5, "axisScale": 2.0},
        "topics": {t: {"visible": True} for t in
                   ("/scene", "/usv/path", "/localisation/estimates", "/planning/waypoint")},
        "layers": {"grid": {"visible": False, "layerId": "foxglove.Grid"}},
    }
    config = {
        "3D!usvauv": three_d,
        "Plot!error": _plot("USBL positioning error (m)", [
            (f"/localisation.error_m[{k}]", f"AUV {k}") for k in range(n_auvs)]),
        "Plot!sdr": _plot("SDR (Mbps) and SSN", [("/task/metrics.SDR_Mbps", "SDR (Mbps)"),
                                                  ("/task/metrics.SSN", "SSN")]),
        "Plot!buffers": _plot("node buffers (units of 400 bit; full = 5000)", [
            (f"/task.buffers_units[{i}]", f"node {i}") for i in range(n_nodes)]),
    }
    layout = {"direction": "row", "first": "3D!usvauv", "splitPercentage": 58,
              "second": {"direction": "column", "first": "Plot!error", "splitPercentage": 33,
                         "second": {"direction": "column", "first": "Plot!sdr",
                                    "second": "Plot!buffers", "splitPercentage": 45}}}
    return {"configById": config, "globalVariables": {}, "userNodes": {},
            "playbackConfig": {"speed": 10.0}, "layout": layout}


def write_layout(path: str | Path = LAYOUT_FILE) -> Path:
    """Writes :func:`make_layout` as JSON (``python -m usvauv_mj.rendering.foxglove``)."""
    import json

    p = Path(path)
    p.write_text(json.dumps(make_layout(), indent=2) + "\n")
    return p


if __name__ == "__main__":  # pragma: no cover
    print(f"wrote {write_layout()}")
