"""The world of a rendered scene: seabed, water surface, sky, light, fog and the overview camera.

The seabed that is drawn is a height field with a generated texture
(:mod:`usvauv_mj.scene.seabed`) over the physics' plane, which the render scene hides.

:func:`add_world` writes these into the MJCF of :func:`usvauv_mj.scene.build_scene_xml`. All
of it is visual: the water surface is a height field geom with ``contype = conaffinity = 0`` on
the world body, whose elevations :class:`usvauv_mj.rendering.visuals.SceneVisuals` refreshes
from the active sea before each render; the seabed plane is the scene's only world collider,
as before.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from usvauv_mj.scene.seabed import (
    SEABED_BASE_M,
    SEABED_ELEVATION_RANGE_M,
    SEABED_GEOM,
    SEABED_GRID_N,
    SEABED_HFIELD,
    SEABED_MARGIN_M,
    SEABED_MATERIAL,
    SEABED_TEXTURE_PX,
)

__all__ = [
    "WATER_GEOM",
    "WATER_HFIELD",
    "WATER_GRID_N",
    "WATER_ELEVATION_RANGE_M",
    "OVERVIEW_CAMERA",
    "look_at_xyaxes",
    "UNDERWATER_FOG_START_M",
    "UNDERWATER_FOG_END_M",
    "add_world",
]

WATER_GEOM = "water_surface"
WATER_HFIELD = "water_surface"
WATER_GRID_N = 81
"""Height-field nodes per side: 2.5 m spacing over 200 m, 40 nodes per 100 m wind-sea
wavelength (Tp = 8 s: L = g Tp^2 / 2 pi = 100 m)."""
WATER_ELEVATION_RANGE_M = 24.0
"""Elevations the height field can show around its centre line (m): the tide's 5 m amplitude
(paper Table II) plus the long and wind waves of the ``extreme`` preset, with margin."""
OVERVIEW_CAMERA = "overview"
UNDERWATER_FOG_START_M = 8.0
"""Distance up to which the underwater cameras see without fog (m)."""
UNDERWATER_FOG_END_M = 70.0
"""Distance at which the underwater cameras' fog is opaque (m): a dark target is seen to
about ln(50) / c (a 2 % contrast threshold; Duntley 1952), 65 m in clear oceanic water of
beam attenuation c = 0.06 1/m (Jerlov types I-II; Mobley 1994, Light and Water, ch. 3), where
the AUVs see the seabed 20 m below them. A visual scale: MuJoCo's fog is linear in distance."""

_OVERVIEW_POS = (-45.0, -75.0, 125.0)
_OVERVIEW_AT = (100.0, 95.0, -70.0)
_WATER_RGBA = "0.05 0.28 0.42 0.55"
_FOG_RGBA = "0.03 0.16 0.24 1"


def _f(*v: float) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def look_at_xyaxes(pos, target) -> str:
    """MJCF ``xyaxes`` of a camera at ``pos`` looking at ``target``, image up towards +z."""
    import numpy as np

    fwd = np.asarray(target, float) - np.asarray(pos, float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    return _f(*right, *up)


def add_world(scene: ET.Element, domain_x_m: float, domain_y_m: float, depth_m: float,
              visuals: bool = True) -> None:
    """Adds the world to a scene's MJCF tree (``visual``, ``asset``, ``worldbody``).

    Args:
        scene: the ``<mujoco>`` element; it must have ``asset`` and ``worldbody`` children.
        domain_x_m, domain_y_m: the area (m); the world spans [0, X] x [0, Y].
        depth_m: water depth (m); the seabed is the plane z = -depth.
        visuals: also the water surface and the overview camera (the render twin); the
            physics model has the seabed and the light alone.
    """
    extent = max(domain_x_m, domain_y_m)
    visual = scene.find("visual")
    if visual is None:
        visual = ET.SubElement(scene, "visual")
    visual.clear()
    ET.SubElement(visual, "headlight", diffuse="0.35 0.35 0.35", ambient="0.25 0.27 0.3",
                  specular="0 0 0")
    # fog distances are fractions of the model extent (MuJoCo's statistic/extent = 200 m)
    ET.SubElement(visual, "map", znear="0.0005", zfar="10",
                  fogstart=f"{UNDERWATER_FOG_START_M / extent:.6g}",
                  fogend=f"{UNDERWATER_FOG_END_M / extent:.6g}", haze="0.3")
    ET.SubElement(visual, "rgba", fog=_FOG_RGBA, haze="0.6 0.75 0.9 1")
    ET.SubElement(visual, "quality", shadowsize="2048", offsamples="0")
    ET.SubElement(visual, "global", offwidth="1920", offheight="1080", fovy="45")

    asset = scene.find("asset")
    for el in list(asset):
        if el.get("name") == "seabed":
            asset.remove(el)
    ET.SubElement(asset, "texture", name="sky", type="skybox", builtin="gradient",
                  rgb1="0.55 0.72 0.9", rgb2="0.95 0.97 1.0", width="512", height="512")
    # the physics plane's own material (a scene with visuals draws the relief instead): a
    # fine random speckle over a 10 m checker of two close tones
    ET.SubElement(asset, "texture", name="seabed", type="2d", builtin="checker", mark="random",
                  random="0.04", rgb1="0.62 0.56 0.42", rgb2="0.58 0.52 0.39",
                  markrgb="0.75 0.7 0.55", width="512", height="512")
    ET.SubElement(asset, "material", name="seabed", texture="seabed", texuniform="true",
                  texrepeat="0.05 0.05", specular="0.05", shininess="0.05")
    ET.SubElement(asset, "material", name="water", rgba=_WATER_RGBA, specular="0.6",
                  shininess="0.8", reflectance="0")
    half_x, half_y = domain_x_m / 2, domain_y_m / 2
    if visuals:
        ET.SubElement(asset, "hfield", name=WATER_HFIELD, nrow=str(WATER_GRID_N),
                      ncol=str(WATER_GRID_N),
                      size=_f(half_x, half_y, WATER_ELEVATION_RANGE_M, 0.05))
        # the seabed that is drawn: relief and texture generated by scene.seabed
        # (filled in after compiling); builtin="flat" only reserves the texture's memory
        drawn = max(domain_x_m, domain_y_m) / 2 + SEABED_MARGIN_M
        ET.SubElement(asset, "hfield", name=SEABED_HFIELD, nrow=str(SEABED_GRID_N),
                      ncol=str(SEABED_GRID_N),
                      size=_f(drawn, drawn, SEABED_ELEVATION_RANGE_M, 0.5))
        ET.SubElement(asset, "texture", name=SEABED_MATERIAL, type="2d", builtin="flat",
                      rgb1="0.74 0.67 0.5", width=str(SEABED_TEXTURE_PX),
                      height=str(SEABED_TEXTURE_PX))
        ET.SubElement(asset, "material", name=SEABED_MATERIAL, texture=SEABED_MATERIAL,
                      texuniform="false", texrepeat="1 1", specular="0.03", shininess="0.02")

    world = scene.find("worldbody")
    for el in list(world):
        if el.tag in ("light", "geom") and el.get("name") in (None, "seabed"):
            world.remove(el)
    ET.SubElement(world, "light", name="sun", pos=_f(half_x, half_y, 300), dir="0.3 0.2 -1",
                  directional="true", diffuse="0.75 0.75 0.72", specular="0.2 0.2 0.2",
                  castshadow="false")
    # the physics' seabed; in a scene with visuals it is hidden (group 3) under the relief
    ET.SubElement(world, "geom", name="seabed", type="plane", material="seabed",
                  pos=_f(half_x, half_y, -depth_m), size=_f(half_x, half_y, 0.1),
                  **({"group": "3"} if visuals else {}))
    if not visuals:
        return
    centre = max(domain_x_m, domain_y_m) / 2  # the drawn square is centred on the area's
    ET.SubElement(world, "geom", name=SEABED_GEOM, type="hfield", hfield=SEABED_HFIELD,
                  pos=_f(centre, centre, -depth_m - SEABED_BASE_M), material=SEABED_MATERIAL,
                  contype="0", conaffinity="0", group="0", density="0")
    # the surface: z = pos + elevation * data; the visuals move pos to follow the sea
    ET.SubElement(world, "geom", name=WATER_GEOM, type="hfield", hfield=WATER_HFIELD,
                  pos=_f(half_x, half_y, -WATER_ELEVATION_RANGE_M / 2), material="water",
                  contype="0", conaffinity="0", group="1", density="0")
    # overview: the whole area from the south-west, above the surface
    ET.SubElement(world, "camera", name=OVERVIEW_CAMERA, mode="fixed",
                  pos=_f(*_OVERVIEW_POS), xyaxes=look_at_xyaxes(_OVERVIEW_POS, _OVERVIEW_AT),
                  fovy="45")
