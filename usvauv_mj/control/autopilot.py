"""PID autopilots for the AUVs and LOS waypoint guidance for the USV, vectorised over vehicles.

One :class:`Autopilot` drives every vehicle of a scene. Each tick (default 10 Hz, i.e. 10
ticks per 1 s RL step) it reads the MuJoCo state, runs a bank of PID channels for all AUVs at
once, allocates the body wrench to the 8 thrusters of each AUV with direction-preserving
saturation, does the same for the USV's two propellers, and writes ``data.ctrl``.

AUV channels (per vehicle):

==========  =================================  ==========================================
channel     tracking mode                      hold mode (station keeping)
==========  =================================  ==========================================
0           surge speed over ground (m/s)      world x position (m)
1           sway speed over ground -> 0        world y position (m)
2           depth z (m), world heave force     same
3, 4        roll, pitch -> 0 (active, the      same
            Heavy's 4 vertical thrusters)
5           heading (rad, error wrapped)       heading held
==========  =================================  ==========================================

Roll and pitch are actively stabilised: the BlueROV2's metacentric height is only 1 cm
(r_B 0.01 m above r_G), too little to resist the 85 mm offset of the horizontal thrusters
below the centre of gravity at full surge. Surge has a still-water drag feed-forward
(D_l u + D_q u|u|). Gains are set by pole placement on the vehicle's rigid-body + added
inertia (see :func:`default_auv_gains`) and verified by the step-response tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numba
import numpy as np

from usvauv_mj.control.allocation import (
    BLUEROV2_HEAVY_THRUSTERS,
    USV_CRUISE_SPEED_M_S,
    USV_PROP_K_N_S2,
    USV_THRUSTERS,
    ThrustAllocator,
    ThrusterLayout,
    usv_shaft_speed,
)
from usvauv_mj.control.pid import PidGains, PidState, pid_init, pid_step, wrap_angle
from usvauv_mj.hydro.params import BLUEROV2_HEAVY, RigidBodyHydro
from usvauv_mj.scene import SceneIndex
from usvauv_mj.validate import GOT, in_range, positive, validate_fields

__all__ = [
    "default_usv_gains",
    "AutopilotConfig",
    "Autopilot",
    "default_auv_gains",
    "CRUISE_SPEED_MAX_M_S",
]

#: Fastest surge speed the BlueROV2 model holds at cruise depth with pitch held level, measured
#: on the MuJoCo model (docs/control.md, ``tests/test_control.py``): with pitch and
#: depth held, the four vectored T200s give at most ~114 N of steady surge force, whose
#: terminal speed is 0.85 m/s; 0.8 m/s leaves margin for the heading and depth loops.
CRUISE_SPEED_MAX_M_S = 0.8
#: The heading integrator only integrates errors smaller than this (integrator separation, an
#: anti-windup for large turns): a 179 deg turn would otherwise wind it up and hang off by
#: degrees afterwards (the bounded yaw moment alone does not prevent it while decelerating).
HEADING_INTEGRATOR_BAND_RAD = 0.1
def default_auv_gains(
    p: RigidBodyHydro = BLUEROV2_HEAVY, mass_kg: float = 13.735, inertia=(0.26, 0.23, 0.37)
) -> tuple[PidGains, PidGains]:
    """(tracking, hold) gains of the six AUV channels by pole placement.

    Each loop is a mass-damper ``(m + A) x'' + d x' = u``; a PD(+I) with natural frequency
    ``w`` and damping ratio 1 takes ``kp = (m+A) w^2``, ``kd = 2 (m+A) w - d``. Frequencies:
    depth 1.2 rad/s, roll/pitch 2.5 rad/s, heading 1.2 rad/s, station keeping 0.5 rad/s (all
    well below the 10 Hz tick and the 0.1 s thruster lag). Speed loops are PI on the
    velocity with the drag as feed-forward (kp 40 N s/m, ki 15 N/m: faster gains overshoot
    through the thruster lag). Heading is PID with a small integral that only integrates
    errors below :data:`HEADING_INTEGRATOR_BAND_RAD` (integrator separation; without it a
    179 deg turn wound it up into a 4-7 deg hang-off). Roll and pitch are PD: their restoring
    moment needs no integrator.
    """
    a = np.asarray(p.added_mass)
    m_t = mass_kg + 0.5 * (a[0] + a[1])
    m_z = mass_kg + a[2]
    i_r = np.asarray(inertia) + a[3:]

    def pd(m, w, d=0.0):
        return m * w * w, max(2.0 * m * w - d, 0.0)

    kz, dz = pd(m_z, 1.2)
    # Roll/pitch: stiffness must beat the destabilising Munk moment (Z_wdot - X_udot) u^2,
    # 7.9 N m/rad at 0.8 m/s, with margin; so the attitude loops are stiff rather than slow.
    munk = (a[2] - a[0]) * CRUISE_SPEED_MAX_M_S**2
    kr, dr = pd(i_r[0], 4.0)
    kpi, dpi = pd(i_r[1], 5.0, p.linear_damping[4])
    kpi += munk
    ky, dy = pd(i_r[2], 1.2)
    kx, dx = pd(m_t, 0.5, p.linear_damping[0])
    f_max = 150.0  # N: about what 4 T200s give along one axis
    # speed loops only trim the drag feed-forward; a small clamp keeps the demanded wrench
    # near the feasible set so that saturation scaling spares the attitude channels
    f_trim = 150.0
    m_max = 15.0  # N m
    # The yaw moment is clamped low, so that in a large turn the heading loop saturates and
    # its integrator is held by the conditional-integration anti-windup: it only integrates
    # the last ~35 deg. 0.6 N m still turns the vehicle at ~0.6 rad/s (yaw drag 1.5 r^2).
    n_max = 0.6
    track = PidGains(
        kp=[80.0, 80.0, kz, kr, kpi, ky],
        ki=[60.0, 60.0, 0.1 * kz, 0.0, 0.0, 0.05 * ky],
        kd=[0.0, 0.0, dz, dr, dpi, dy],
        output_min=[-f_trim, -f_trim, -f_max, -m_max, -m_max, -n_max],
        output_max=[f_trim, f_trim, f_max, m_max, m_max, n_max],
        integral_limit=[120.0, 120.0, 8.0, 0.0, 0.0, 0.1],
    )
    hold = PidGains(
        kp=[kx, kx, kz, kr, kpi, ky],
        ki=[0.1 * kx, 0.1 * kx, 0.1 * kz, 0.0, 0.0, 0.05 * ky],
        kd=[dx, dx, dz, dr, dpi, dy],
        output_min=[-f_max, -f_max, -f_max, -m_max, -m_max, -n_max],
        output_max=[f_max, f_max, f_max, m_max, m_max, n_max],
        integral_limit=[80.0, 80.0, 8.0, 0.0, 0.0, 0.1],
    )
    return track, hold


def default_usv_gains(speed_wn_rad_s: float = 1.5,
                      heading_wn_rad_s: float = 2.5) -> tuple[PidGains, PidGains]:
    """Pole-placement gains of the USV's speed PI and heading PID (Fossen 2021, §15.3).

    Both loops see a first-order plant m x' + d x = tau with Otter's numbers
    (:func:`~usvauv_mj.hydro.params.otter_rigid_body`): surge m = 60.5 kg (m + X_udot),
    d = X_u = 77.6 N s/m; yaw m = M66 = 45.3 kg m^2, d = N_r = 45.3 N m s. Speed: PI with
    both closed-loop poles at -wn (kp = 2 wn m - d, ki = m wn^2); heading: otter.py's own
    heading autopilot, lib/control.py PIDpolePlacement (fa70c26, 2024-03-28), zeta = 1,
    wn = 2.5 rad/s (kp = m wn^2, kd = 2 zeta wn m - d, ki = wn / 10 kp). Output limits: the
    pair's thrust (-120..240 N, the integrator may carry all of it: 194 N of surge drag at
    cruise) and +-90 N m.
    """
    from usvauv_mj.hydro.params import otter_rigid_body

    o = otter_rigid_body()
    m_u, d_u = o["mass_matrix"][0, 0], o["linear_damping"][0]
    m_r, d_r = o["mass_matrix"][5, 5], o["linear_damping"][5]
    w, wh = speed_wn_rad_s, heading_wn_rad_s
    speed = PidGains(kp=2 * w * m_u - d_u, ki=m_u * w * w, output_min=-120.0,
                     output_max=240.0, integral_limit=240.0)
    heading = PidGains(kp=m_r * wh * wh, ki=wh / 10 * m_r * wh * wh, kd=2 * wh * m_r - d_r,
                       output_min=-90.0, output_max=90.0, integral_limit=10.0)
    return speed, heading


@dataclass(frozen=True)
class AutopilotConfig:
    """Rates, limits and gains of the autopilots."""

    rate_hz: float = in_range(0.0, 200.0, 10.0, lo_open=True, expected="0 < rate <= 200 Hz",
                              message="{name} = {value}; expected {expected}")
    """Autopilot ticks per second; must divide the 1 s RL step into whole physics steps."""
    auv_layout: ThrusterLayout = BLUEROV2_HEAVY_THRUSTERS
    usv_layout: ThrusterLayout = USV_THRUSTERS
    auv_hydro: RigidBodyHydro = BLUEROV2_HEAVY
    speed_slew_m_s2: float = positive(0.5, message=GOT)
    """Largest rate of change of an AUV's speed setpoint (m/s^2); the thrusters could give
    ~5 m/s^2, the limit keeps step commands from winding up the speed loop."""
    usv_max_speed_m_s: float = positive(USV_CRUISE_SPEED_M_S, message=GOT)
    """USV cruise speed (m/s), :data:`~usvauv_mj.control.allocation.USV_CRUISE_SPEED_M_S`."""
    usv_arrival_radius_m: float = positive(1.0, message=GOT)
    """Within this distance of its waypoint the USV stops driving (m)."""
    usv_slowdown_m: float = positive(8.0, message=GOT)
    """The USV's speed ramps down linearly over this distance to the waypoint (m)."""
    usv_speed_gains: PidGains = field(default_factory=lambda: default_usv_gains()[0])
    """USV surge-speed PI (N per m/s): :func:`default_usv_gains`."""
    usv_heading_gains: PidGains = field(default_factory=lambda: default_usv_gains()[1])
    """USV heading PID (N m per rad): :func:`default_usv_gains`."""

    def __post_init__(self) -> None:
        validate_fields(self)

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz


def _yaw_roll_pitch(R: np.ndarray):
    """ZYX Euler angles (yaw, roll, pitch) of world_from_body rotations (n, 3, 3)."""
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    pitch = -np.arcsin(np.clip(R[:, 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    return yaw, roll, pitch


_GAIN_FIELDS = ("kp", "ki", "kd", "output_min", "output_max", "_integral_max")


@numba.njit(cache=True, inline="always")
def _wrap(a):
    r = np.fmod(a, 2.0 * math.pi)
    if r > math.pi:
        r -= 2.0 * math.pi
    if r <= -math.pi:
        r += 2.0 * math.pi
    return r


@numba.njit(cache=True, inline="always")
def _pid_channel(integral, e, e_int, rate, kp, ki, kd, lo, hi, imax, saturated, dt):
    """One PID channel (compiled): derivative on the measured rate, conditional integration
    when the output clamps or the actuators saturated in the direction of the error.
    Returns (output, new integral); ``e_int`` is the error fed to the integrator."""
    i_new = min(max(integral + e_int * dt, -imax), imax)
    u_pd = kp * e - kd * rate
    u = u_pd + ki * i_new
    if ((u > hi and e > 0) or (u < lo and e < 0) or (saturated and e * u > 0)):
        i_new = integral
        u = u_pd + ki * i_new
    return min(max(u, lo), hi), i_new


@numba.njit(cache=True, inline="always")
def _allocate_scaled(tau, pinv_t, inv_fwd, neg_inv_rev, thrust):
    """thrust = tau @ pinv_t scaled by the largest s <= 1 that respects every (asymmetric)
    limit, in place; returns s (compiled twin of ``ThrustAllocator.allocate``)."""
    worst = 1.0
    for i in range(pinv_t.shape[1]):
        f = 0.0
        for c in range(tau.shape[0]):
            f += tau[c] * pinv_t[c, i]
        thrust[i] = f
        worst = max(worst, f * inv_fwd[i], f * neg_inv_rev[i])
    s = 1.0 / worst
    for i in range(pinv_t.shape[1]):
        thrust[i] *= s
    return s


@numba.njit(cache=True, inline="always")
def _auv_tick_kernel(
    xmat,
    xpos,
    qvel,
    body,
    dof,
    hold,
    speed_ref,
    heading_ref,
    depth_ref,
    hold_xy,
    gains,
    integral,
    scale,
    pinv_t,
    inv_fwd,
    neg_inv_rev,
    dl,
    dq,
    dt,
    heading_band,
    thrust,
):  # pragma: no cover - compiled; checked against tick_reference
    """The whole AUV tick for every vehicle, compiled: the same arithmetic as
    :meth:`Autopilot.tick_reference` (channels, PID with conditional-integration anti-windup,
    least-norm allocation, direction-preserving saturation). ``gains`` is (2, 6, 6): mode
    (track, hold) x field (kp, ki, kd, lo, hi, integral bound) x channel. Updates
    ``integral``, ``scale`` and ``thrust`` in place."""
    n = body.shape[0]
    meas = np.empty(6)
    rate = np.empty(6)
    ref = np.empty(6)
    u = np.empty(6)
    tau = np.empty(6)
    for k in range(n):
        b = body[k]
        R = xmat[b]
        d = dof[k]
        vx, vy, vz = qvel[d], qvel[d + 1], qvel[d + 2]
        # body velocity R^T v
        vbx = R[0] * vx + R[3] * vy + R[6] * vz
        vby = R[1] * vx + R[4] * vy + R[7] * vz
        yaw = math.atan2(R[3], R[0])
        pitch = -math.asin(min(max(R[6], -1.0), 1.0))
        roll = math.atan2(R[7], R[8])
        h = 1 if hold[k] else 0
        if h:
            meas[0], meas[1] = xpos[b, 0], xpos[b, 1]
            rate[0], rate[1] = vx, vy
            ref[0], ref[1] = hold_xy[k, 0], hold_xy[k, 1]
        else:
            meas[0], meas[1] = vbx, vby
            rate[0], rate[1] = 0.0, 0.0
            ref[0], ref[1] = speed_ref[k], 0.0
        meas[2], rate[2], ref[2] = xpos[b, 2], vz, depth_ref[k]
        meas[3], rate[3], ref[3] = roll, qvel[d + 3], 0.0
        meas[4], rate[4], ref[4] = pitch, qvel[d + 4], 0.0
        meas[5], rate[5] = yaw, qvel[d + 5]
        sat = scale[k] < 1.0
        for c in range(6):
            e = _wrap(heading_ref[k] - yaw) if c == 5 else ref[c] - meas[c]
            # integrator separation on heading: integrate only the last heading_band rad
            e_int = 0.0 if (c == 5 and abs(e) > heading_band) else e
            u[c], integral[k, c] = _pid_channel(
                integral[k, c], e, e_int, rate[c], gains[h, 0, c], gains[h, 1, c],
                gains[h, 2, c], gains[h, 3, c], gains[h, 4, c], gains[h, 5, c], sat, dt)
        # forces: world-frame heave (and hold x/y), body-frame tracking surge/sway
        fwx = u[0] if h else 0.0
        fwy = u[1] if h else 0.0
        fwz = u[2]
        tau[0] = R[0] * fwx + R[3] * fwy + R[6] * fwz
        tau[1] = R[1] * fwx + R[4] * fwy + R[7] * fwz
        tau[2] = R[2] * fwx + R[5] * fwy + R[8] * fwz
        if not h:
            sref = speed_ref[k]
            tau[0] += u[0] + dl * sref + dq * sref * abs(sref)
            tau[1] += u[1]
        tau[3], tau[4], tau[5] = u[3], u[4], u[5]
        scale[k] = _allocate_scaled(tau, pinv_t, inv_fwd, neg_inv_rev, thrust[k])


class Autopilot:
    """Low-level control of one USV and N AUVs in a scene built by :mod:`usvauv_mj.scene`.

    Commands are set between ticks: :meth:`track` (speed, heading, depth per AUV),
    :meth:`hold` (station keeping at a world point), :meth:`set_usv_waypoint`. :meth:`tick`
    computes and writes the thrust commands.
    """

    def __init__(
        self, model: mujoco.MjModel, n_auvs: int, config: AutopilotConfig | None = None,
        index: SceneIndex | None = None,
    ) -> None:
        self.config = cfg = config or AutopilotConfig()
        self.n = n_auvs
        self.model = model
        if index is None:
            index = SceneIndex.from_model(model, n_auvs, cfg.auv_layout.n_thrusters,
                                          cfg.usv_layout.n_thrusters)
        elif index.n_auvs != n_auvs:
            raise ValueError(f"index covers {index.n_auvs} AUVs, the autopilot {n_auvs}")
        self.index = index
        self.auv_body = index.auv_body
        self.usv_body = index.usv_body
        self.auv_dof = index.auv_dof
        self.usv_dof = index.usv_dof
        self.auv_act = index.auv_act
        self.usv_act = index.usv_act
        self._auv_vel_idx = (self.auv_dof[:, None] + np.arange(6)).ravel()
        self.auv_alloc = ThrustAllocator(cfg.auv_layout)
        self.usv_alloc = ThrustAllocator(cfg.usv_layout, dofs=("surge", "yaw"))
        # what the compiled tick needs of the allocator, from its public attributes
        self._pinv_t = np.ascontiguousarray(self.auv_alloc.pinv.T)
        self._inv_fwd = 1.0 / cfg.auv_layout.max_forward_n
        self._neg_inv_rev = -1.0 / cfg.auv_layout.max_reverse_n
        self._usv_pinv_t = np.ascontiguousarray(self.usv_alloc.pinv.T)
        self._usv_inv_fwd = 1.0 / cfg.usv_layout.max_forward_n
        self._usv_neg_inv_rev = -1.0 / cfg.usv_layout.max_reverse_n
        self._no_waypoint = np.zeros(2)
        self.gains_track, self.gains_hold = default_auv_gains(cfg.auv_hydro)
        self._gains_cache: dict[tuple[bool, ...], PidGains] = {}
        self._packed_gains = np.stack(
            [
                np.stack([np.broadcast_to(getattr(g, f), (6,)) for f in _GAIN_FIELDS])
                for g in (self.gains_track, self.gains_hold)
            ]
        ).astype(np.float64)
        self._dl = cfg.auv_hydro.linear_damping[0]
        self._dq = cfg.auv_hydro.quadratic_damping[0]
        self.reset()

    # -- commands ---------------------------------------------------------------------------
    def reset(self) -> None:
        n = self.n
        self.speed_ref = np.zeros(n)
        self.speed_cmd = np.zeros(n)  # speed_ref after the slew-rate limit
        self.heading_ref = np.zeros(n)
        self.depth_ref = np.full(n, -30.0)
        self.hold_mode = np.zeros(n, dtype=bool)
        self.hold_xy = np.zeros((n, 2))
        self.state = pid_init((n, 6))
        self.scale = np.ones(n)
        self.usv_waypoint = None
        self._usv_gains = np.array([_gain_row(self.config.usv_speed_gains),
                                    _gain_row(self.config.usv_heading_gains)])
        self._usv_integral = np.zeros(2)
        self.usv_scale = np.ones(1)
        self.auv_thrust = np.zeros((n, self.config.auv_layout.n_thrusters))
        self.usv_thrust = np.zeros(self.config.usv_layout.n_thrusters)
        self._usv_ctrl = np.zeros(self.config.usv_layout.n_thrusters)

    def _switch(self, k: np.ndarray, hold: bool) -> None:
        changed = k[self.hold_mode[k] != hold]
        if changed.size:
            self.hold_mode[changed] = hold
            integral = self.state.integral.copy()
            integral[changed, :2] = 0.0  # velocity and position integrals mean different things
            self.speed_cmd[changed] = 0.0  # leaving or entering a hover: start from rest
            prev = self.state.prev_measurement.copy()
            prev[changed, :2] = np.nan
            self.state = self.state._replace(integral=integral, prev_measurement=prev)

    def track(self, speed_m_s, heading_rad, depth_m, which=None) -> None:
        """Speed-over-ground, heading and depth references for AUVs ``which`` (default all)."""
        k = np.arange(self.n) if which is None else np.atleast_1d(which)
        self._switch(k, False)
        self.speed_ref[k] = speed_m_s
        self.heading_ref[k] = wrap_angle(np.asarray(heading_rad, dtype=float))
        self.depth_ref[k] = depth_m

    def hold(self, xy_m, depth_m, which=None, heading_rad=None) -> None:
        """Station keeping at world points ``xy_m`` (k, 2) and depths for AUVs ``which``."""
        k = np.arange(self.n) if which is None else np.atleast_1d(which)
        self._switch(k, True)
        self.hold_xy[k] = xy_m
        self.depth_ref[k] = depth_m
        if heading_rad is not None:
            self.heading_ref[k] = heading_rad

    def set_usv_waypoint(self, xy_m) -> None:
        self.usv_waypoint = None if xy_m is None else np.asarray(xy_m, dtype=float).copy()

    # -- the tick ---------------------------------------------------------------------------
    def _gains(self) -> PidGains:
        key = tuple(self.hold_mode.tolist())
        g = self._gains_cache.get(key)
        if g is None:
            h = self.hold_mode[:, None]
            t, o = self.gains_track, self.gains_hold
            g = PidGains(
                *(
                    np.where(h, getattr(o, f), getattr(t, f))
                    for f in ("kp", "ki", "kd", "output_min", "output_max", "integral_limit")
                )
            )
            self._gains_cache[key] = g
        return g

    def _slew(self, dt: float) -> None:
        """Moves the speed setpoint toward the reference at the configured acceleration, so
        that a step command does not wind up the speed integrators."""
        step = self.config.speed_slew_m_s2 * dt
        self.speed_cmd += np.clip(self.speed_ref - self.speed_cmd, -step, step)

    def _gains5(self) -> PidGains:
        g = self._gains()
        key = ("5",) + tuple(self.hold_mode.tolist())
        g5 = self._gains_cache.get(key)
        if g5 is None:
            g5 = PidGains(*(getattr(g, f)[:, :5] for f in
                            ("kp", "ki", "kd", "output_min", "output_max", "integral_limit")))
            self._gains_cache[key] = g5
        return g5

    def tick(self, data: mujoco.MjData) -> None:
        """Computes the thrusts of every vehicle for the current state and writes data.ctrl.

        The AUV part runs compiled (:func:`_auv_tick_kernel`); :meth:`tick_reference` is the
        same computation written with the NumPy PID bank and allocator, used by the tests.
        """
        dt = self.config.dt_s
        self._slew(dt)
        _auv_tick_kernel(
            data.xmat,
            data.xpos,
            data.qvel,
            self.auv_body,
            self.auv_dof,
            self.hold_mode,
            self.speed_cmd,
            self.heading_ref,
            self.depth_ref,
            self.hold_xy,
            self._packed_gains,
            self.state.integral,
            self.scale,
            self._pinv_t,
            self._inv_fwd,
            self._neg_inv_rev,
            self._dl,
            self._dq,
            dt,
            HEADING_INTEGRATOR_BAND_RAD,
            self.auv_thrust,
        )
        data.ctrl[self.auv_act] = self.auv_thrust
        cfg = self.config
        wp = self.usv_waypoint
        _usv_tick_kernel(data.xmat, data.xpos, data.qvel, self.usv_body, self.usv_dof,
                         self._no_waypoint if wp is None else wp, wp is not None,
                         cfg.usv_max_speed_m_s, cfg.usv_arrival_radius_m, cfg.usv_slowdown_m,
                         self._usv_gains, self._usv_integral, self.usv_scale, self._usv_pinv_t,
                         self._usv_inv_fwd, self._usv_neg_inv_rev, dt, self.usv_thrust,
                         USV_PROP_K_N_S2[0], USV_PROP_K_N_S2[1], self._usv_ctrl)
        data.ctrl[self.usv_act] = self._usv_ctrl

    def tick_reference(self, data: mujoco.MjData) -> None:
        """:meth:`tick` in NumPy (the PID bank of :mod:`usvauv_mj.control.pid`)."""
        dt = self.config.dt_s
        self._slew(dt)
        R = data.xmat[self.auv_body].reshape(-1, 3, 3)
        pos = data.xpos[self.auv_body]
        qv = data.qvel[self._auv_vel_idx].reshape(-1, 6)
        v_world, w_body = qv[:, :3], qv[:, 3:]
        v_body = np.einsum("nji,nj->ni", R, v_world)
        yaw, roll, pitch = _yaw_roll_pitch(R)
        hold = self.hold_mode
        # channel measurements, rates and setpoints (n, 6)
        meas = np.empty((self.n, 6))
        rate = np.empty((self.n, 6))
        ref = np.zeros((self.n, 6))
        meas[:, 0] = np.where(hold, pos[:, 0], v_body[:, 0])
        meas[:, 1] = np.where(hold, pos[:, 1], v_body[:, 1])
        rate[:, 0] = np.where(hold, v_world[:, 0], 0.0)
        rate[:, 1] = np.where(hold, v_world[:, 1], 0.0)
        ref[:, 0] = np.where(hold, self.hold_xy[:, 0], self.speed_cmd)
        ref[:, 1] = np.where(hold, self.hold_xy[:, 1], 0.0)
        meas[:, 2], rate[:, 2], ref[:, 2] = pos[:, 2], v_world[:, 2], self.depth_ref
        meas[:, 3], rate[:, 3] = roll, w_body[:, 0]
        meas[:, 4], rate[:, 4] = pitch, w_body[:, 1]
        meas[:, 5], rate[:, 5] = yaw, w_body[:, 2]
        g = self._gains()
        u = np.empty((self.n, 6))
        u[:, :5], st = pid_step(
            self._gains5(),
            PidState(self.state.integral[:, :5], self.state.prev_measurement[:, :5]),
            ref[:, :5],
            meas[:, :5],
            dt,
            measurement_rate=rate[:, :5],
            actuator_scale=self.scale[:, None],
        )
        # heading: wrapped error, integrator separation (see HEADING_INTEGRATOR_BAND_RAD)
        e = wrap_angle(self.heading_ref - yaw)
        i_old = self.state.integral[:, 5]
        i_max = g._integral_max[:, 5]
        e_int = np.where(np.abs(e) > HEADING_INTEGRATOR_BAND_RAD, 0.0, e)
        i_new = np.clip(i_old + e_int * dt, -i_max, i_max)
        lo, hi = g.output_min[:, 5], g.output_max[:, 5]
        u_pd = g.kp[:, 5] * e - g.kd[:, 5] * rate[:, 5]
        uc = u_pd + g.ki[:, 5] * i_new
        freeze = ((uc > hi) & (e > 0)) | ((uc < lo) & (e < 0)) | ((self.scale < 1) & (e * uc > 0))
        i_new = np.where(freeze, i_old, i_new)
        u[:, 5] = np.clip(u_pd + g.ki[:, 5] * i_new, lo, hi)
        self.state = PidState(np.column_stack([st.integral, i_new]),
                              np.column_stack([st.prev_measurement, yaw]))
        # forces: tracking channels 0/1 are body-frame, hold channels and heave world-frame
        f_world = np.zeros((self.n, 3))
        f_world[:, 2] = u[:, 2]
        f_world[:, 0] = np.where(hold, u[:, 0], 0.0)
        f_world[:, 1] = np.where(hold, u[:, 1], 0.0)
        tau = np.empty((self.n, 6))
        tau[:, :3] = np.einsum("nji,nj->ni", R, f_world)
        s = self.speed_cmd
        ff = self._dl * s + self._dq * s * np.abs(s)
        tau[:, 0] += np.where(hold, 0.0, u[:, 0] + ff)
        tau[:, 1] += np.where(hold, 0.0, u[:, 1])
        tau[:, 3:] = u[:, 3:]
        alloc = self.auv_alloc.allocate(tau)
        self.scale[:] = alloc.scale
        self.auv_thrust[:] = alloc.thrust_n
        data.ctrl[self.auv_act] = alloc.thrust_n
        self._usv_tick_reference(data, dt)

    def _usv_tick_reference(self, data: mujoco.MjData, dt: float) -> None:
        """The USV's LOS guidance and its two PID channels in plain Python (the reference of
        :func:`_usv_tick_kernel`)."""
        cfg = self.config
        b = self.usv_body
        xm = data.xmat[b]
        c, sn = float(xm[0]), float(xm[3])
        yaw = math.atan2(sn, c)
        v = data.qvel[self.usv_dof : self.usv_dof + 6]
        u_surge = c * float(v[0]) + sn * float(v[1])
        r = float(v[5])
        speed_ref, heading_err = 0.0, 0.0
        if self.usv_waypoint is not None:
            dx = float(self.usv_waypoint[0] - data.xpos[b, 0])
            dy = float(self.usv_waypoint[1] - data.xpos[b, 1])
            dist = math.hypot(dx, dy)
            if dist >= cfg.usv_arrival_radius_m:
                # LOS to the waypoint, slowing down linearly over the last metres, and turning
                # on the spot first when the waypoint is far off the bow
                heading_err = float(wrap_angle(math.atan2(dy, dx) - yaw))
                speed_ref = (
                    cfg.usv_max_speed_m_s
                    * min(1.0, dist / cfg.usv_slowdown_m)
                    * max(0.0, math.cos(heading_err))
                )
        saturated = self.usv_scale[0] < 1.0
        g, integral = self._usv_gains, self._usv_integral
        out = []
        for ch, (err, rate) in enumerate(((speed_ref - u_surge, 0.0), (heading_err, r))):
            kp, ki, kd, lo, hi, imax = g[ch]
            i_new = min(max(integral[ch] + err * dt, -imax), imax)
            u_pd = kp * err - kd * rate
            u = u_pd + ki * i_new
            if ((u > hi and err > 0) or (u < lo and err < 0) or saturated) and err * u > 0:
                i_new = integral[ch]
                u = u_pd + ki * i_new
            integral[ch] = i_new
            out.append(min(max(u, lo), hi))
        alloc = self.usv_alloc.allocate(np.array(out))
        self.usv_scale[0] = float(alloc.scale)
        self.usv_thrust[:] = alloc.thrust_n
        data.ctrl[self.usv_act] = usv_shaft_speed(alloc.thrust_n)


@numba.njit(cache=True, inline="always")
def _usv_tick_kernel(xmat, xpos, qvel, body, dof, waypoint, has_waypoint, max_speed, arrival,
                     slowdown, gains, integral, scale, pinv_t, inv_fwd, neg_inv_rev, dt,
                     thrust, k_pos, k_neg, ctrl):  # pragma: no cover - compiled; checked
    # against the reference
    """:meth:`Autopilot._usv_tick_reference`, compiled."""
    c, sn = xmat[body, 0], xmat[body, 3]
    yaw = math.atan2(sn, c)
    u_surge = c * qvel[dof] + sn * qvel[dof + 1]
    r = qvel[dof + 5]
    speed_ref, heading_err = 0.0, 0.0
    if has_waypoint:
        dx = waypoint[0] - xpos[body, 0]
        dy = waypoint[1] - xpos[body, 1]
        dist = math.hypot(dx, dy)
        if dist >= arrival:
            heading_err = _wrap(math.atan2(dy, dx) - yaw)
            speed_ref = max_speed * min(1.0, dist / slowdown) * max(0.0, math.cos(heading_err))
    saturated = scale[0] < 1.0
    out = np.empty(2)
    for ch in range(2):
        err = speed_ref - u_surge if ch == 0 else heading_err
        rate = 0.0 if ch == 0 else r
        out[ch], integral[ch] = _pid_channel(
            integral[ch], err, err, rate, gains[ch, 0], gains[ch, 1], gains[ch, 2],
            gains[ch, 3], gains[ch, 4], gains[ch, 5], saturated, dt)
    scale[0] = _allocate_scaled(out, pinv_t, inv_fwd, neg_inv_rev, thrust)
    for i in range(thrust.shape[0]):  # shaft speed of the thrust (usv_shaft_speed)
        f = thrust[i]
        ctrl[i] = math.sqrt(f / k_pos) if f > 0 else -math.sqrt(-f / k_neg)


def _gain_row(g: PidGains) -> list[float]:
    first = lambda a: float(np.ravel(a)[0])  # noqa: E731
    ki = first(g.ki)
    imax = first(g.integral_limit) / ki if ki > 0 else math.inf
    return [first(g.kp), ki, first(g.kd), first(g.output_min), first(g.output_max), imax]
