"""A procedural seabed for the pictures: sand with sand waves and rock outcrops.

The physics' seabed is the plane z = -depth (the scene's only world collider). What the
cameras see is a visual height field over it (``contype = conaffinity = 0``) with a texture,
both generated here from a fixed seed (no downloaded assets; the task's random state is never
touched, so rendering changes no episode):

* relief (:func:`seabed_relief_m`), on a 1 m grid: a broad undulation (wavelengths 40-200 m,
  0.4 m rms), sand waves (wavelength ~14 m, crests across 20 deg, ~0.5 m high; sand waves of
  metres in height and tens of metres in length are the common bedform of sandy shelf seas,
  Ashley 1990, J. Sediment. Petrol. 60), and a few outcrops of boulders 0.3-1.6 m high;
* texture (:func:`seabed_texture`): sand tones with grain, ripples of 1.5 m wavelength
  (current ripples are decimetres long; these are drawn larger so that they read at the
  cameras' 10-60 m), darker troughs and grey rock where the boulders are.

The surface stays within a few decimetres of the plane under the sensor nodes' average
position, and the nodes are drawn on it (:meth:`usvauv_mj.rendering.visuals.SceneVisuals.
seabed_height`).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from usvauv_mj.domain import DOMAIN

__all__ = [
    "SEABED_GEOM",
    "SEABED_HFIELD",
    "SEABED_MATERIAL",
    "SEABED_MARGIN_M",
    "SEABED_GRID_N",
    "SEABED_TEXTURE_PX",
    "SEABED_ELEVATION_RANGE_M",
    "SEABED_BASE_M",
    "seabed_relief_m",
    "seabed_texture",
    "fill_seabed",
]

SEABED_GEOM = "seabed_relief"
SEABED_HFIELD = "seabed_relief"
SEABED_MATERIAL = "seabed_sand"
SEABED_MARGIN_M = 100.0
"""The drawn seabed reaches this far beyond the area on every side (m): farther than the
underwater cameras see (``world.UNDERWATER_FOG_END_M``), so that an AUV near the edge does
not see the world end."""
SEABED_GRID_N = 321
"""Height-field nodes per side: 1.25 m spacing over the 400 m drawn (area and margins)."""
SEABED_TEXTURE_PX = 1536
"""Texture side (pixels): 0.26 m per texel over 400 m."""
SEABED_BASE_M = 1.5
"""Depth of the height field's base below the seabed plane (m): the deepest trough."""
SEABED_ELEVATION_RANGE_M = 4.0
"""Elevations the field can show above its base (m): troughs to the tallest boulder."""
_SEED = 20240531  # fixed: the same seabed in every picture
_EDGE_RAMP_M = 10.0  # the relief fades to the plane's level over this width at the edges


def _fft_noise(rng: np.random.Generator, n: int, spacing_m: float, lam_lo_m: float,
               lam_hi_m: float, direction_deg: float | None = None,
               spread_deg: float = 180.0) -> np.ndarray:
    """Zero-mean, unit-std periodic noise with wavelengths in [lam_lo, lam_hi] (and, given a
    direction, wave vectors within +-spread of it): white noise filtered in Fourier space."""
    k = np.fft.fftfreq(n, d=spacing_m)
    kx, ky = np.meshgrid(k, k)
    kk = np.hypot(kx, ky)
    mask = (kk >= 1.0 / lam_hi_m) & (kk <= 1.0 / lam_lo_m)
    if direction_deg is not None:
        ang = np.degrees(np.arctan2(ky, kx)) - direction_deg
        ang = (ang + 90.0) % 180.0 - 90.0  # +-k are the same wave
        mask &= np.abs(ang) <= spread_deg
    spec = np.fft.fft2(rng.standard_normal((n, n))) * mask
    field = np.real(np.fft.ifft2(spec))
    std = field.std()
    return field / std if std > 0 else field


@functools.lru_cache(maxsize=4)
def _boulders(area_m: tuple[float, float]) -> np.ndarray:
    """(m, 4) boulders: x, y (m, world), radius (m), height (m), in a few outcrops inside the
    area [0, X] x [0, Y]."""
    rng = np.random.default_rng(_SEED + 1)
    out = []
    for _ in range(5):
        cx, cy = rng.uniform(0.12, 0.88, 2) * np.asarray(area_m)
        spread = rng.uniform(4.0, 9.0)
        for _ in range(int(rng.integers(12, 28))):
            x, y = cx + rng.normal(0, spread), cy + rng.normal(0, spread)
            h = float(rng.uniform(0.3, 1.6))
            out.append((x, y, h * rng.uniform(1.2, 2.0), h))
    return np.asarray(out)


def _boulder_field(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Height (m) of the boulders on a grid (rows y, columns x): each a smooth dome
    h (1 - (r/R)^2)^1.5, the tallest where they overlap."""
    out = np.zeros((len(ys), len(xs)))
    for x, y, r, h in _boulders((DOMAIN.x_m, DOMAIN.y_m)):  # each in its window of the grid
        i0, i1 = np.searchsorted(ys, (y - r, y + r))
        j0, j1 = np.searchsorted(xs, (x - r, x + r))
        if i1 <= i0 or j1 <= j0:
            continue
        q = ((xs[None, j0:j1] - x) ** 2 + (ys[i0:i1, None] - y) ** 2) / (r * r)
        win = out[i0:i1, j0:j1]
        np.maximum(win, h * np.clip(1.0 - q, 0.0, None) ** 1.5, out=win)
    return out


def _span() -> tuple[float, float]:
    """(lo, hi) world coordinate (m) of the drawn seabed's square, on both axes."""
    return -SEABED_MARGIN_M, max(DOMAIN.x_m, DOMAIN.y_m) + SEABED_MARGIN_M


@functools.lru_cache(maxsize=4)
def seabed_relief_m(n: int = SEABED_GRID_N) -> np.ndarray:
    """(n, n) seabed elevation above the plane z = -depth (m) on the drawn square
    (area and margins, :data:`SEABED_MARGIN_M`), rows along y, columns along x (module
    docstring). Deterministic; the result must not be written."""
    lo, hi = _span()
    rng = np.random.default_rng(_SEED)
    spacing = (hi - lo) / (n - 1)
    m = n - 1  # periodic noise on n - 1 nodes, the last row/column repeating the first
    broad = 0.4 * _fft_noise(rng, m, spacing, 40.0, 200.0)
    waves = 0.18 * _fft_noise(rng, m, spacing, 11.0, 18.0, direction_deg=20.0, spread_deg=12.0)
    # sand waves are asymmetric: sharper crests, flatter troughs
    waves = waves + 0.25 * np.abs(waves) - 0.25 * np.abs(waves).mean()
    base = np.pad(broad + waves, ((0, 1), (0, 1)), mode="wrap")
    xs = np.linspace(lo, hi, n)
    relief = base + _boulder_field(xs, xs)
    relief -= np.median(relief)
    # level at the outer edges (the side walls of the height field stay out of sight)
    ramp = np.clip(np.minimum(xs - lo, hi - xs) / _EDGE_RAMP_M, 0.0, 1.0)
    ramp = np.minimum.outer(ramp, ramp)
    relief *= ramp * ramp * (3 - 2 * ramp)
    relief = np.clip(relief, -SEABED_BASE_M + 0.05, SEABED_ELEVATION_RANGE_M - SEABED_BASE_M)
    relief.setflags(write=False)
    return relief


@functools.lru_cache(maxsize=2)
def seabed_texture(px: int = SEABED_TEXTURE_PX) -> np.ndarray:
    """(px, px, 3) uint8 texture of the drawn square, row 0 at its low y, column 0 at its
    low x (module docstring). Deterministic; the result must not be written."""
    lo, hi = _span()
    rng = np.random.default_rng(_SEED + 2)
    spacing = (hi - lo) / px
    xs = lo + (np.arange(px) + 0.5) * spacing
    tone = _fft_noise(rng, px, spacing, 8.0, 80.0).astype(np.float32)
    grain = rng.standard_normal((px, px), dtype=np.float32)
    ripples = np.sin(2 * math.pi * _ripple_phase(rng, px, spacing)).astype(np.float32)
    light = 1.0 + 0.07 * tone + 0.05 * grain + 0.05 * ripples
    # troughs of the relief hold darker, finer sediment
    n = SEABED_GRID_N
    rel = _bilinear(seabed_relief_m(n), np.linspace(lo, hi, n), xs)
    light *= 1.0 + 0.12 * np.clip(rel / 0.5, -1.0, 1.0).astype(np.float32)
    cover = np.clip(_boulder_field(xs, xs) / 0.15, 0.0, 1.0).astype(np.float32)[..., None]
    sand = np.array([0.74, 0.67, 0.50], np.float32) * light[..., None]
    rock = np.array([0.42, 0.41, 0.38], np.float32) * (1.0 + 0.15 * grain
                                                       + 0.08 * tone)[..., None]
    img = sand * (1.0 - cover) + rock * cover
    out = np.clip(img * 255.0, 0, 255).astype(np.uint8)
    out.setflags(write=False)
    return out


def _ripple_phase(rng: np.random.Generator, px: int, spacing_m: float) -> np.ndarray:
    """Phase (cycles) of sinuous ripples: crests across 20 deg, 1.5 m apart, meandering."""
    xs = (np.arange(px) + 0.5) * spacing_m
    gx, gy = np.meshgrid(xs, xs)
    a = math.radians(20.0)
    along = gx * math.cos(a) + gy * math.sin(a)
    wiggle = 0.6 * _fft_noise(rng, px, spacing_m, 6.0, 30.0)
    return (along + wiggle) / 1.5


def _bilinear(grid_vals: np.ndarray, grid_x: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a square grid (rows y, columns x) at the points
    ``pts x pts`` (rows y)."""
    i = np.clip(np.searchsorted(grid_x, pts) - 1, 0, len(grid_x) - 2)
    w = (pts - grid_x[i]) / (grid_x[i + 1] - grid_x[i])
    rows = grid_vals[i] * (1 - w)[:, None] + grid_vals[i + 1] * w[:, None]
    return rows[:, i] * (1 - w)[None, :] + rows[:, i + 1] * w[None, :]


def fill_seabed(model) -> bool:
    """Writes the relief and the texture into a scene model that has the seabed field
    (:func:`usvauv_mj.scene.world.add_world` with visuals); a GL context made afterwards
    uploads them (one made before needs ``mjr_uploadHField`` / ``mjr_uploadTexture``).

    Returns:
        Whether the model has the seabed field.
    """
    import mujoco

    hf = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, SEABED_HFIELD)
    if hf < 0:
        return False
    nrow, ncol = int(model.hfield_nrow[hf]), int(model.hfield_ncol[hf])
    lo, hi = _span()
    if nrow != ncol or not math.isclose(2.0 * float(model.hfield_size[hf, 0]), hi - lo):
        raise ValueError(f"seabed height field {nrow} x {ncol} over "
                         f"{2 * model.hfield_size[hf, :2]} m: expected a square over "
                         f"{hi - lo:g} m (scene.world.add_world)")
    relief = seabed_relief_m(nrow)
    adr = int(model.hfield_adr[hf])
    data = (relief + SEABED_BASE_M) / SEABED_ELEVATION_RANGE_M
    model.hfield_data[adr : adr + data.size] = np.clip(data, 0.0, 1.0).astype(np.float32).ravel()
    tex = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, SEABED_MATERIAL)
    if tex >= 0:
        w, h = int(model.tex_width[tex]), int(model.tex_height[tex])
        img = seabed_texture(w) if w == h else None
        if img is None or int(model.tex_nchannel[tex]) != 3:
            raise ValueError(f"seabed texture {w} x {h}: expected a square RGB texture")
        tadr = int(model.tex_adr[tex])
        # MuJoCo maps a height field's texture with its first row at the far (+y) edge
        model.tex_data[tadr : tadr + img.size] = img[::-1].ravel()
    return True
