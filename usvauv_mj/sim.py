"""The stepping core: one MuJoCo simulation of the USV and its AUVs in a sea.

:class:`Simulation` owns the model and its data, the native hydrodynamics, the ocean refresh,
the autopilots' tick loop (one native call per control step:
:mod:`usvauv_mj.control.native_step`), the AUVs' energy meter and the rollback of a diverged
step. Every caller that steps the vehicles goes through it: the suite's ``Physics.step``
delegates to :meth:`Simulation.step_control`, the demos and benchmarks call
:meth:`Simulation.advance`.
Physics-rate consumers (a logger) register an observer (:meth:`Simulation.add_observer`)
that runs after every autopilot tick; nothing patches a method at run time.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import mujoco
import numpy as np

from usvauv_mj.control.actuator_dynamics import NativeActuators
from usvauv_mj.control.autopilot import Autopilot, AutopilotConfig
from usvauv_mj.control.native_step import NativeControlStep, NativeStepUnavailable, unavailable
from usvauv_mj.control.thrusters import AuvPowerConfig, accumulate_auv_energy_j
from usvauv_mj.hydro.native import Hydrodynamics
from usvauv_mj.hydro.ocean import OceanProvider, StillWater
from usvauv_mj.hydro.params import BLUEROV2_HEAVY, OTTER_USV, HullHydro, RigidBodyHydro, WaterParams
from usvauv_mj.scene import SceneConfig, SceneIndex, build_scene

__all__ = [
    "Simulation",
    "Observer",
    "SimulationDiverged",
    "MAX_SPEED_M_S",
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


#: The generalised speed above which :func:`check_state` declares a divergence (no vehicle
#: here comes near it: the USV cruises at 2 m/s, the AUVs at 0.8 m/s).
MAX_SPEED_M_S = 50.0


def check_state(model: mujoco.MjModel, data: mujoco.MjData,
                max_speed_m_s: float = MAX_SPEED_M_S) -> None:
    """Raises :class:`SimulationDiverged` if the state is not finite, MuJoCo warned, or a
    free body moves faster than ``max_speed_m_s`` (no vehicle here can). The native control
    step runs the same test natively (``stepper_check`` in ``control/_stepper.c``) and calls
    this for the message only when it fails."""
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


#: A physics-rate observer: called with the simulation after every autopilot tick (the
#: thrust commands of the tick are written, the physics of the tick not yet stepped).
Observer = Callable[["Simulation"], None]


def _scene_index(model: mujoco.MjModel, n_auvs: int) -> SceneIndex | None:
    try:
        return SceneIndex.from_model(model, n_auvs)
    except ValueError:
        return None


class Simulation:
    """The physics of 1 USV + N AUVs in a sea.

    Args:
        scene: what to build (N, initial positions, timestep).
        sea: the ocean provider (default: still water).
        water: water properties.
        model: a pre-built model to use instead of building ``scene``.
        data: the model's data to step (default: a new ``MjData``); the suite hands in the
            data of its dm_control ``Physics``.
        power: thruster power model and hotel load of the energy meter.
    """

    def __init__(
        self,
        scene: SceneConfig | None = None,
        sea: OceanProvider | None = None,
        water: WaterParams | None = None,
        model: mujoco.MjModel | None = None,
        data: mujoco.MjData | None = None,
        power: AuvPowerConfig | None = None,
    ) -> None:
        self.scene = scene or SceneConfig()
        self.model = model if model is not None else build_scene(self.scene)
        self.data = data if data is not None else mujoco.MjData(self.model)
        self.sea = sea if sea is not None else StillWater()
        self.hydro = Hydrodynamics(self.model, default_vehicle_params(self.model), water)
        self.actuators = NativeActuators(self.model)
        """The thrusters' native dynamics (T200 eq. 19, Otter n|n|; ``mjcb_act_dyn`` /
        ``mjcb_act_gain``), held as long as the simulation: they are actuators, not
        hydrodynamics, so the core owns them beside the hydro, not inside it."""
        self.n_auvs = sum(1 for n in self.hydro.vehicles if n.startswith("auv"))
        self.index: SceneIndex | None = _scene_index(self.model, self.n_auvs)
        """The vehicles' ids (None for a model not built by :func:`build_scene`, e.g. one
        vehicle's own ``scene.xml``)."""
        self.power = power if power is not None else AuvPowerConfig()
        self.snapshot = None
        self.autopilot: Autopilot | None = None
        self.energy_j = np.zeros(self.n_auvs)
        """Electrical energy of each AUV since the last :meth:`reset_energy` (J)."""
        self.failure: str | None = None
        """Why the last :meth:`step_control` was rolled back (None: it was not)."""
        self._observers: list[Observer] = []
        self._native: NativeControlStep | None = None
        self.profile: dict[str, float] | None = None
        """If a dict, :meth:`step_control` adds the seconds it spends refreshing the ocean
        (``fields``) and stepping the vehicles (``physics``: autopilots, MuJoCo with the
        native hydrodynamics, energy meter) to it; ``usvauv-mj bench env`` reads it."""

    @property
    def timestep_s(self) -> float:
        return float(self.model.opt.timestep)

    # -- set-up --------------------------------------------------------------------------
    def attach_autopilot(self, config: AutopilotConfig | None = None) -> Autopilot:
        """Builds the autopilots of every vehicle on the scene index and returns them.

        Raises:
            ValueError: the model is not a USV + AUV scene.
        """
        if self.index is None:
            raise ValueError("the model has no 'usv' body: autopilots need a built scene")
        self.autopilot = Autopilot(self.model, self.n_auvs, config, index=self.index)
        return self.autopilot

    def add_observer(self, observer: Observer) -> Observer:
        """Calls ``observer(self)`` after every autopilot tick until :meth:`remove_observer`.

        Observers must only read: the trajectory with and without them is the same.
        """
        if not callable(observer):
            raise ValueError(f"observer = {observer!r}; expected a callable")
        self._observers.append(observer)
        return observer

    def remove_observer(self, observer: Observer) -> None:
        """Stops calling ``observer`` (no error if it is not registered)."""
        if observer in self._observers:
            self._observers.remove(observer)

    def reset(self, random: np.random.RandomState | None = None) -> None:
        """Resets the physics to the model's initial pose and the sea to t = 0, with the
        USV (if any) lifted onto the local surface."""
        mujoco.mj_resetData(self.model, self.data)
        self.sea.reset(random if random is not None else np.random.RandomState(0), 0.0)
        self.snapshot = None
        self.failure = None
        self.reset_energy()
        place_on_surface(self.model, self.data, self.sea)
        mujoco.mj_forward(self.model, self.data)

    def reset_energy(self) -> None:
        """Zeroes the energy meter."""
        self.energy_j[:] = 0.0

    # -- stepping ------------------------------------------------------------------------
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

    def step_control(self, nstep: int, refresh_ocean: bool = True,
                     native: bool | None = None) -> str | None:
        """One control interval of ``nstep`` physics steps with the attached autopilots.

        Refreshes the ocean over the interval (once, outside the callback), then per tick:
        the autopilots write the thrust commands, the observers run, the physics steps, and
        the energy meter integrates every AUV's electrical power over the tick. A state that
        diverges is rolled back to the start of the interval (so that observations stay
        finite) and the reason is returned and kept in :attr:`failure`.

        The ticks and the state check run in one native call
        (:class:`~usvauv_mj.control.native_step.NativeControlStep`: the same kernels, bit for
        bit the same result) unless an observer is registered or a Python MuJoCo callback is
        set; then, or with ``native=False``, they run in the per-tick Python loop, which is
        the native call's test oracle.

        Without autopilots this is ``mj_step`` (no ocean refresh, no meter).

        Args:
            nstep: physics steps, a whole number of autopilot ticks.
            refresh_ocean: advance the sea over the interval first.
            native: ``None`` (default): native where it can run; ``False``: the per-tick
                Python loop; ``True``: native, or an error saying why it cannot run.

        Raises:
            ValueError: ``nstep`` is not a whole number of autopilot ticks, ``native`` is
                not None/True/False, or ``native=True`` while an observer is registered.
            CallbackLost: ``mjcb_passive`` is no longer the hydrodynamics callback.
            NativeStepUnavailable: ``native=True`` and the native step cannot run here.
            mujoco.FatalError: MuJoCo raised an error in a physics step.
        """
        m, d = self.model, self.data
        self.hydro.check_callback()  # never step without the hydrodynamics
        ap = self.autopilot
        if ap is None:
            mujoco.mj_step(m, d, nstep)
            return None
        k = int(round(ap.config.dt_s / m.opt.timestep))
        if k < 1 or nstep % k:
            raise ValueError(f"{nstep} physics steps are not a whole number of {k}-step ticks")
        if not (native is None or isinstance(native, bool)):
            raise ValueError(f"native = {native!r}; expected None, True or False")
        if native and self._observers:
            raise ValueError("native=True with observers registered: observers are Python "
                             "and run per tick; remove them or pass native=None/False")
        use_native = native is not False and not self._observers
        if use_native:
            why = unavailable()
            if why is not None:
                if native:
                    raise NativeStepUnavailable(why)
                use_native = False
        prof = self.profile
        if refresh_ocean:
            t0 = time.perf_counter() if prof is not None else 0.0
            self.refresh_ocean(nstep * float(m.opt.timestep))
            if prof is not None:
                t1 = time.perf_counter()
                prof["fields"] = prof.get("fields", 0.0) + (t1 - t0)
        t0 = time.perf_counter() if prof is not None else 0.0
        qpos, qvel, act, t = d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time
        dt_tick = k * m.opt.timestep
        observers, power, act_ids, energy = self._observers, self.power, ap.auv_act, self.energy_j
        try:
            if use_native:
                step = self._native
                if step is None or not step.bound_to(m, d, ap, power):
                    step = self._native = NativeControlStep(m, d, ap, power, MAX_SPEED_M_S)
                if not step.run(nstep // k, k, dt_tick, energy):
                    check_state(m, d)  # fails: raises with the message
            else:
                for _ in range(nstep // k):
                    ap.tick(d)
                    for obs in observers:
                        obs(self)
                    mujoco.mj_step(m, d, k)
                    accumulate_auv_energy_j(d.actuator_force, act_ids, power, dt_tick, energy)
                check_state(m, d)
        except SimulationDiverged as exc:
            self.failure = f"simulation diverged: {exc}"
            d.qpos[:], d.qvel[:], d.act[:], d.time = qpos, qvel, act, t
            mujoco.mj_forward(m, d)
            return self.failure
        finally:
            if prof is not None:
                prof["physics"] = prof.get("physics", 0.0) + (time.perf_counter() - t0)
        return None

    def __reduce_ex__(self, protocol):
        raise TypeError("a Simulation cannot be copied or pickled: its hydrodynamics are bound "
                        "to this process's MuJoCo model; build a new one")

    def __deepcopy__(self, memo):
        self.__reduce_ex__(4)

    def close(self) -> None:
        """Releases the hydrodynamics and the actuator callbacks (the previous callbacks are
        restored when the last owner closes)."""
        self._native = None
        self.hydro.close()
        self.actuators.close()
