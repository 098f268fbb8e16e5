"""JSON Schemas of every MCAP channel: Foxglove's well-known schemas and the project's own.

Foxglove identifies a JSON channel's type by its schema *name* (``foxglove.SceneUpdate``...)
and reads the message fields by name, so the Foxglove schemas below use Foxglove's exact field
names and JSON conventions (a ``time`` is ``{sec, nsec}``, an enum is its integer value, a
quaternion is ``{x, y, z, w}``). They are written here from Foxglove's published message
reference, not copied, and are embedded in every log (schema encoding ``jsonschema``).

The project's own schemas (``usvauv.*``) carry the simulation's state in SI units; arrays are
indexed by AUV (``[k]``) or by sensor node. NaN (e.g. an AUV the USBL missed) is written as
JSON ``null``, so every number that can be missing is typed ``["number", "null"]``.
"""

from __future__ import annotations

# the task owns its reward terms and metrics; the schemas follow them
from usvauv_mj.suite.metrics import METRIC_KEYS
from usvauv_mj.suite.reward import REWARD_TERMS

__all__ = [
    "SCHEMA_DRAFT",
    "FOXGLOVE_SCHEMAS",
    "USVAUV_SCHEMAS",
    "ALL_SCHEMAS",
    "TOPICS",
    "REWARD_TERMS",
    "METRIC_KEYS",
]

SCHEMA_DRAFT = "https://json-schema.org/draft/2020-12/schema"


# -- building blocks ------------------------------------------------------------------------
def _obj(title: str | None, props: dict, required: list[str] | None = None,
         description: str | None = None) -> dict:
    s: dict = {"type": "object", "properties": props,
               "required": list(props) if required is None else required}
    if title:
        s["title"] = title
    if description:
        s["description"] = description
    return s


def _num(description: str | None = None) -> dict:
    return {"type": "number", **({"description": description} if description else {})}


_INT = {"type": "integer"}
_BOOL = {"type": "boolean"}
_STR = {"type": "string"}
_NUM_OR_NULL = {"type": ["number", "null"]}


def _arr(items: dict, n: int | None = None, description: str | None = None) -> dict:
    s: dict = {"type": "array", "items": items}
    if n is not None:
        s["minItems"] = s["maxItems"] = n
    if description:
        s["description"] = description
    return s


_TIME = _obj("time", {"sec": {"type": "integer", "minimum": 0},
                      "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}})
_DURATION = _obj("duration", {"sec": {"type": "integer"},
                              "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}})
_VECTOR3 = _obj("foxglove.Vector3", {"x": _num(), "y": _num(), "z": _num()})
_POINT3 = _obj("foxglove.Point3", {"x": _num(), "y": _num(), "z": _num()})
_QUATERNION = _obj("foxglove.Quaternion", {"x": _num(), "y": _num(), "z": _num(), "w": _num()})
_POSE = _obj("foxglove.Pose", {"position": _VECTOR3, "orientation": _QUATERNION})
_COLOR = _obj("foxglove.Color", {"r": _num(), "g": _num(), "b": _num(), "a": _num()},
              description="RGBA, each in [0, 1]")
_KEY_VALUE = _obj("foxglove.KeyValuePair", {"key": _STR, "value": _STR})


def _enum(title: str, names: list[str]) -> dict:
    return {"title": title, "oneOf": [{"title": n, "const": i} for i, n in enumerate(names)]}


_ARROW = _obj("foxglove.ArrowPrimitive", {
    "pose": _POSE, "shaft_length": _num(), "shaft_diameter": _num(), "head_length": _num(),
    "head_diameter": _num(), "color": _COLOR})
_CUBE = _obj("foxglove.CubePrimitive", {"pose": _POSE, "size": _VECTOR3, "color": _COLOR})
_SPHERE = _obj("foxglove.SpherePrimitive", {"pose": _POSE, "size": _VECTOR3, "color": _COLOR})
_CYLINDER = _obj("foxglove.CylinderPrimitive", {
    "pose": _POSE, "size": _VECTOR3, "bottom_scale": _num(), "top_scale": _num(),
    "color": _COLOR})
_LINE = _obj("foxglove.LinePrimitive", {
    "type": _enum("foxglove.LineType", ["LINE_STRIP", "LINE_LOOP", "LINE_LIST"]),
    "pose": _POSE, "thickness": _num(), "scale_invariant": _BOOL, "points": _arr(_POINT3),
    "color": _COLOR, "colors": _arr(_COLOR),
    "indices": _arr({"type": "integer", "minimum": 0})})
_TRIANGLES = _obj("foxglove.TriangleListPrimitive", {
    "pose": _POSE, "points": _arr(_POINT3), "color": _COLOR, "colors": _arr(_COLOR),
    "indices": _arr({"type": "integer", "minimum": 0})})
_TEXT = _obj("foxglove.TextPrimitive", {
    "pose": _POSE, "billboard": _BOOL, "font_size": _num(), "scale_invariant": _BOOL,
    "color": _COLOR, "text": _STR})
_MODEL = _obj("foxglove.ModelPrimitive", {
    "pose": _POSE, "scale": _VECTOR3, "color": _COLOR, "override_color": _BOOL, "url": _STR,
    "media_type": _STR, "data": {"type": "string", "contentEncoding": "base64"}})
_SCENE_ENTITY = _obj("foxglove.SceneEntity", {
    "timestamp": _TIME, "frame_id": _STR, "id": _STR, "lifetime": _DURATION,
    "frame_locked": _BOOL, "metadata": _arr(_KEY_VALUE), "arrows": _arr(_ARROW),
    "cubes": _arr(_CUBE), "spheres": _arr(_SPHERE), "cylinders": _arr(_CYLINDER),
    "lines": _arr(_LINE), "triangles": _arr(_TRIANGLES), "texts": _arr(_TEXT),
    "models": _arr(_MODEL)})
_SCENE_ENTITY_DELETION = _obj("foxglove.SceneEntityDeletion", {
    "timestamp": _TIME, "type": _enum("foxglove.SceneEntityDeletionType", ["MATCHING_ID", "ALL"]),
    "id": _STR})
_FRAME_TRANSFORM = _obj("foxglove.FrameTransform", {
    "timestamp": _TIME, "parent_frame_id": _STR, "child_frame_id": _STR,
    "translation": _VECTOR3, "rotation": _QUATERNION})


def _top(schema: dict, description: str) -> dict:
    return {"$schema": SCHEMA_DRAFT, **schema, "description": description}


FOXGLOVE_SCHEMAS: dict[str, dict] = {
    "foxglove.FrameTransforms": _top(
        _obj("foxglove.FrameTransforms", {"transforms": _arr(_FRAME_TRANSFORM)}),
        "An array of FrameTransform messages"),
    "foxglove.SceneUpdate": _top(
        _obj("foxglove.SceneUpdate", {"deletions": _arr(_SCENE_ENTITY_DELETION),
                                      "entities": _arr(_SCENE_ENTITY)}),
        "An update to the entities displayed in a 3D scene"),
    "foxglove.PoseInFrame": _top(
        _obj("foxglove.PoseInFrame", {"timestamp": _TIME, "frame_id": _STR, "pose": _POSE}),
        "A timestamped pose for an object or reference frame in 3D space"),
    "foxglove.PosesInFrame": _top(
        _obj("foxglove.PosesInFrame", {"timestamp": _TIME, "frame_id": _STR,
                                       "poses": _arr(_POSE)}),
        "An array of timestamped poses for an object or reference frame in 3D space"),
}
"""Foxglove's well-known schemas used by the log, by schema name."""


# -- the project's own schemas --------------------------------------------------------------
_VEC3 = _arr(_num(), 3)
_VEC3_OR_NULL = _arr(_NUM_OR_NULL, 3)
_STAMP = {"t_s": _num("simulated time (s)"),
          "step": {"type": "integer", "minimum": 0,
                   "description": "control steps since the reset (0 = the reset itself)"}}


def _per_auv(items: dict, description: str) -> dict:
    return _arr(items, description=description)


_USV_STATE = _obj(None, {
    "position_m": _VEC3, "quaternion_wxyz": _arr(_num(), 4), "rpy_rad": _VEC3,
    "v_world_m_s": _VEC3, "omega_body_rad_s": _VEC3,
    "thrust_cmd_n": _arr(_num(), description="commanded thrust per propeller (N)"),
    "thrust_n": _arr(_num(), description="actual (lagged) thrust per propeller (N)")},
    description="the USV (true state)")
_AUV_STATE = _obj(None, {
    "position_m": _per_auv(_VEC3, "true position (m, world) [k]"),
    "quaternion_wxyz": _per_auv(_arr(_num(), 4), "attitude quaternion (w, x, y, z) [k]"),
    "v_world_m_s": _per_auv(_VEC3, "linear velocity (m/s, world) [k]"),
    "omega_body_rad_s": _per_auv(_VEC3, "angular velocity (rad/s, body) [k]"),
    "thrust_cmd_n": _per_auv(_arr(_num()), "commanded thrust of each T200 (N) [k][i]"),
    "thrust_n": _per_auv(_arr(_num()), "actual (lagged) thrust of each T200 (N) [k][i]"),
    "power_w": _per_auv(_num(), "electrical power: thrusters + hotel load (W) [k]"),
    "energy_j": _per_auv(_num(), "electrical energy since the reset (J) [k]")},
    description="every AUV (true state)")

USVAUV_SCHEMAS: dict[str, dict] = {
    "usvauv.VehicleState": _top(_obj("usvauv.VehicleState", {
        **_STAMP, "usv": _USV_STATE, "auv": _AUV_STATE}),
        "Pose, velocity, thruster commands and power of every vehicle"),
    "usvauv.Water": _top(_obj("usvauv.Water", {
        **_STAMP,
        "usv_current_m_s": _arr(_num(), 3, "water velocity at the USV (m/s, world)"),
        "usv_eta_m": _num("surface elevation at the USV (m)"),
        "auv_current_m_s": _per_auv(_VEC3, "water velocity at each AUV (m/s, world) [k]")}),
        "The water (current, elevation) at each vehicle, from the step's ocean snapshot"),
    "usvauv.WaterField": _top(_obj("usvauv.WaterField", {
        **_STAMP,
        "z_m": _num("height at which the current is sampled (m, world; z up)"),
        "x_m": _arr(_num(), description="grid abscissae (m) [i]"),
        "y_m": _arr(_num(), description="grid ordinates (m) [j]"),
        "u_m_s": _arr(_arr(_num()), description="eastward current (m/s) [j][i]"),
        "v_m_s": _arr(_arr(_num()), description="northward current (m/s) [j][i]"),
        "eta_m": _arr(_arr(_num()), description="surface elevation (m) [j][i]")}),
        "A coarse picture of the sea field (for figures), sent at a low rate"),
    "usvauv.Localisation": _top(_obj("usvauv.Localisation", {
        **_STAMP,
        "phase_diff_rad": _per_auv(_arr(_NUM_OR_NULL, 2), "USBL phase differences x, y [k]"),
        "slant_range_m": _per_auv(_NUM_OR_NULL, "USBL slant range (m) [k]"),
        "snr_db": _per_auv(_NUM_OR_NULL, "received SNR (dB) [k]"),
        "sigma_rad": _per_auv(_NUM_OR_NULL, "phase-difference standard deviation (rad) [k]"),
        "detected": _per_auv(_BOOL, "the ping was detected [k]"),
        "gps_m": _VEC3_OR_NULL,
        "fix_m": _per_auv(_VEC3_OR_NULL, "raw USBL fix (m, world) [k]"),
        "estimate_m": _per_auv(_VEC3_OR_NULL, "USBL/EKF position estimate (m, world) [k]"),
        "true_m": _per_auv(_VEC3, "true position (m, world) [k]"),
        "error_m": _per_auv(_NUM_OR_NULL, "horizontal error |estimate - true| (m) [k]"),
        "error_3d_m": _per_auv(_NUM_OR_NULL, "3-D error |estimate - true| (m) [k]")}),
        "USBL measurements, position estimates and their errors"),
    "usvauv.Planning": _top(_obj("usvauv.Planning", {
        **_STAMP, "planner": _STR,
        "new_plan": {"type": "boolean",
                     "description": "the waypoint or criterion changed since the last message"},
        "criterion_value": {**_NUM_OR_NULL, "description": "FIM criterion of the last plan"},
        "waypoint_m": {"oneOf": [_arr(_num(), 2), {"type": "null"}],
                       "description": "the USV's waypoint (m, world x, y)"}}),
        "The USV planner's output"),
    "usvauv.TaskState": _top(_obj("usvauv.TaskState", {
        **_STAMP,
        "buffers_units": _arr(_num(), description="data in each node's buffer (units) [i]"),
        "n_full": {"type": "integer", "minimum": 0, "description": "N_DO: full buffers"},
        "target": _per_auv({"type": "integer"}, "node index assigned to AUV k (-1: none)"),
        "servicing": _per_auv(_BOOL, "AUV k hovers over its target, uploading"),
        "service_rate_bps": _per_auv(_num(), "uplink rate of AUV k's last service (bit/s)"),
        "reward": _per_auv(_num(), "reward of AUV k for the step (eq. 24)"),
        "reward_terms": _obj(None, {k: _per_auv(_num(), k) for k in REWARD_TERMS}),
        "failure": {"type": ["string", "null"]}}),
        "The data-collection task: node buffers, targets, per-AUV reward terms"),
    "usvauv.EpisodeMetrics": _top(_obj("usvauv.EpisodeMetrics", {
        **_STAMP,
        "SDR_Mbps": _num("sum data rate of the service events (Mbps)"),
        "EC_W": _num("mean electrical power of an AUV (W)"),
        "ARPT": _num("average reward per step, summed over AUVs"),
        "SSN": {"type": "integer", "minimum": 0, "description": "service events"},
        "trajectory_length_m": _per_auv(_num(), "path length of AUV k (m)"),
        "collisions": {"type": "integer", "minimum": 0},
        "border_violations": {"type": "integer", "minimum": 0},
        "positioning_error_m": _per_auv(_NUM_OR_NULL, "mean horizontal USBL error (m)"),
        "steps": {"type": "integer", "minimum": 0}}),
        "The task's episode metrics over the steps so far"),
    "usvauv.SensorNodes": _top(_obj("usvauv.SensorNodes", {
        **_STAMP,
        "positions_m": _arr(_VEC3, description="node positions on the seabed (m, world) [i]"),
        "rates_per_step": _arr(_num(), description="Poisson data rate (units/step) [i]"),
        "capacity_units": _num("buffer capacity (units)"),
        "bits_per_unit": _num("bits per buffer unit")}),
        "The sensor field of the episode (sent once)"),
}
"""The project's own schemas, by schema name."""

ALL_SCHEMAS: dict[str, dict] = {**FOXGLOVE_SCHEMAS, **USVAUV_SCHEMAS}

TOPICS: dict[str, str] = {
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/usv/path": "foxglove.PosesInFrame",
    "/planning/waypoint": "foxglove.PoseInFrame",
    "/localisation/estimates": "foxglove.PosesInFrame",
    "/vehicles": "usvauv.VehicleState",
    "/physics/vehicles": "usvauv.VehicleState",
    "/water": "usvauv.Water",
    "/water/field": "usvauv.WaterField",
    "/localisation": "usvauv.Localisation",
    "/planning": "usvauv.Planning",
    "/task": "usvauv.TaskState",
    "/task/metrics": "usvauv.EpisodeMetrics",
    "/task/nodes": "usvauv.SensorNodes",
}
"""Every topic of a log and its schema name (``/physics/vehicles`` only with physics logging)."""
