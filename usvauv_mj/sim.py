"""A MuJoCo simulation of the USV and its AUVs with native hydrodynamics and an ocean.

:class:`Simulation` owns the model, its data, the hydrodynamics and the sea. Each call to
:meth:`Simulation.advance` refreshes the ocean once (outside the physics callback), then runs
the physics substeps natively and checks the state for divergence.
"""

from __future__ import annotations

import mujoco
import numpy as np

from usvauv_mj.hydro.native import Hydrodynamics
from usvauv_mj.hydro.ocean import OceanProvider, StillWater
from usvauv_mj.hydro.params import BLUEROV2_HEAVY, OTTER_USV, HullHydro, RigidBodyHydro, WaterParams
from usvauv_mj.scene import SceneConfig, build_scene

__all__ = [
    "Simulation",
    "SimulationDiverged",
    "check_state",
    "default_vehicle_params",
    "place_on_surface",
]

# MuJoCo warnings that mean the physics is no longer trustworthy.
_FATAL_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


class SimulationDiverged(RuntimeError):
    """The physics produced NaN/inf or MuJoCo flagged an instability."""


def check_state(model: mujoco.MjModel, data: mujoco.MjData, max_speed_m_s: float = 50.0) -> None:
    """Raises :class:`SimulationDiverged` if the state is not finite, MuJoCo warned, or a
    free body moves faster than ``max_speed_m_s`` (no vehicle here can)."""
    for w in _FATAL_WARNINGS:
        n = data.warning[w].number
        if n:
            raise SimulationDiverged(
                f"MuJoCo warning {mujoco.mjtWarning(w).name} raised {n} time(s) by t = "
                f"{data.time:.3f} s (last info {data.warning[w].lastinfo})"
            )
    if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
        bad = np.flatnonzero(~np.isfinite(np.concatenate([data.qpos, data.qvel])))
        raise SimulationDiverged(f"non-finite state at t = {data.time:.3f} s (indices {bad[:8]})")
    speed = np.abs(data.qvel).max(initial=0.0)
    if speed > max_speed_m_s:
        raise SimulationDiverged(
            f"generalised velocity {speed:.1f} exceeds {max_speed_m_s} at t = {data.time:.3f} s"
        )


def place_on_surface(model: mujoco.MjModel, data: mujoco.MjData, sea: OceanProvider,
                     body: str = "usv") -> None:
    """Puts a floating body at its rest height (``qpos0``) above the local surface."""
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if bid < 0:
        return
    a = int(model.jnt_qposadr[model.body_jntadr[bid]])
    x, y = data.qpos[a], data.qpos[a + 1]
    data.qpos[a + 2] = model.qpos0[a + 2] + sea.elevation_m(float(x), float(y))


def default_vehicle_params(model: mujoco.MjModel) -> dict[str, RigidBodyHydro | HullHydro]:
    """Hydro parameters for every free body of a scene, by its name.

    ``usv`` (or a body of the stand-alone ``usv`` model) is the Otter-like catamaran;
    ``auv<k>`` / ``bluerov2`` are BlueROV2 Heavy. Other free bodies get nothing, so
    :class:`Hydrodynamics` will refuse the model with a clear error.
    """
    out: dict[str, RigidBodyHydro | HullHydro] = {}
    for j in range(model.njnt):
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.jnt_bodyid[j]))
        if name == "usv":
            out[name] = OTTER_USV
        elif name == "bluerov2" or (name.startswith("auv") and name[3:].isdigit()):
            out[name] = BLUEROV2_HEAVY
    return out


class Simulation:
    """The physics of 1 USV + N AUVs in a sea.

    Args:
        scene: what to build (N, initial positions, timestep).
        sea: the ocean provider (default: still water).
        water: water properties.
        model: a pre-built model to use instead of building ``scene``.
    """

    def __init__(
        self,
        scene: SceneConfig | None = None,
        sea: OceanProvider | None = None,
        water: WaterParams | None = None,
        model: mujoco.MjModel | None = None,
    ) -> None:
        self.scene = scene or SceneConfig()
        self.model = model if model is not None else build_scene(self.scene)
        self.data = mujoco.MjData(self.model)
        self.sea = sea if sea is not None else StillWater()
        self.hydro = Hydrodynamics(self.model, default_vehicle_params(self.model), water)
        self.n_auvs = sum(1 for n in self.hydro.vehicles if n.startswith("auv"))
        self.snapshot = None

    @property
    def timestep_s(self) -> float:
        return float(self.model.opt.timestep)

    def reset(self, random: np.random.RandomState | None = None) -> None:
        """Resets the physics to the model's initial pose and the sea to t = 0, with the
        USV (if any) lifted onto the local surface."""
        mujoco.mj_resetData(self.model, self.data)
        self.sea.reset(random if random is not None else np.random.RandomState(0), 0.0)
        self.snapshot = None
        place_on_surface(self.model, self.data, self.sea)
        mujoco.mj_forward(self.model, self.data)

    def substeps(self, duration_s: float) -> int:
        """Physics steps in ``duration_s``; it must be an integer multiple of the timestep."""
        n = duration_s / self.timestep_s
        if n < 1 or abs(n - round(n)) > 1e-6:
            raise ValueError(
                f"duration {duration_s} s is not a positive integer multiple of the physics "
                f"timestep {self.timestep_s} s"
            )
        return int(round(n))

    def refresh_ocean(self, duration_s: float) -> None:
        """Advances the sea over the next ``duration_s`` and hands the kernel its snapshot."""
        self.snapshot = self.sea.advance(float(self.data.time), duration_s)
        self.hydro.set_ocean(self.snapshot)

    def advance(self, duration_s: float, ctrl: np.ndarray | None = None,
                refresh_ocean: bool = True, controller=None) -> None:
        """Runs the physics for ``duration_s``.

        Args:
            duration_s: simulated time (s), a whole number of physics steps.
            ctrl: constant controls for the whole interval (ignored with a controller).
            refresh_ocean: advance the sea and hand the kernel its new snapshot first.
            controller: an object with ``config.dt_s`` and ``tick(data)`` (the
                :class:`~usvauv_mj.control.autopilot.Autopilot`), run every ``dt_s``.

        Raises:
            ValueError: the durations are not whole numbers of physics steps / ticks.
            SimulationDiverged: the state became invalid.
            CallbackLost: ``mjcb_passive`` is no longer the hydrodynamics callback.
        """
        n = self.substeps(duration_s)
        self.hydro.check_callback()
        if ctrl is not None:
            self.data.ctrl[:] = ctrl
        if refresh_ocean:
            self.refresh_ocean(duration_s)
        m, d = self.model, self.data
        if controller is None:
            mujoco.mj_step(m, d, nstep=n)
        else:
            k = self.substeps(controller.config.dt_s)
            if n % k:
                raise ValueError(
                    f"the control tick {controller.config.dt_s} s does not divide {duration_s} s"
                )
            for _ in range(n // k):
                controller.tick(d)
                mujoco.mj_step(m, d, nstep=k)
        check_state(m, d)

    def __reduce_ex__(self, protocol):
        raise TypeError("a Simulation cannot be copied or pickled: its hydrodynamics are bound "
                        "to this process's MuJoCo model; build a new one")

    def __deepcopy__(self, memo):
        self.__reduce_ex__(4)

    def close(self) -> None:
        self.hydro.close()
