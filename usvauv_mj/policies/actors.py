"""The actor format: a trained actor (TD3, DDPG or SAC from ``training/``) run in NumPy,
without torch, and its ``.npz`` file.

The training scripts export only the actor's weights to a small ``.npz``: one array pair
``W{i}`` (n_agents, in, out) and ``b{i}`` (n_agents, out) per layer, ReLU between layers,
and a JSON ``meta`` string (algorithm, n_agents, obs_dim, sea, planner, head). The head is
``"tanh"`` (deterministic actor: ``a = tanh(x)``) or ``"tanh_gaussian"`` (SAC: the last layer
gives ``[mean, log_std]`` and the deterministic action is ``tanh(mean)``).

An actor with one member (``n_agents`` = 1 in its file, meta ``shared``) is a *shared* policy:
the same weights act for every AUV, for any team size. Its meta also names the observation it
reads (``observation``: ``state`` or ``team``, :mod:`usvauv_mj.suite.observations`) and the frame
of its heading (``action_frame``: ``absolute`` = eq. 22, ``target`` = relative to the target's
bearing, :func:`usvauv_mj.suite.actions.from_target_frame`);
:class:`usvauv_mj.policies.resolve.ActorPolicy` applies both.

This module knows no task: the learned USV planner (:mod:`usvauv_mj.planning.usv_agent`) and
the AUV policies (:mod:`usvauv_mj.policies.resolve`) both read their actors with it.

Example::

    actor = load_actor("usvauv_mj/assets/td3_n2_extreme_fim.npz")
    policy = ActorPolicy(actor)    # usvauv_mj.policies.resolve
    action = policy(time_step)     # (N, 2) eq. 22 actions in [-1, 1]
"""

from __future__ import annotations

import json
import math
import os
import zipfile

import numpy as np

__all__ = ["NumpyActor", "load_actor", "save_actor", "check_actor_headers",
           "MAX_ACTOR_PARAMETERS", "MAX_META_CHARS"]

MAX_ACTOR_PARAMETERS = 2**25
"""Most numbers (weights and biases, all layers) an actor file may declare: 33.5 M, 268 MB
as float64 (the shipped actors hold ~40 k). Checked from the arrays' headers before any is
read, so a small file declaring a huge layer (a "zip bomb") is refused, not allocated."""
MAX_META_CHARS = 2**20
"""Longest ``meta`` JSON string of an actor file (characters; the shipped ones are < 1 k)."""


class NumpyActor:
    """Independent per-agent MLP actors evaluated with batched NumPy matmuls.

    Args:
        weights: per layer ``(W, b)`` with W (n_agents, in, out) and b (n_agents, out).
        head: ``"tanh"`` or ``"tanh_gaussian"`` (see the module docstring).
        meta: free-form description kept with the weights.

    Raises:
        ValueError: no layers, inconsistent layer shapes, non-finite weights or an unknown
            head.
    """

    def __init__(self, weights: list[tuple[np.ndarray, np.ndarray]], head: str = "tanh",
                 meta: dict | None = None) -> None:
        if head not in ("tanh", "tanh_gaussian"):
            raise ValueError(f"head = {head!r}; expected 'tanh' or 'tanh_gaussian'")
        self.weights = [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in weights]
        if not self.weights or self.weights[0][0].ndim != 3:
            raise ValueError("an actor needs at least one layer W (n_agents, in, out)")
        n = self.weights[0][0].shape[0]
        for i, (w, b) in enumerate(self.weights):
            if w.ndim != 3 or w.shape[0] != n or b.shape != (n, w.shape[2]):
                raise ValueError(f"layer {i}: W {w.shape}, b {b.shape} for {n} agents")
            if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
                raise ValueError(f"layer {i} has non-finite (NaN or inf) weights")
            if i and w.shape[1] != self.weights[i - 1][0].shape[2]:
                raise ValueError(f"layer {i} takes {w.shape[1]} inputs, previous gives "
                                 f"{self.weights[i - 1][0].shape[2]}")
        self.head = head
        self.meta = dict(meta or {})
        self.n_agents = n
        self.shared = n == 1 and bool(self.meta.get("shared", False))
        """One set of weights for every AUV (any number of rows)."""
        self.observation = self.meta.get("observation", "state")
        """The observation key it reads (``state`` or ``team``)."""
        self.action_frame = self.meta.get("action_frame", "absolute")
        """``absolute`` (eq. 22) or ``target`` (heading relative to the target's bearing)."""
        if self.observation not in ("state", "team"):
            raise ValueError(f"meta observation = {self.observation!r}; expected 'state' or "
                             "'team'")
        if self.action_frame not in ("absolute", "target"):
            raise ValueError(f"meta action_frame = {self.action_frame!r}; expected 'absolute' "
                             "or 'target'")
        self.obs_dim = self.weights[0][0].shape[1]
        self.action_dim = self.weights[-1][0].shape[2] // (2 if head == "tanh_gaussian" else 1)

    def raw(self, state: np.ndarray) -> np.ndarray:
        """The last layer's output (n_agents, out) for ``state`` (n_agents, obs_dim)."""
        x = np.asarray(state, np.float64)
        shared = self.shared
        if x.ndim != 2 or x.shape[1] != self.obs_dim or (
                not shared and x.shape[0] != self.n_agents):
            rows = "N" if shared else self.n_agents
            raise ValueError(f"state has shape {x.shape}; expected ({rows}, {self.obs_dim})")
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(self.weights):
            x = (x @ w[0] + b[0]) if shared else (np.einsum("ni,nio->no", x, w) + b)
            if i < last:
                x = np.maximum(x, 0.0)
        return x

    def __call__(self, state: np.ndarray) -> np.ndarray:
        """Deterministic actions (n_agents, action_dim) in [-1, 1]."""
        out = self.raw(state)
        return np.tanh(out[:, : self.action_dim])

    def sample(self, state: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A stochastic action of a ``tanh_gaussian`` head (SAC exploration)."""
        out = self.raw(state)
        if self.head != "tanh_gaussian":
            raise ValueError("sample() needs a tanh_gaussian head")
        mean, log_std = out[:, : self.action_dim], out[:, self.action_dim :]
        std = np.exp(np.clip(log_std, -5.0, 2.0))
        return np.tanh(mean + std * rng.standard_normal(mean.shape))


def save_actor(path: str, actor: NumpyActor) -> None:
    """Writes ``actor`` to ``path`` (``.npz``) atomically."""
    arrays = {}
    for i, (w, b) in enumerate(actor.weights):
        arrays[f"W{i}"] = w.astype(np.float32)
        arrays[f"b{i}"] = b.astype(np.float32)
    meta = dict(actor.meta, head=actor.head, n_layers=len(actor.weights))
    arrays["meta"] = np.array(json.dumps(meta))
    from usvauv_mj.safeio import atomic_write

    with atomic_write(path) as f:  # a failed write leaves the old file and no temporary
        np.savez_compressed(f, **arrays)


def _npy_header(f) -> tuple[tuple, np.dtype]:
    """(shape, dtype) of the ``.npy`` stream ``f`` from its header (the array is not read)."""
    fmt = np.lib.format
    version = fmt.read_magic(f)
    if version == (1, 0):
        shape, _, dtype = fmt.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, _, dtype = fmt.read_array_header_2_0(f)
    else:
        raise ValueError(f"npy format version {version}; expected 1.0 or 2.0")
    return tuple(shape), dtype


def check_actor_headers(path: str) -> dict[str, tuple]:
    """Reads the header of every array of an actor ``.npz`` without reading the arrays, and
    refuses absurd declarations before anything is allocated.

    Returns:
        ``{name: shape}`` of the arrays (``W0``, ``b0``, ..., ``meta``).

    Raises:
        ValueError: an array that is not float (weights) or a string (``meta``), more than
            :data:`MAX_ACTOR_PARAMETERS` numbers in all, a ``meta`` longer than
            :data:`MAX_META_CHARS`, or not a zip of ``.npy`` arrays.
    """
    shapes, total = {}, 0
    with zipfile.ZipFile(path) as z:
        for info in z.infolist():
            if not info.filename.endswith(".npy"):
                continue
            name = info.filename[:-4]
            with z.open(info) as f:
                shape, dtype = _npy_header(f)
            if any((not isinstance(d, int)) or d < 0 for d in shape):
                raise ValueError(f"array {name!r} declares the shape {shape}")
            count = math.prod(shape)
            if name == "meta":
                if dtype.kind != "U" or shape != () or dtype.itemsize > 4 * MAX_META_CHARS:
                    raise ValueError(f"'meta' is {dtype} {shape}; expected one JSON string of "
                                     f"at most {MAX_META_CHARS} characters")
            elif dtype.kind != "f" or dtype.itemsize > 8:
                raise ValueError(f"array {name!r} has dtype {dtype}; expected float32 or "
                                 "float64 weights")
            else:
                total += count
                if total > MAX_ACTOR_PARAMETERS:
                    raise ValueError(f"array {name!r} {shape} brings the actor to {total:.3g} "
                                     f"numbers; an actor holds at most "
                                     f"{MAX_ACTOR_PARAMETERS:.3g} (refused before reading)")
            shapes[name] = shape
    return shapes


def load_actor(path: str) -> NumpyActor:
    """Loads an exported actor: ``load_actor(path)(state (N, D)) -> actions (N, 2)``.

    Raises:
        FileNotFoundError: no such file.
        ValueError: the file is not an exported actor, or its weights are unusable (the
            message names the file).
    """
    if os.path.isdir(path):
        raise IsADirectoryError(f"{path} is a folder, not an actor file (.npz)")
    try:
        shapes = check_actor_headers(path)  # sizes and types first, from the headers
        with np.load(path, allow_pickle=False) as z:  # no pickle: the file cannot run code
            if "meta" not in z:
                raise ValueError("no 'meta' entry")
            meta = json.loads(str(z["meta"]))
            if not isinstance(meta, dict):
                raise ValueError("'meta' is not a JSON object")
            n_layers = meta.get("n_layers")
            if isinstance(n_layers, bool) or not isinstance(n_layers, int) or not (
                    1 <= n_layers <= 64):
                raise ValueError(f"meta n_layers = {n_layers!r}; expected 1..64")
            for i in range(n_layers):
                w, b = shapes.get(f"W{i}"), shapes.get(f"b{i}")
                if w is None or b is None:
                    raise ValueError(f"no W{i} / b{i} (meta n_layers = {n_layers})")
                if len(w) != 3 or len(b) != 2:
                    raise ValueError(f"layer {i}: W {w}, b {b}; expected W (n_agents, in, "
                                     "out) and b (n_agents, out)")
            weights = [(z[f"W{i}"], z[f"b{i}"]) for i in range(n_layers)]
        return NumpyActor(weights, head=meta.get("head", "tanh"), meta=meta)
    except FileNotFoundError:
        raise
    except RecursionError:
        raise ValueError(f"{path} is not a usable exported actor: its meta is nested too "
                         "deep") from None
    except (ValueError, KeyError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path} is not a usable exported actor: {exc}") from None
