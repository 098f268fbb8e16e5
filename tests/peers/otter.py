"""Independent NumPy transcription of Fossen's Otter USV model, the peer of our USV.

Source: T. I. Fossen, PythonVehicleSimulator, ``src/python_vehicle_simulator/vehicles/otter.py``
(last changed in commit 61a8f41a, 2024-03-11; read at repository state c717e073, 2025-05-13)
and ``lib/gnc.py`` (``Smtrx``, ``Hmtrx``, ``m2c``, ``crossFlowDrag``, ``Hoerner``, ``Rzyx``,
``Tzyx``; commit 445c588c, 2022-05-09). Equations and numbers transcribed, no code copied;
Fossen (2021), Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., ch. 3-6.

Without payload (mp = 0, the comparison of issue 19). Frames as in the source: NED, body FRD,
origin CO midships on the still waterline. The state is (eta (6), nu (6), n (2)): position and
zyx Euler angles, body velocities, propeller shaft speeds (rad/s, port first). The ODE is
integrated with classical RK4 (the source itself steps it with forward Euler).
"""

from __future__ import annotations

import numpy as np

__all__ = ["Otter"]

_HOERNER_X = np.array([0.0109, 0.1766, 0.3530, 0.4519, 0.4728, 0.4929, 0.4933, 0.5585, 0.6464,
                       0.8336, 0.9880, 1.3081, 1.6392, 1.8600, 2.3129, 2.6000, 3.0088, 3.4508,
                       3.7379, 4.0031])
_HOERNER_CD = np.array([1.9661, 1.9657, 1.8976, 1.7872, 1.5837, 1.2786, 1.2108, 1.0836, 0.9986,
                        0.8796, 0.8284, 0.7599, 0.6914, 0.6571, 0.6307, 0.5962, 0.5868, 0.5859,
                        0.5599, 0.5593])


def skew(a):
    """S(a) with S(a) b = a x b (gnc.py Smtrx)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def transfer(r):
    """H(r) = [[I, S(r)^T], [0, I]] (gnc.py Hmtrx)."""
    h = np.eye(6)
    h[:3, 3:] = skew(r).T
    return h


def coriolis(M, nu):
    """C(nu) of a 6 x 6 mass matrix (gnc.py m2c, Fossen 2021 eq. 3.46)."""
    M = 0.5 * (M + M.T)
    a = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    b = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -skew(a)
    C[3:, :3] = -skew(a)
    C[3:, 3:] = -skew(b)
    return C


def rzyx(phi, theta, psi):
    cf, sf, ct, st, cp, sp = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                     [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                     [-st, ct * sf, ct * cf]])


def tzyx(phi, theta):
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return np.array([[1.0, sf * st / ct, cf * st / ct], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


class Otter:
    """Fossen's Otter (no payload), integrated with RK4."""

    g = 9.81
    rho = 1025.0
    rho_crossflow = 1026.0  # gnc.py crossFlowDrag uses its own density
    m = 55.0
    L, B, B_pont, y_pont = 2.0, 1.08, 0.25, 0.395
    Cw, Cb = 0.75, 0.4
    T_n = 0.1
    k_pos, k_neg = 0.02216 / 2, 0.01289 / 2

    def __init__(self) -> None:
        m, g, rho = self.m, self.g, self.rho
        rg = np.array([0.2, 0.0, -0.2])
        self.rg = rg
        self.S_rg = skew(rg)
        self.H_rg = transfer(rg)
        nabla = m / rho
        self.nabla = nabla
        self.T = nabla / (2 * self.Cb * self.B_pont * self.L)
        Ig_cg = m * np.diag([(0.4 * self.B) ** 2, (0.25 * self.L) ** 2, (0.25 * self.L) ** 2])
        self.Ig = Ig_cg - m * self.S_rg @ self.S_rg
        M0 = np.zeros((6, 6))
        M0[:3, :3] = m * np.eye(3)
        M0[3:, 3:] = self.Ig
        MRB = self.H_rg.T @ M0 @ self.H_rg
        self.MA = np.diag([0.1 * m, 1.5 * m, 1.0 * m, 0.2 * self.Ig[0, 0], 0.8 * self.Ig[1, 1],
                           1.7 * self.Ig[2, 2]])
        self.M = MRB + self.MA
        self.Minv = np.linalg.inv(self.M)
        Aw = self.Cw * self.L * self.B_pont
        I_T = (2 / 12 * self.L * self.B_pont**3
               * (6 * self.Cw**3 / ((1 + self.Cw) * (1 + 2 * self.Cw))) + 2 * Aw * self.y_pont**2)
        I_L = 0.8 * 2 / 12 * self.B_pont * self.L**3
        KB = (5 * self.T / 2 - 0.5 * nabla / (self.L * self.B_pont)) / 3
        KG = self.T - rg[2]
        self.G33 = rho * g * 2 * Aw
        self.G44 = rho * g * nabla * (KB + I_T / nabla - KG)
        self.G55 = rho * g * nabla * (KB + I_L / nabla - KG)
        H = transfer(np.array([-0.2, 0.0, 0.0]))  # LCF = -0.2
        self.G = H.T @ np.diag([0, 0, self.G33, self.G44, self.G55, 0]) @ H
        w3 = np.sqrt(self.G33 / self.M[2, 2])
        w4 = np.sqrt(self.G44 / self.M[3, 3])
        w5 = np.sqrt(self.G55 / self.M[4, 4])
        u_max = 6 * 0.5144
        self.D = np.diag([24.4 * g / u_max, self.M[1, 1] / 1.0, 2 * 0.3 * w3 * self.M[2, 2],
                          2 * 0.2 * w4 * self.M[3, 3], 2 * 0.4 * w5 * self.M[4, 4],
                          self.M[5, 5] / 1.0])
        self.n_max = np.sqrt(0.5 * 24.4 * g / self.k_pos)
        self.n_min = -np.sqrt(0.5 * 13.6 * g / self.k_neg)
        self.cd_2d = float(np.interp(self.B_pont / (2 * self.T), _HOERNER_X, _HOERNER_CD))

    def thrust(self, n):
        """Propeller thrusts (N) of shaft speeds n (rad/s), saturated at the limits."""
        n = np.clip(n, self.n_min, self.n_max)
        return np.where(n > 0, self.k_pos, self.k_neg) * n * np.abs(n)

    def shaft_speed(self, thrust_n):
        """Steady shaft speed (rad/s) giving ``thrust_n`` (N)."""
        t = np.asarray(thrust_n, dtype=float)
        return np.sign(t) * np.sqrt(np.abs(t) / np.where(t > 0, self.k_pos, self.k_neg))

    def crossflow(self, nu):
        """gnc.py crossFlowDrag: 21 nodes x = -L/2 .. L/2, each weighted by dx = L/20."""
        dx = self.L / 20
        x = -self.L / 2 + dx * np.arange(21)
        ucf = np.abs(nu[1] + x * nu[5]) * (nu[1] + x * nu[5])
        k = 0.5 * self.rho_crossflow * self.T * self.cd_2d * dx
        out = np.zeros(6)
        out[1] = -k * ucf.sum()
        out[5] = -k * (x * ucf).sum()
        return out

    def derivative(self, eta, nu, n, n_cmd):
        """Time derivatives of (eta, nu, n) (otter.py dynamics, no current, no payload)."""
        CRB0 = np.zeros((6, 6))
        CRB0[:3, :3] = self.m * skew(nu[3:])
        CRB0[3:, 3:] = -skew(self.Ig @ nu[3:])
        C = self.H_rg.T @ CRB0 @ self.H_rg + coriolis(self.MA, nu)
        f = self.thrust(n)
        tau = np.array([f[0] + f[1], 0, 0, 0, 0, self.y_pont * f[0] - self.y_pont * f[1]])
        damp = -self.D @ nu
        damp[5] -= 10 * self.D[5, 5] * abs(nu[5]) * nu[5]
        nu_dot = self.Minv @ (tau + damp + self.crossflow(nu) - C @ nu - self.G @ eta)
        eta_dot = np.concatenate([rzyx(*eta[3:]) @ nu[:3], tzyx(eta[3], eta[4]) @ nu[3:]])
        n_dot = (np.asarray(n_cmd, dtype=float) - n) / self.T_n
        return eta_dot, nu_dot, n_dot

    def simulate(self, n_cmd, duration_s, dt_s=0.01, eta0=None, nu0=None, n0=None):
        """RK4 from (eta0, nu0, n0) under constant shaft-speed commands.

        Returns:
            (t (k,), eta (k, 6), nu (k, 6)) sampled every step, starting at t = 0.
        """
        eta = np.zeros(6) if eta0 is None else np.asarray(eta0, dtype=float).copy()
        nu = np.zeros(6) if nu0 is None else np.asarray(nu0, dtype=float).copy()
        n = np.zeros(2) if n0 is None else np.asarray(n0, dtype=float).copy()
        steps = int(round(duration_s / dt_s))
        ts, etas, nus = [0.0], [eta.copy()], [nu.copy()]
        h = dt_s
        def shifted(state, slope, c):
            return tuple(x + c * h * dx for x, dx in zip(state, slope, strict=True))

        for k in range(steps):
            y = (eta, nu, n)
            k1 = self.derivative(*y, n_cmd)
            k2 = self.derivative(*shifted(y, k1, 0.5), n_cmd)
            k3 = self.derivative(*shifted(y, k2, 0.5), n_cmd)
            k4 = self.derivative(*shifted(y, k3, 1.0), n_cmd)
            eta, nu, n = (x + h / 6 * (a + 2 * b + 2 * c + d)
                          for x, a, b, c, d in zip(y, k1, k2, k3, k4, strict=True))
            ts.append((k + 1) * h)
            etas.append(eta.copy())
            nus.append(nu.copy())
        return np.array(ts), np.array(etas), np.array(nus)
