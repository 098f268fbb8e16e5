"""The native hydrodynamics kernel: build, per-model registry and the mjcb_passive callback.

``_kernel.c`` is compiled once with the system C compiler against MuJoCo's headers (it calls no
MuJoCo function, so nothing is linked) and cached by content hash. The callback is
process-global (MuJoCo has one ``mjcb_passive``); it dispatches on the ``mjModel`` pointer,
so each registered model gets only its own forces and unregistered models fall through to
whatever native callback was installed before.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import weakref
from pathlib import Path

import mujoco
import numpy as np

from usvauv_mj.callbacks import SharedInstall
from usvauv_mj.hydro.ocean import OceanSnapshot, _COcean
from usvauv_mj.hydro.params import HullHydro, RigidBodyHydro, WaterParams

__all__ = [
    "CallbackLost",
    "Hydrodynamics",
    "NativeBuildError",
    "callback_installed",
    "callback_is_ours",
    "compile_library",
    "find_compiler",
    "kernel_library",
    "kernel_path",
    "library_path",
    "registered_model_count",
]


class CallbackLost(RuntimeError):
    """``mjcb_passive`` no longer holds the hydrodynamics callback (another library replaced
    or cleared it): stepping on would silently drop buoyancy, damping and added mass."""


_SRC = Path(__file__).with_name("_kernel.c")
_PASSIVE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
_DPTR = ctypes.POINTER(ctypes.c_double)


class _CBody(ctypes.Structure):
    """Mirror of ``HydroBody`` in ``_kernel.c``."""

    _fields_ = [
        ("body_id", ctypes.c_int),
        ("qpos_adr", ctypes.c_int),
        ("dof_adr", ctypes.c_int),
        ("kind", ctypes.c_int),
        ("volume", ctypes.c_double),
        ("height", ctypes.c_double),
        ("r_cob", ctypes.c_double * 3),
        ("added_mass", ctypes.c_double * 6),
        ("armature", ctypes.c_double * 6),
        ("lin_damp", ctypes.c_double * 6),
        ("quad_damp", ctypes.c_double * 6),
        ("n_cols", ctypes.c_int),
        ("cols", _DPTR),
        ("col_area", _DPTR),
        ("col_sec", _DPTR),
        ("sec_height", ctypes.c_double),
        ("col_height", ctypes.c_double),
        ("design_volume", ctypes.c_double),
        ("cf_strips", ctypes.c_int),
        ("cf_length", ctypes.c_double),
        ("cf_draft_cd", ctypes.c_double),
    ]


class _CModel(ctypes.Structure):
    """Mirror of ``HydroModel`` in ``_kernel.c``."""

    _fields_ = [
        ("rho", ctypes.c_double),
        ("n_bodies", ctypes.c_int),
        ("bodies", ctypes.POINTER(_CBody)),
        ("ocean", ctypes.POINTER(_COcean)),
    ]


def _cache_dir() -> Path:
    env = os.environ.get("USVAUV_MJ_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "usvauv_mj"


class NativeBuildError(RuntimeError):
    """The native kernel could not be built: no C compiler, or the compilation failed."""


_NO_COMPILER = (
    "usvauv_mj compiles its native kernels (hydro/_kernel.c, control/_actuators.c) once, "
    "with a C compiler, "
    "and found none ({tried}). Install one - Debian/Ubuntu: apt-get install gcc; "
    "Fedora/RHEL: dnf install gcc; Alpine: apk add gcc musl-dev; macOS: xcode-select "
    "--install - or set CC to a C compiler."
)


def library_path(src: Path, stem: str, link: tuple[Path, ...] = ()) -> Path:
    """Where ``src`` compiled for this MuJoCo version and platform (and linked with the
    static libraries ``link``, whose contents are part of the key) is cached."""
    key = hashlib.sha256(src.read_bytes() + mujoco.__version__.encode() + sys.platform.encode())
    for lib in link:
        key.update(Path(lib).read_bytes())
    return _cache_dir() / f"{stem}_{key.hexdigest()[:16]}.so"


def kernel_path() -> Path:
    """Where the compiled hydrodynamics kernel is cached."""
    return library_path(_SRC, "libusvauv_hydro")


def find_compiler() -> str:
    """The C compiler that builds the kernel: ``$CC``, else ``cc``, ``gcc`` or ``clang``.

    Raises:
        NativeBuildError: none is there (the message says what to install).
    """
    env_cc = os.environ.get("CC")
    if env_cc:
        if shutil.which(shlex.split(env_cc)[0]) is None:
            raise NativeBuildError(_NO_COMPILER.format(tried=f"CC={env_cc} does not exist"))
        return env_cc
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        raise NativeBuildError(_NO_COMPILER.format(tried="looked for $CC, cc, gcc, clang"))
    return cc


_lib_lock = threading.Lock()
_lib: ctypes.CDLL | None = None


def compile_library(src: Path, stem: str, link: tuple[Path, ...] = ()) -> Path:
    """Compiles a C source against MuJoCo's headers into a shared library, cached by content.

    Args:
        src: the C file.
        stem: the library's file-name prefix.
        link: static libraries to link in (their contents are part of the cache key).

    Returns:
        The path of the compiled library (``<cache>/<stem>_<hash>.so``).

    Raises:
        NativeBuildError: no C compiler (the message says what to install), or the
            compilation failed (its output is quoted).
        RuntimeError: no MuJoCo headers.
    """
    include = Path(mujoco.__file__).parent / "include"
    if not (include / "mujoco" / "mjdata.h").exists():
        raise RuntimeError(f"MuJoCo headers not found under {include}")
    out = library_path(src, stem, link)
    if not out.exists():
        cc = find_compiler()
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=out.parent)
        os.close(fd)
        cmd = [*shlex.split(cc), "-O2", "-fPIC", "-shared", f"-I{include}", str(src), "-o",
               tmp, *(str(lib) for lib in link), "-lm"]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as exc:  # CC names a program that cannot run
            os.unlink(tmp)
            raise NativeBuildError(_NO_COMPILER.format(
                tried=f"{cc}: {exc.strerror or exc}")) from None
        if proc.returncode != 0:
            os.unlink(tmp)
            raise NativeBuildError(
                f"compiling {src.name} failed:\n{' '.join(cmd)}\n{proc.stderr}")
        os.replace(tmp, out)  # atomic: parallel test workers never see half a file
    return out


def kernel_library() -> ctypes.CDLL:
    """Compiles (once, cached by content hash) and loads the kernel.

    Raises:
        NativeBuildError: no C compiler (the message says what to install), or the
            compilation failed (its output is quoted).
    """
    global _lib
    with _lib_lock:
        if _lib is not None:
            return _lib
        out = compile_library(_SRC, "libusvauv_hydro")
        lib = ctypes.CDLL(str(out))
        lib.hydro_register.argtypes = [ctypes.c_void_p, ctypes.POINTER(_CModel)]
        lib.hydro_register.restype = ctypes.c_int
        lib.hydro_unregister.argtypes = [ctypes.c_void_p]
        lib.hydro_unregister.restype = ctypes.c_int
        lib.hydro_count.restype = ctypes.c_int
        lib.hydro_set_previous.argtypes = [ctypes.c_void_p]
        lib.hydro_apply.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.POINTER(_CModel)]
        _lib = lib
        return lib


def _passive_fn():
    return ctypes.cast(kernel_library().hydro_passive, _PASSIVE)


_PASSIVE_ADDRESS: list[int] = []
# the last callback object examined and the answer (a strong reference: while it is held
# no other object can take its identity); the bindings hand back the object they were given
_LAST_CHECKED: list = [(None, False)]  # one tuple, replaced whole (threads read it as a pair)


def callback_is_ours() -> bool:
    """True if ``mjcb_passive`` is the native hydrodynamics callback (a cheap check, made
    before every control step: the object the bindings return is compared by identity with
    the last one examined, and examined only when it is another)."""
    cb = mujoco.get_mjcb_passive()
    seen, answer = _LAST_CHECKED[0]
    if cb is seen and cb is not None:
        return answer
    if not isinstance(cb, ctypes._CFuncPtr):
        return False
    if not _PASSIVE_ADDRESS:
        _PASSIVE_ADDRESS.append(ctypes.cast(_passive_fn(), ctypes.c_void_p).value)
    ours = ctypes.cast(cb, ctypes.c_void_p).value == _PASSIVE_ADDRESS[0]
    _LAST_CHECKED[0] = (cb, ours)
    return ours


def registered_model_count() -> int:
    """How many models the native registry holds (for tests and diagnostics)."""
    return kernel_library().hydro_count()


@contextlib.contextmanager
def callback_installed():
    """Installs the native hydro callback as ``mjcb_passive``; restores the previous on exit.

    Models that are not registered fall through to the previous callback when it is native
    (a ctypes function pointer). A previous *Python* callback cannot be chained natively, so
    it is refused rather than silently dropped.

    Raises:
        RuntimeError: another Python-level mjcb_passive is installed.
    """
    fn = _passive_fn()
    previous = mujoco.get_mjcb_passive()
    lib = kernel_library()
    chained = previous is not None and not _same_function(previous, fn)
    if chained:
        if not isinstance(previous, ctypes._CFuncPtr):
            raise RuntimeError(
                f"mjcb_passive already holds a Python callback ({previous!r}); the native "
                "hydro kernel cannot chain it"
            )
        lib.hydro_set_previous(ctypes.cast(previous, ctypes.c_void_p))
    mujoco.set_mjcb_passive(fn)
    try:
        yield fn
    finally:
        mujoco.set_mjcb_passive(previous)
        if chained:
            lib.hydro_set_previous(None)


def _same_function(a, b) -> bool:
    if not (isinstance(a, ctypes._CFuncPtr) and isinstance(b, ctypes._CFuncPtr)):
        return False
    return ctypes.cast(a, ctypes.c_void_p).value == ctypes.cast(b, ctypes.c_void_p).value


_INSTALL = SharedInstall(callback_installed, mujoco.get_mjcb_passive)
"""Reference-counted installation shared by all live :class:`Hydrodynamics` objects."""


def _free_joint_of(model: mujoco.MjModel, body_id: int, name: str) -> tuple[int, int]:
    if model.body_jntnum[body_id] != 1:
        raise ValueError(f"vehicle body {name!r} must have exactly one (free) joint")
    j = model.body_jntadr[body_id]
    if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(f"vehicle body {name!r} must be moved by a free joint")
    if model.body_parentid[body_id] != 0:
        raise ValueError(f"vehicle body {name!r} must be a child of the world body")
    return int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])


def armature_for(params: RigidBodyHydro | HullHydro) -> np.ndarray:
    """The part of the added mass carried implicitly by MuJoCo's ``dof_armature``.

    A free joint's translational dofs are world-aligned, so only a horizontally isotropic
    mass can live there: surge and sway share their mean, heave keeps Z_wdot. Rotational dofs
    are body-aligned, so K_pdot, M_qdot, N_rdot go in exactly. The remainder is applied by the
    kernel from the previous step's acceleration; its loop gain is
    |X_udot - Y_vdot| / 2 / (m + armature) << 1, hence stable.
    """
    a = np.asarray(params.added_mass)
    horiz = 0.5 * (a[0] + a[1])
    return np.array([horiz, horiz, a[2], a[3], a[4], a[5]])


class Hydrodynamics:
    """Hydrodynamic forces for the vehicles of one MuJoCo model, computed natively.

    Creating it validates the parameters, writes the added-mass armature into the model's
    ``dof_armature`` and registers the model with the native callback (installed process-wide
    while any :class:`Hydrodynamics` is alive). :meth:`set_ocean` hands the kernel the water of
    the next control interval. :meth:`close` (or garbage collection) unregisters.

    Args:
        model: the compiled model; it must outlive this object.
        vehicles: body name -> :class:`RigidBodyHydro` or :class:`HullHydro`. Every body with
            a free joint must be listed.
        water: water properties.
        ocean: the initial water (default: still water).

    Raises:
        ValueError: a listed body is missing or not a free floating body, a free body has no
            hydrodynamic parameters, or a mass/volume is not positive.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        vehicles: dict[str, RigidBodyHydro | HullHydro],
        water: WaterParams | None = None,
        ocean: OceanSnapshot | None = None,
    ) -> None:
        self.model = model
        self.water = water or WaterParams()
        self.vehicles = dict(vehicles)
        free_bodies = {
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.jnt_bodyid[j]))
            for j in range(model.njnt)
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
        }
        missing = sorted(n for n in free_bodies if n not in self.vehicles)
        if missing:
            raise ValueError(f"bodies without hydrodynamic parameters: {missing}")
        self._bodies = (_CBody * max(1, len(self.vehicles)))()
        self._keep: list[np.ndarray] = []
        self.body_ids: dict[str, int] = {}
        self.dof_adr: dict[str, int] = {}
        for k, (name, p) in enumerate(self.vehicles.items()):
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if bid < 0:
                raise ValueError(f"no body named {name!r} in the model")
            if not isinstance(p, RigidBodyHydro | HullHydro):
                raise ValueError(f"parameters of {name!r} must be RigidBodyHydro or HullHydro")
            mass = float(model.body_mass[bid])
            if not mass > 0:
                raise ValueError(f"body {name!r} has non-positive mass {mass}")
            qadr, dadr = _free_joint_of(model, bid, name)
            self.body_ids[name] = bid
            self.dof_adr[name] = dadr
            arm = armature_for(p)
            model.dof_armature[dadr : dadr + 6] = arm
            b = self._bodies[k]
            b.body_id, b.qpos_adr, b.dof_adr = bid, qadr, dadr
            b.added_mass[:] = list(p.added_mass)
            b.armature[:] = arm.tolist()
            b.lin_damp[:] = list(p.linear_damping)
            b.quad_damp[:] = list(p.quadratic_damping)
            if isinstance(p, RigidBodyHydro):
                b.kind = 0
                b.volume, b.height = p.volume_m3, p.height_m
                b.r_cob[:] = list(p.r_cob_body_m)
            else:
                b.kind = 1
                cols = np.ascontiguousarray(p.columns_body_m, dtype=np.float64)
                area = np.ascontiguousarray(p.column_area_m2, dtype=np.float64)
                c = np.asarray(p.column_sections, dtype=np.float64)
                a_t = np.asarray(p.column_area_m2)[:, None] * p.section_height_m
                i = np.arange(5)
                sec = np.ascontiguousarray(np.hstack([a_t * c / (i + 1),
                                                      a_t * p.section_height_m * c / (i + 2)]))
                self._keep += [cols, area, sec]
                b.n_cols = len(cols)
                b.cols = cols.ctypes.data_as(_DPTR)
                b.col_area = area.ctypes.data_as(_DPTR)
                b.col_sec = sec.ctypes.data_as(_DPTR)
                b.sec_height, b.col_height = p.section_height_m, p.column_height_m
                b.design_volume = p.design_volume_m3
                has_cf = p.crossflow_length_m > 0 and p.crossflow_draft_m * p.crossflow_cd > 0
                b.cf_strips = p.crossflow_strips if has_cf else 0
                b.cf_length = p.crossflow_length_m
                b.cf_draft_cd = p.crossflow_draft_m * p.crossflow_cd
                b.volume = p.volume_m3
        # MuJoCo folds dof_armature into constants computed at compile time; refresh them.
        mujoco.mj_setConst(model, mujoco.MjData(model))
        self._cmodel = _CModel()
        self._cmodel.rho = self.water.density_kg_m3
        self._cmodel.n_bodies = len(self.vehicles)
        self._cmodel.bodies = ctypes.cast(self._bodies, ctypes.POINTER(_CBody))
        self._cocean = _COcean()
        self._cocean_next = _COcean()  # set_ocean's scratch struct
        self._cmodel.ocean = ctypes.pointer(self._cocean)
        self.set_ocean(ocean or OceanSnapshot())
        lib = kernel_library()
        self._address = model._address
        if lib.hydro_register(self._address, ctypes.byref(self._cmodel)) < 0:
            raise RuntimeError("the native hydro registry is full (256 models)")
        _INSTALL.acquire()
        self._finalizer = weakref.finalize(self, Hydrodynamics._release, lib, self._address)

    @staticmethod
    def _release(lib: ctypes.CDLL, address: int) -> None:
        lib.hydro_unregister(address)
        _INSTALL.release()

    def check_callback(self) -> None:
        """Raises :class:`CallbackLost` if ``mjcb_passive`` is no longer the hydrodynamics
        callback (e.g. another library called ``mujoco.set_mjcb_passive(None)``).

        Raises:
            CallbackLost: with what is installed instead.
        """
        if not callback_is_ours():
            raise CallbackLost(
                f"mjcb_passive is no longer the usvauv-mj hydrodynamics callback (it holds "
                f"{mujoco.get_mjcb_passive()!r}): another library replaced or cleared it, and "
                "the vehicles would move with no buoyancy, damping or added mass. Stop it from "
                "setting mjcb_passive, or have it restore the previous callback when done")

    def __reduce_ex__(self, protocol):
        raise TypeError("Hydrodynamics cannot be copied or pickled: it is registered with the "
                        "native callback by its MuJoCo model's address; build a new one for "
                        "the new model")

    def __deepcopy__(self, memo):
        self.__reduce_ex__(4)

    def set_ocean(self, snapshot: OceanSnapshot) -> None:
        """Hands the kernel the water of the next control interval (call between steps)."""
        if not isinstance(snapshot, OceanSnapshot):
            raise ValueError(f"expected an OceanSnapshot, got {type(snapshot).__name__}")
        # every field into a scratch struct first: a snapshot that fails to convert leaves the
        # kernel's struct and the snapshot it points into as they were
        snapshot.to_c(self._cocean_next)
        ctypes.memmove(ctypes.byref(self._cocean), ctypes.byref(self._cocean_next),
                       ctypes.sizeof(_COcean))
        self.ocean = snapshot  # keeps the arrays alive while the kernel points into them

    def apply(self, data: mujoco.MjData) -> None:
        """Adds this model's hydrodynamic forces to ``data.qfrc_passive`` (no callback)."""
        kernel_library().hydro_apply(self._address, data._address, ctypes.byref(self._cmodel))

    def close(self) -> None:
        """Unregisters the model; the callback is uninstalled when the last one closes."""
        self._finalizer()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive
