"""What a frame shows beyond the model: the moving sea surface, the sensor nodes and targets.

One code path renders every picture: :func:`render` (and
:meth:`usvauv_mj.suite.usv_auv.Physics.render`, which calls it, so ``env.physics.render(...)``
and a Gymnasium ``render_mode="rgb_array"`` wrapper give the same frames).
Before each frame :class:`SceneVisuals`

- writes the elevation of the active sea, eta(x, y, t), into the water height field and uploads
  it to the GPU (``mjr_uploadHField``), and moves the field's geom so that the surface sits at
  eta (the geom is visual only: ``contype = conaffinity = 0``);
- adds to the scene (``scene_callback``, not the model, so a non-rendering episode pays
  nothing): each sensor node as a beacon on the seabed with its service disc (radius R_dc),
  coloured by its buffer fill (green empty -> yellow -> red full), and each AUV's current
  target as a ring and a line in that AUV's colour; in the ``overview`` a halo marks each
  vehicle, which is a few pixels wide at that distance.

Underwater cameras (``auv{k}_*``) render with fog (:data:`usvauv_mj.scene.world.
UNDERWATER_FOG_START_M` to ``UNDERWATER_FOG_END_M``) so that depth reads. The seabed drawn is
the generated relief of :mod:`usvauv_mj.scene.seabed`; the nodes stand on it
(:meth:`SceneVisuals.seabed_height`).

The scene's source of task state is duck-typed: anything with ``network`` (a
:class:`usvauv_mj.suite.sensor_network.SensorNetwork`), ``sea`` (an ocean provider) and
optionally ``servicing`` (the :class:`~usvauv_mj.suite.usv_auv.DataCollection` task has
them). Without a source only the model is drawn (flat sea at z = 0).
"""

from __future__ import annotations

import mujoco
import numpy as np

from usvauv_mj.scene.world import (
    OVERVIEW_CAMERA,
    WATER_ELEVATION_RANGE_M,
    WATER_GEOM,
    WATER_HFIELD,
)

__all__ = [
    "AUV_COLORS",
    "USV_COLOR",
    "fill_rgba",
    "SceneVisuals",
    "render",
    "camera_names",
    "record_tracks",
    "render_twin",
]

AUV_COLORS = ((0.95, 0.45, 0.10), (0.10, 0.60, 0.95), (0.65, 0.25, 0.90), (0.20, 0.80, 0.30))
"""Marker colour of AUV k (RGB; the same in Foxglove)."""
USV_COLOR = (0.95, 0.95, 0.95)

_UNDERWATER_LIGHT = np.array([0.55, 0.85, 1.0], np.float32)
"""Light reaching the AUV cameras, per RGB channel: the diffuse attenuation of sea water is
highest in the red (Mobley 1994, Light and Water, ch. 3); a visual scale, not a model."""
_TRACK_SEGMENTS = 200  # per vehicle in the overview
WATER_ALPHA = 0.85
"""Opacity of the sea surface: the sea seen from a vehicle camera hides what is deep below."""
WATER_ALPHA_OVERVIEW = 0.4
"""In the overview the surface is see-through, so that the seabed and its nodes show."""
_NODE_BEACON_RADIUS_M = 0.35
_NODE_BEACON_HALF_HEIGHT_M = 0.6


def fill_rgba(fill: float, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """Colour of a buffer fill in [0, 1]: green (empty), yellow (half), red (full)."""
    f = min(max(float(fill), 0.0), 1.0)
    if f < 0.5:
        return (0.15 + 1.6 * f, 0.85, 0.15, alpha)
    return (0.95, 0.85 - 1.5 * (f - 0.5), 0.15, alpha)


def camera_names(model: mujoco.MjModel) -> list[str]:
    """The named cameras of a model, in id order."""
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]


def _add_geom(scn: mujoco.MjvScene, gtype: int, size, pos, mat, rgba) -> bool:
    if scn.ngeom >= scn.maxgeom:
        return False
    scn.ngeom += 1  # the bindings expose geoms[:ngeom] only
    g = scn.geoms[scn.ngeom - 1]
    mujoco.mjv_initGeom(g, gtype, np.asarray(size, float), np.asarray(pos, float),
                        np.asarray(mat, float).reshape(9), np.asarray(rgba, np.float32))
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    g.segid = -1  # not a model object: background in segmentation images
    return True


def _add_line(scn: mujoco.MjvScene, a, b, rgba, width: float) -> bool:
    if scn.ngeom >= scn.maxgeom:
        return False
    scn.ngeom += 1
    g = scn.geoms[scn.ngeom - 1]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.asarray(rgba, np.float32))
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, np.asarray(a, float),
                         np.asarray(b, float))
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    g.segid = -1  # not a model object: background in segmentation images
    return True


_EYE = np.eye(3).ravel()
_DISC_SAMPLES = np.array([(r * np.cos(a), r * np.sin(a)) for r in (0.0, 0.35, 0.7, 1.0)
                          for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)])
"""Unit-disc points at which the drawn seabed is sampled to lift a service disc over it."""


class SceneVisuals:
    """Render-time state of one physics: the water height field and the decorations.

    Args:
        model: the scene's ``MjModel`` (from :func:`usvauv_mj.scene.build_scene_xml`); a model
            without the water field renders without it.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.water_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, WATER_GEOM)
        self.water_hfield = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, WATER_HFIELD)
        self.auv_bodies = []
        k = 0
        while (b := mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"auv{k}")) >= 0:
            self.auv_bodies.append(b)
            k += 1
        self.usv_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "usv")
        self._grid = None
        if self.water_hfield >= 0:
            nrow, ncol = int(model.hfield_nrow[self.water_hfield]), int(model.hfield_ncol[
                self.water_hfield])
            rx, ry = model.hfield_size[self.water_hfield, :2]
            c = model.geom_pos[self.water_geom]
            # MuJoCo's height field: row i spans y from -ry to +ry, column j x from -rx to +rx
            xs = c[0] + np.linspace(-rx, rx, ncol)
            ys = c[1] + np.linspace(-ry, ry, nrow)
            self._grid = np.meshgrid(xs, ys)
        from usvauv_mj.scene.seabed import SEABED_GEOM, fill_seabed, seabed_relief_m

        self._seabed_uploaded = False
        self._relief = None
        if fill_seabed(model):
            g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, SEABED_GEOM)
            hf = int(model.geom_dataid[g])
            self._relief = (seabed_relief_m(int(model.hfield_nrow[hf])),
                            model.geom_pos[g, :2] - model.hfield_size[hf, :2],
                            2.0 * model.hfield_size[hf, :2])
        self._water_key: tuple | None = None
        self.invalidate()
        self.water_time_s: float | None = None
        """Simulated time of the elevations in the height field (None: never written)."""

    def invalidate(self) -> None:
        """Forget the water written so far and the tracks (a new episode starts)."""
        self._water_key = None
        self.tracks_t: list[float] = []
        self.tracks: list[np.ndarray] = []

    def record_track(self, physics) -> None:
        """Appends the vehicles' positions to the tracks drawn in the overview (once per
        simulated time: the frames of a video, not the steps of an episode that is not
        filmed)."""
        d = physics.data.ptr
        t = float(d.time)
        if self.tracks_t and t <= self.tracks_t[-1]:
            if t < self.tracks_t[-1]:  # time went back: a new episode
                self.invalidate()
            else:
                return
        bodies = [*self.auv_bodies] + ([self.usv_body] if self.usv_body >= 0 else [])
        self.tracks_t.append(t)
        self.tracks.append(d.xpos[bodies].copy())

    def seabed_height(self, xy: np.ndarray) -> np.ndarray:
        """Height (m) of the drawn seabed above the physics' plane at points (..., 2) (m,
        world): 0 without the relief field (bilinear on its grid, 0 outside it)."""
        xy = np.asarray(xy, float)
        if self._relief is None:
            return np.zeros(xy.shape[:-1])
        relief, corner, size = self._relief
        n = relief.shape[0] - 1
        u = (xy - corner) / size * n
        inside = np.all((u >= 0) & (u <= n), axis=-1)
        u = np.clip(u, 0, n - 1e-9)
        j, i = np.floor(u[..., 0]).astype(int), np.floor(u[..., 1]).astype(int)
        fx, fy = u[..., 0] - j, u[..., 1] - i
        h = (relief[i, j] * (1 - fx) * (1 - fy) + relief[i, j + 1] * fx * (1 - fy)
             + relief[i + 1, j] * (1 - fx) * fy + relief[i + 1, j + 1] * fx * fy)
        return np.where(inside, h, 0.0)

    def _upload_seabed(self, physics) -> None:
        """Uploads the generated seabed once, in case the GL context predates it."""
        if self._seabed_uploaded or self._relief is None:
            return
        from usvauv_mj.scene.seabed import SEABED_HFIELD, SEABED_MATERIAL

        m = physics.model.ptr
        hf = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_HFIELD, SEABED_HFIELD)
        tex = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXTURE, SEABED_MATERIAL)
        ctx = physics.contexts
        with ctx.gl.make_current() as gl:
            gl.call(mujoco.mjr_uploadHField, m, ctx.mujoco.ptr, hf)
            if tex >= 0:
                gl.call(mujoco.mjr_uploadTexture, m, ctx.mujoco.ptr, tex)
        self._seabed_uploaded = True

    # -- the sea surface --------------------------------------------------------------------
    @staticmethod
    def elevation(sea, x: np.ndarray, y: np.ndarray, t_s: float) -> np.ndarray:
        """eta(x, y, t) of an ocean provider (m): its last snapshot where that covers t,
        else its own sampler, else its scalar elevation; None gives a flat sea at 0."""
        if sea is None:
            return np.zeros_like(x)
        snap = getattr(sea, "snapshot", None)
        if snap is not None:
            t0, t1 = snap.grid_t_s if snap.has_grid else (t_s, t_s)
            if t0 - 1e-9 <= t_s <= t1 + 1e-9:
                return np.asarray(snap.eta_only(x, y, t_s), float)
        if hasattr(sea, "sample"):
            try:
                return np.asarray(sea.sample(x, y, np.zeros_like(x), t_s)[1], float)
            except ValueError:
                pass
        return np.full_like(x, float(sea.elevation_m(float(x.mean()), float(y.mean()))))

    def update_water(self, physics, sea) -> None:
        """Writes eta(x, y, t) at the physics' time into the height field, moves the water
        geom to follow its mean, and uploads the field if a GL context exists."""
        self._upload_seabed(physics)
        if self._grid is None:
            return
        m, d = physics.model.ptr, physics.data.ptr
        if self._water_key == (id(sea), float(d.time)):  # e.g. the tiles of one grid frame
            return
        eta = self.elevation(sea, self._grid[0], self._grid[1], float(d.time))
        # the field is a solid from its base up: keep the base just below the lowest trough
        # so that its walls are no taller than the waves
        base = float(np.min(eta)) - 0.05
        data = np.clip((eta - base) / WATER_ELEVATION_RANGE_M, 0.0, 1.0)
        adr = int(m.hfield_adr[self.water_hfield])
        m.hfield_data[adr : adr + data.size] = data.astype(np.float32).ravel()
        # a visual geom on the world body: moving it changes no force or contact
        m.geom_pos[self.water_geom, 2] = base
        d.geom_xpos[self.water_geom, 2] = base
        self.water_time_s = float(d.time)
        self._water_key = (id(sea), float(d.time))
        ctx = physics.contexts
        with ctx.gl.make_current() as gl:
            gl.call(mujoco.mjr_uploadHField, m, ctx.mujoco.ptr, self.water_hfield)

    def set_water_alpha(self, physics, alpha: float) -> None:
        """Opacity of the water surface for the next frame."""
        if self.water_geom < 0:
            return
        m = physics.model.ptr
        mat = m.geom_matid[self.water_geom]
        if mat >= 0:
            m.mat_rgba[mat, 3] = alpha
        else:
            m.geom_rgba[self.water_geom, 3] = alpha

    # -- decorations ------------------------------------------------------------------------
    def decorate(self, physics, scn: mujoco.MjvScene, source, camera: str | None) -> None:
        """Adds the nodes, the targets and (overview) the vehicle halos to ``scn``."""
        d = physics.data.ptr
        overview = camera == OVERVIEW_CAMERA
        above = camera is None or not camera.startswith("auv")
        if not above:  # under water the light is blue-green: red goes first (Jerlov types)
            for i in range(scn.nlight):
                scn.lights[i].diffuse[:] = scn.lights[i].diffuse * _UNDERWATER_LIGHT
                scn.lights[i].ambient[:] = scn.lights[i].ambient * _UNDERWATER_LIGHT
        net = getattr(source, "network", None) if source is not None else None
        if net is not None and getattr(net, "positions", None) is not None:
            cap = float(net.config.capacity_units)
            radius = float(getattr(getattr(source, "config", None), "service_radius_m", 6.0))
            fill = np.asarray(net.buffers, float) / cap
            nodes = np.asarray(net.positions, float).copy()
            nodes[:, 2] += self.seabed_height(nodes[:, :2])  # on the drawn seabed
            for p, f in zip(nodes, fill, strict=True):
                top = p + (0.0, 0.0, _NODE_BEACON_HALF_HEIGHT_M)
                # mjv_initGeom's cylinder size is (radius, half-height, -)
                _add_geom(scn, mujoco.mjtGeom.mjGEOM_CYLINDER,
                          (_NODE_BEACON_RADIUS_M, _NODE_BEACON_HALF_HEIGHT_M, 0.0), top, _EYE,
                          fill_rgba(f))
                _add_geom(scn, mujoco.mjtGeom.mjGEOM_SPHERE, (0.2, 0.2, 0.2),
                          top + (0.0, 0.0, _NODE_BEACON_HALF_HEIGHT_M + 0.1), _EYE,
                          (1.0, 1.0, 0.9, 1.0))
                if above:  # the service disc: what reads from afar, above the sand in it
                    lift = float(self.seabed_height(p[:2] + radius * _DISC_SAMPLES).max()
                                 - self.seabed_height(p[:2]))
                    _add_geom(scn, mujoco.mjtGeom.mjGEOM_CYLINDER, (radius, 0.03, 0.0),
                              p + (0.0, 0.0, 0.05 + max(lift, 0.0)), _EYE, fill_rgba(f, 0.45))
            servicing = np.asarray(getattr(source, "servicing", np.zeros(len(net.target))))
            for k, node in enumerate(np.asarray(net.target).tolist()):
                if node < 0 or k >= len(self.auv_bodies):
                    continue
                rgb = AUV_COLORS[k % len(AUV_COLORS)]
                p = nodes[node]
                ring = radius + 0.6 if above else 1.2
                _add_geom(scn, mujoco.mjtGeom.mjGEOM_CYLINDER, (ring, 0.04, 0.0),
                          p + (0.0, 0.0, 0.02), _EYE, (*rgb, 0.9))
                auv = d.xpos[self.auv_bodies[k]]
                width = 4.0 if servicing[k] else 2.0
                _add_line(scn, p + (0.0, 0.0, 1.5), auv, (*rgb, 0.9), width)
        if overview and len(self.tracks) > 1:
            pts = np.stack(self.tracks)  # (T, vehicles, 3)
            stride = max(1, len(pts) // _TRACK_SEGMENTS)
            pts = np.concatenate([pts[:-1:stride], pts[-1:]])
            colors = [*AUV_COLORS[: len(self.auv_bodies)], USV_COLOR]
            for v in range(pts.shape[1]):
                rgba = (*colors[v % len(colors)], 0.9)
                for a, b in zip(pts[:-1, v], pts[1:, v], strict=True):
                    _add_line(scn, a, b, rgba, 2.0)
        if overview:
            for k, b in enumerate(self.auv_bodies):
                _add_geom(scn, mujoco.mjtGeom.mjGEOM_SPHERE, (2.2, 2.2, 2.2), d.xpos[b], _EYE,
                          (*AUV_COLORS[k % len(AUV_COLORS)], 0.8))
            if self.usv_body >= 0:
                _add_geom(scn, mujoco.mjtGeom.mjGEOM_SPHERE, (2.5, 2.5, 2.5),
                          d.xpos[self.usv_body], _EYE, (*USV_COLOR, 0.6))


def _camera_name(model: mujoco.MjModel, camera) -> str | None:
    if isinstance(camera, str):
        return camera
    if isinstance(camera, int | np.integer) and 0 <= camera < model.ncam:
        return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, int(camera))
    return None


def _visuals_of(twin) -> SceneVisuals:
    visuals = getattr(twin, "_usvauv_visuals", None)
    if visuals is None:
        visuals = SceneVisuals(twin.model.ptr)
        twin._usvauv_visuals = visuals
    return visuals


def record_tracks(physics) -> None:
    """Adds the vehicles' current positions to the tracks the ``overview`` draws, without
    rendering (a still at time T shows the way there). The bodies have the same ids in the
    physics and its render twin."""
    twin = getattr(physics, "_usvauv_twin", None)
    if twin is None:
        twin = render_twin(physics)
    _visuals_of(twin).record_track(physics)


def render_twin(physics):
    """The physics that is drawn for ``physics``, its state copied in.

    A physics built from a scene without visuals (``scene_config.visuals`` False, as the
    environment's is) gets a twin built once from the same :class:`~usvauv_mj.scene.
    SceneConfig` with them: same bodies, joints and actuators in the same order, plus the
    visual geoms, cameras, lights and water. Its kinematics are recomputed from the state
    (positions only: nothing is stepped, no callback runs). Any other physics is its own twin.

    Raises:
        ValueError: the twin's state layout differs from the physics' (a model mismatch).
    """
    twin = getattr(physics, "_usvauv_twin", None)
    if twin is None:
        cfg = getattr(physics, "scene_config", None)
        if cfg is None or cfg.visuals:
            twin = physics
        else:
            import dataclasses

            from dm_control import mujoco as dm_mujoco

            from usvauv_mj.scene import build_scene_xml

            twin = dm_mujoco.Physics.from_xml_string(
                build_scene_xml(dataclasses.replace(cfg, visuals=True)))
            a, b = physics.model.ptr, twin.model.ptr
            for f in ("nq", "nv", "na", "nu", "nbody", "nmocap"):
                if getattr(a, f) != getattr(b, f):
                    raise ValueError(f"the render twin's {f} = {getattr(b, f)} differs from the "
                                     f"physics' {getattr(a, f)}")
        physics._usvauv_twin = twin
    if twin is not physics:
        src, dst = physics.data.ptr, twin.data.ptr
        dst.qpos[:] = src.qpos
        dst.qvel[:] = src.qvel
        dst.act[:] = src.act
        dst.mocap_pos[:] = src.mocap_pos
        dst.mocap_quat[:] = src.mocap_quat
        dst.time = src.time
        m = twin.model.ptr
        mujoco.mj_kinematics(m, dst)
        mujoco.mj_comPos(m, dst)
        mujoco.mj_camlight(m, dst)
    return twin


def render(physics, height: int = 240, width: int = 320, camera_id=-1, source=None,
           overlays=(), depth: bool = False, segmentation: bool = False, scene_option=None,
           render_flag_overrides=None, scene_callback=None, fog: bool | None = None
           ) -> np.ndarray:
    """Renders one frame of a ``usv_auv`` physics with the sea, nodes and targets.

    Args:
        physics: a ``dm_control.mujoco.Physics`` of a :func:`usvauv_mj.scene.build_scene_xml`
            scene.
        height, width: image size (pixels), at most 1080 x 1920 (the offscreen buffer).
        camera_id: a camera name or index (``overview``, ``usv_track``, ``auv{k}_track``,
            ``auv{k}_fpv``), -1 for the free camera, or a ``dict(lookat=(x, y, z),
            distance=m, azimuth=deg, elevation=deg)`` for a free camera at that pose.
        source: the task state to draw (see the module docstring); None: only the model.
        overlays: ``dm_control.mujoco.TextOverlay`` objects drawn on the frame.
        depth, segmentation, scene_option, render_flag_overrides: as in
            ``dm_control.mujoco.Physics.render``.
        scene_callback: called after the decorations, before drawing.
        fog: underwater fog; None: on for the AUV cameras, off otherwise.

    Returns:
        (height, width, 3) uint8 RGB, or (height, width) float32 depth (m), or the
        segmentation labels.

    Raises:
        ValueError: an unknown camera name, or a size outside the offscreen buffer.
    """
    from dm_control.mujoco import engine

    physics = render_twin(physics)
    m = physics.model.ptr
    off_h, off_w = int(m.vis.global_.offheight), int(m.vis.global_.offwidth)
    for name, v, hi in (("height", height, off_h), ("width", width, off_w)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or not 1 <= v <= hi:
            raise ValueError(f"{name} = {v!r}; expected an integer in 1..{hi} pixels")
    name = _camera_name(m, camera_id)
    if isinstance(camera_id, str) and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA,
                                                        camera_id) < 0:
        raise ValueError(f"unknown camera {camera_id!r}; this scene has "
                         f"{', '.join(camera_names(m))}")
    visuals = _visuals_of(physics)
    visuals.update_water(physics, getattr(source, "sea", None))
    visuals.record_track(physics)
    visuals.set_water_alpha(physics, WATER_ALPHA_OVERVIEW if name == OVERVIEW_CAMERA
                            else WATER_ALPHA)

    def callback(phys, scn) -> None:
        visuals.decorate(phys, scn, source, name)
        if scene_callback is not None:
            scene_callback(phys, scn)

    if isinstance(camera_id, dict):
        cam = engine.MovableCamera(physics, height, width, max_geom=_max_geom(m),
                                   scene_callback=callback)
        pose = dict(camera_id)
        cam.set_pose(np.asarray(pose["lookat"], float), float(pose["distance"]),
                     float(pose.get("azimuth", 90.0)), float(pose.get("elevation", -45.0)))
    else:
        cam = engine.Camera(physics, height, width, camera_id, max_geom=_max_geom(m),
                            scene_callback=callback)
    flags = dict(render_flag_overrides or {})
    if fog is None:
        fog = bool(name and name.startswith("auv"))
    if not (depth or segmentation):
        flags.setdefault(mujoco.mjtRndFlag.mjRND_FOG, fog)
    return cam.render(overlays=overlays, depth=depth, segmentation=segmentation,
                      scene_option=scene_option, render_flag_overrides=flags or None)


def _max_geom(model: mujoco.MjModel) -> int:
    # model geoms + 3 per node + 2 per target + halos + the tracks, with room to spare
    return int(model.ngeom + 400 + 5 * (_TRACK_SEGMENTS + 1))
