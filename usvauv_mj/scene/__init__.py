"""Scene builder: one USV and N BlueROV2-like AUVs in the domain (:mod:`usvauv_mj.domain`).

The vehicle models live in ``models/<vehicle>/<vehicle>.xml`` (MuJoCo Menagerie layout). The
builder copies each vehicle's body, actuators and sensors into one scene, renaming them: the
root bodies become ``usv``, ``auv0`` ... ``auv{N-1}`` and every other name takes that prefix
(``auv0_thr3``, ``usv_gps``).
"""

from __future__ import annotations

import copy
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from usvauv_mj.domain import DOMAIN, MAX_AUVS, Domain
from usvauv_mj.scene.world import add_world
from usvauv_mj.validate import in_range, integer_in, validate_fields

__all__ = [
    "SceneConfig",
    "SceneIndex",
    "build_scene_xml",
    "build_scene",
    "models_dir",
    "MAX_AUVS",
]


_REF_ATTRS = ("name", "site", "objname", "joint", "body", "target", "refname", "tendon")


def models_dir() -> Path:
    """The folder that holds the vehicle models.

    ``$USVAUV_MJ_MODELS`` overrides it; an installed wheel carries the repository's top-level
    ``models/`` as package data (``usvauv_mj/models``); a checkout reads ``models/`` beside the
    ``usvauv_mj`` folder.

    Raises:
        FileNotFoundError: the folder does not exist.
    """
    env = os.environ.get("USVAUV_MJ_MODELS")
    if env:
        path = Path(env)
    else:
        package = Path(__file__).resolve().parent.parent  # the usvauv_mj folder
        path = package / "models"  # the wheel (pyproject: package-dir usvauv_mj.models)
        if not path.is_dir():
            path = package.parent / "models"  # a checkout
    if not path.is_dir():
        raise FileNotFoundError(
            f"vehicle models not found at {path}; reinstall the package (pip install usvauv_mj "
            "from its repository or a wheel) or set USVAUV_MJ_MODELS to the models/ folder"
        )
    return path


def _vehicle_file(vehicle: str) -> Path:
    path = models_dir() / vehicle / f"{vehicle}.xml"
    if not path.is_file():
        raise FileNotFoundError(f"model file for vehicle {vehicle!r} not found: {path}")
    return path


@dataclass(frozen=True)
class SceneConfig:
    """What goes into a scene."""

    n_auvs: int = integer_in(1, MAX_AUVS, 2)
    """Number of AUVs, 1..4."""
    auv_positions_m: tuple[tuple[float, float, float], ...] | None = None
    """Initial AUV positions (m, world); default: a 20 m circle round the centre, 30 m deep."""
    usv_position_m: tuple[float, float] = DOMAIN.center_xy
    """Initial horizontal USV position (m, world)."""
    timestep_s: float = in_range(1e-4, 0.05, 0.01, message="{name} = {value}; expected {expected}",
                                 expected="1e-4 .. 0.05 s")
    """Physics timestep (s)."""
    auv_model: str = "bluerov2"
    usv_model: str = "usv"
    extra_options: dict = field(default_factory=dict)
    domain: Domain = DOMAIN
    """The area and depth: the seabed plane lies at ``-domain.depth_m``."""
    visuals: bool = False
    """Include the visual geoms, cameras, lights and the water surface: the scene that is
    rendered (:mod:`usvauv_mj.rendering`). The physics model leaves them out: they change no
    force (tested bit for bit) but would cost ~40 % of a bare physics step
    (``usvauv-mj bench render``); a render copies the state into this twin."""

    def __post_init__(self) -> None:
        validate_fields(self)  # the types, then n_auvs and timestep_s in range
        if self.auv_positions_m is not None:
            pos = np.asarray(self.auv_positions_m, dtype=float)
            if pos.shape != (self.n_auvs, 3) or not np.all(np.isfinite(pos)):
                raise ValueError(
                    f"auv_positions_m must be {self.n_auvs} finite (x, y, z) triples, got {pos!r}"
                )
            depth = self.domain.depth_m
            if np.any(pos[:, 2] >= 0) or np.any(pos[:, 2] <= -depth):
                raise ValueError(f"AUV depths must lie in (-{depth}, 0) m, got {pos[:, 2]}")

    def default_auv_positions(self) -> np.ndarray:
        if self.auv_positions_m is not None:
            return np.asarray(self.auv_positions_m, dtype=float)
        ang = 2 * np.pi * np.arange(self.n_auvs) / self.n_auvs
        cx, cy = self.domain.center_xy
        return np.stack(
            [cx + 20 * np.cos(ang), cy + 20 * np.sin(ang), np.full(self.n_auvs, -30.0)], axis=1
        )


def _rename(elem: ET.Element, root_name: str, instance: str, prefix: str) -> None:
    for node in elem.iter():
        for attr in _REF_ATTRS:
            val = node.get(attr)
            if val is None:
                continue
            node.set(attr, instance if val == root_name else f"{prefix}{val}")


def _load_vehicle(vehicle: str) -> ET.Element:
    try:
        return ET.parse(_vehicle_file(vehicle)).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"model file for {vehicle!r} is not valid XML: {exc}") from exc


def _copy_assets(scene: ET.Element, src: ET.Element, vehicle: str) -> None:
    """Copies a vehicle's materials and meshes (names are unique per vehicle model); mesh
    files are resolved against the vehicle's folder and its ``compiler/meshdir``."""
    folder = _vehicle_file(vehicle).parent
    compiler = src.find("compiler")
    meshdir = folder / (compiler.get("meshdir", "") if compiler is not None else "")
    for asset in src.findall("asset"):
        for child in asset:
            c = copy.deepcopy(child)
            if c.get("file"):
                c.set("file", str((meshdir / c.get("file")).resolve()))
            scene.find("asset").append(c)


def _visual_classes(src: ET.Element) -> set[str]:
    """Default classes whose geoms neither collide nor weigh (``contype = conaffinity = 0``),
    and the classes nested in them."""
    out: set[str] = set()

    def walk(d: ET.Element, inherited: bool) -> None:
        g = d.find("geom")
        visual = inherited or (g is not None and g.get("contype") == "0"
                               and g.get("conaffinity") == "0")
        if visual and d.get("class"):
            out.add(d.get("class"))
        for child in d.findall("default"):
            walk(child, visual)

    for d in src.findall("default"):
        walk(d, False)
    return out


def _strip_visuals(body: ET.Element, classes: set[str]) -> None:
    """Removes visual geoms, cameras and lights from a body tree (the physics model)."""
    for parent in body.iter():
        for child in list(parent):
            visual_geom = child.tag == "geom" and (
                child.get("class") in classes
                or (child.get("contype") == "0" and child.get("conaffinity") == "0"))
            if visual_geom or child.tag in ("camera", "light"):
                parent.remove(child)


def _add_vehicle(scene: ET.Element, src: ET.Element, instance: str, pos, defaults_done: set,
                 vehicle: str, visuals: bool = False) -> None:
    world_src = src.find("worldbody")
    if world_src is None or world_src.find("body") is None:
        raise ValueError(f"model {vehicle!r} has no body in its worldbody")
    if vehicle not in defaults_done:
        for d in src.findall("default"):
            scene.find("default").extend(copy.deepcopy(list(d)))
        if visuals:
            _copy_assets(scene, src, vehicle)
        defaults_done.add(vehicle)
    body = copy.deepcopy(world_src.find("body"))
    if not visuals:
        _strip_visuals(body, _visual_classes(src))
    root_name = body.get("name")
    prefix = f"{instance}_"
    _rename(body, root_name, instance, prefix)
    body.set("pos", " ".join(f"{v:.6g}" for v in pos))
    scene.find("worldbody").append(body)
    for section in ("actuator", "sensor"):
        sec = src.find(section)
        if sec is None:
            continue
        dst = scene.find(section)
        for child in sec:
            c = copy.deepcopy(child)
            _rename(c, root_name, instance, prefix)
            dst.append(c)


def build_scene_xml(config: SceneConfig | None = None) -> str:
    """The MJCF text of a 1 USV + N AUV scene.

    Raises:
        ValueError: an impossible configuration (see :class:`SceneConfig`).
        FileNotFoundError: a vehicle model file is missing.
    """
    cfg = config or SceneConfig()
    auv_src = _load_vehicle(cfg.auv_model)
    usv_src = _load_vehicle(cfg.usv_model)
    scene = ET.Element("mujoco", model=f"usv_auv_n{cfg.n_auvs}")
    ET.SubElement(scene, "compiler", angle="radian", autolimits="true")
    opts = {"timestep": f"{cfg.timestep_s:.9g}", "density": "0", "viscosity": "0",
            "integrator": "implicitfast"}
    opts.update({k: str(v) for k, v in cfg.extra_options.items()})
    ET.SubElement(scene, "option", opts)
    ET.SubElement(scene, "size", memory="4M")
    dom = cfg.domain
    cx, cy = dom.center_xy
    ET.SubElement(scene, "statistic", center=f"{cx:g} {cy:g} {-dom.depth_m / 2:g}",
                  extent=f"{max(dom.x_m, dom.y_m):g}")
    ET.SubElement(scene, "visual")
    ET.SubElement(scene, "default")
    ET.SubElement(scene, "asset")
    world = ET.SubElement(scene, "worldbody")
    # seabed plane, water surface (visual only), sky, light, fog, overview camera
    add_world(scene, dom.x_m, dom.y_m, dom.depth_m, visuals=cfg.visuals)
    ET.SubElement(world, "site", name="origin", pos="0 0 0", size="0.5", rgba="1 1 1 0.5")
    ET.SubElement(scene, "actuator")
    ET.SubElement(scene, "sensor")
    done: set = set()
    usv_z = float(usv_src.find("worldbody").find("body").get("pos", "0 0 0").split()[2])
    _add_vehicle(scene, usv_src, "usv", (*cfg.usv_position_m, usv_z), done, cfg.usv_model,
                 cfg.visuals)
    for k, pos in enumerate(cfg.default_auv_positions()):
        _add_vehicle(scene, auv_src, f"auv{k}", pos, done, cfg.auv_model, cfg.visuals)
    ET.indent(scene)
    return ET.tostring(scene, encoding="unicode")


def build_scene(config: SceneConfig | None = None) -> mujoco.MjModel:
    """Compiles :func:`build_scene_xml` into a model."""
    return mujoco.MjModel.from_xml_string(build_scene_xml(config))


@dataclass(frozen=True, eq=False)
class SceneIndex:
    """Where each vehicle's parts live in a compiled scene: body, dof, qpos, actuator and site
    ids by vehicle (the names :func:`build_scene_xml` gives them).

    The autopilots, the ``Physics`` accessors, the simulation's energy meter, the logger and
    the tests all read ids from here instead of looking names up themselves.
    """

    n_auvs: int
    """Number of AUVs ``auv0`` ... ``auv{N-1}``."""
    usv_body: int
    """Body id of ``usv``."""
    auv_body: np.ndarray
    """Body ids of the AUVs, (N,)."""
    usv_dof: int
    """First dof of the USV's free joint (3 linear, world frame, then 3 angular, body frame)."""
    auv_dof: np.ndarray
    """First dof of each AUV's free joint, (N,)."""
    usv_qpos: int
    """First qpos address of the USV's free joint (position (3), quaternion (4))."""
    auv_qpos: np.ndarray
    """First qpos address of each AUV's free joint, (N,)."""
    usv_act: np.ndarray
    """Actuator ids of the USV's propellers ``usv_thr<i>``, (n_usv,)."""
    auv_act: np.ndarray
    """Actuator ids of the AUVs' thrusters ``auv<k>_thr<i>``, (N, n_auv)."""
    sites: dict
    """Site name -> id of every named site (``usv_gps``, ``usv_usbl``, ``auv0_thr3`` ...)."""

    @classmethod
    def from_model(cls, model: mujoco.MjModel, n_auvs: int | None = None,
                   auv_thrusters: int = 8, usv_thrusters: int = 2) -> SceneIndex:
        """Reads the ids off a scene built by :func:`build_scene`.

        Args:
            model: the compiled scene.
            n_auvs: AUVs to index (default: every ``auv<k>`` body of the model).
            auv_thrusters: thrusters per AUV (``auv<k>_thr0`` ...).
            usv_thrusters: propellers of the USV (``usv_thr0`` ...).

        Raises:
            ValueError: a body or actuator the scene should have is missing.
        """
        def body(name: str) -> int:
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if bid < 0:
                raise ValueError(f"scene has no body {name!r}")
            return int(bid)

        def actuators(prefix: str, count: int) -> np.ndarray:
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{prefix}_thr{i}")
                   for i in range(count)]
            if min(ids) < 0:
                raise ValueError(f"scene lacks actuators {prefix}_thr0..{count - 1}")
            return np.array(ids)

        if n_auvs is None:
            n_auvs = 0
            while mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"auv{n_auvs}") >= 0:
                n_auvs += 1
        auv_body = np.array([body(f"auv{k}") for k in range(n_auvs)], dtype=int)
        usv_body = body("usv")

        def dof(b: int) -> int:
            return int(model.jnt_dofadr[model.body_jntadr[b]])

        def qpos(b: int) -> int:
            return int(model.jnt_qposadr[model.body_jntadr[b]])

        sites = {}
        for i in range(model.nsite):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i)
            if name:
                sites[name] = i
        return cls(
            n_auvs=n_auvs,
            usv_body=usv_body,
            auv_body=auv_body,
            usv_dof=dof(usv_body),
            auv_dof=np.array([dof(b) for b in auv_body], dtype=int),
            usv_qpos=qpos(usv_body),
            auv_qpos=np.array([qpos(b) for b in auv_body], dtype=int),
            usv_act=actuators("usv", usv_thrusters),
            auv_act=(np.stack([actuators(f"auv{k}", auv_thrusters) for k in range(n_auvs)])
                     if n_auvs else np.zeros((0, auv_thrusters), dtype=int)),
            sites=sites,
        )

    @property
    def bodies(self) -> np.ndarray:
        """The USV's body id, then the AUVs' (N + 1,)."""
        return np.concatenate([[self.usv_body], self.auv_body])

    @property
    def names(self) -> list[str]:
        """``usv``, ``auv0`` ... in the order of :attr:`bodies`."""
        return ["usv"] + [f"auv{k}" for k in range(self.n_auvs)]
