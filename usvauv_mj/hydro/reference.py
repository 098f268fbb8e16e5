"""Pure-NumPy reference of the native kernel's equations: the test oracle.

Line for line the same physics as ``_kernel.c`` (see its header for the equations and
sources), written for clarity, not speed. :func:`passive_forces` returns the generalised
forces the kernel adds to ``qfrc_passive``; :func:`python_callback` wraps it as a (slow)
Python ``mjcb_passive`` for the benchmark.
"""

from __future__ import annotations

import mujoco
import numpy as np

from usvauv_mj.hydro.native import Hydrodynamics, armature_for
from usvauv_mj.hydro.ocean import OceanSnapshot
from usvauv_mj.hydro.params import HullHydro, RigidBodyHydro

__all__ = ["passive_forces", "body_wrench_terms", "python_callback"]


def _sample(ocean: OceanSnapshot, p, t):
    vel, eta = ocean.sample(p[0], p[1], p[2], t)
    return vel, float(eta)


def _add_wrench(qfrc, R, p, F, M, P):
    tq = np.cross(np.asarray(P) - p, F) + M
    qfrc[:3] += F
    qfrc[3:6] += R.T @ tq


def body_wrench_terms(model, data, hydro: Hydrodynamics, name: str) -> tuple[np.ndarray, dict]:
    """Generalised force (6,) on one vehicle's free joint and its named parts (world frame).

    Returns:
        (qfrc, parts) where parts holds ``buoyancy_force``, ``damping_body`` (6,),
        ``submerged_fraction`` and ``relative_velocity_body`` (6,).
    """
    p_h: RigidBodyHydro | HullHydro = hydro.vehicles[name]
    ocean = hydro.ocean
    rho = hydro.water.density_kg_m3
    g = -model.opt.gravity[2]
    bid, dadr = hydro.body_ids[name], hydro.dof_adr[name]
    p = data.xpos[bid].copy()
    R = data.xmat[bid].reshape(3, 3).copy()
    qv = data.qvel[dadr : dadr + 6]
    qa = data.qacc_warmstart[dadr : dadr + 3]
    t = data.time
    qf = np.zeros(6)
    parts: dict = {}
    uc, eta = _sample(ocean, p, t)
    if isinstance(p_h, RigidBodyHydro):
        cob = R @ np.asarray(p_h.r_cob_body_m)
        P = p + cob
        eta_c = float(ocean.eta_only(P[0], P[1], t))
        frac = float(np.clip((eta_c - (P[2] - 0.5 * p_h.height_m)) / p_h.height_m, 0.0, 1.0))
        Fb = np.array([0.0, 0.0, rho * g * p_h.volume_m3 * frac])
        _add_wrench(qf, R, p, Fb, np.zeros(3), P)
        parts["buoyancy_force"] = Fb
        mfk = rho * p_h.volume_m3
    else:
        vsub = 0.0
        Fsum = np.zeros(3)
        for k, c_body in enumerate(p_h.columns_body_m):
            P = p + R @ np.asarray(c_body)
            eta_k = float(ocean.eta_only(P[0], P[1], t))
            s = float(np.clip(eta_k - P[2], 0.0, p_h.column_height_m))
            if s <= 0.0:
                continue
            v, hc = p_h.column_volume_m3(k, s)
            Fb = np.array([0.0, 0.0, rho * g * v])
            P = P + hc * R[:, 2]  # the centroid, on the column's body-fixed axis
            _add_wrench(qf, R, p, Fb, np.zeros(3), P)
            Fsum += Fb
            vsub += v
        frac = float(np.clip(vsub / p_h.design_volume_m3, 0.0, 1.0))
        parts["buoyancy_force"] = Fsum
        mfk = 0.0
    parts["submerged_fraction"] = frac
    if frac <= 0.0:
        parts["damping_body"] = np.zeros(6)
        parts["relative_velocity_body"] = np.zeros(6)
        return qf, parts
    vr = R.T @ (qv[:3] - uc)
    w = np.array(qv[3:6])
    nu = np.concatenate([vr, w])
    parts["relative_velocity_body"] = nu
    Dl, Dq, A = (np.asarray(x) for x in (p_h.linear_damping, p_h.quadratic_damping, p_h.added_mass))
    tau = -(Dl + Dq * np.abs(nu)) * nu * frac
    if isinstance(p_h, HullHydro) and p_h.crossflow_length_m * p_h.crossflow_draft_m > 0:
        n = p_h.crossflow_strips
        dx = p_h.crossflow_length_m / n
        x = -0.5 * p_h.crossflow_length_m + np.arange(n + 1) * dx  # gnc.py's n + 1 stations
        vx = nu[1] + x * nu[5]
        k = 0.5 * rho * p_h.crossflow_draft_m * p_h.crossflow_cd * dx * frac
        tau[1] -= k * np.sum(np.abs(vx) * vx)
        tau[5] -= k * np.sum(x * np.abs(vx) * vx)
    parts["damping_body"] = tau.copy()
    Av, Aw = A[:3] * vr, A[3:] * w
    tau[:3] += (np.cross(Av, w) + A[:3] * np.cross(w, vr)) * frac
    tau[3:] += (np.cross(Av, vr) + np.cross(Aw, w)) * frac
    Fw, Mw = R @ tau[:3], R @ tau[3:]
    af = ocean.fluid_acceleration(p[0], p[1], p[2], t)
    res = (A[:3] * (R.T @ af) - A[:3] * (R.T @ qa)) * frac
    arm = armature_for(p_h)
    Fw = Fw + R @ res + arm[:3] * qa + mfk * frac * af
    _add_wrench(qf, R, p, Fw, Mw, p)
    return qf, parts


def passive_forces(model: mujoco.MjModel, data: mujoco.MjData, hydro: Hydrodynamics) -> np.ndarray:
    """The (nv,) generalised forces the native kernel would add for this state."""
    out = np.zeros(model.nv)
    for name in hydro.vehicles:
        qf, _ = body_wrench_terms(model, data, hydro, name)
        d = hydro.dof_adr[name]
        out[d : d + 6] += qf
    return out


def python_callback(hydro: Hydrodynamics):
    """A Python ``mjcb_passive`` computing :func:`passive_forces` (slow; for the benchmark)."""

    def cb(m, d):
        if m._address == hydro.model._address:
            d.qfrc_passive[:] += passive_forces(m, d, hydro)

    return cb
