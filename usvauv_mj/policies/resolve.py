"""One resolver of a policy name to a policy: ``--policy`` of ``usvauv-mj run``, ``render``,
``evaluate``, Table V and the AUVs under a learned USV.

A policy is a callable ``policy(time_step) -> action (N, 2)`` in [-1, 1], with ``reset()``.
:func:`resolve_policy` turns a name of :data:`POLICY_NAMES` or an actor file into one:
``greedy`` and ``random`` are the scripted policies (:mod:`usvauv_mj.policies.scripted`);
``auto`` and ``td3`` the shipped actor that the manifest (:mod:`usvauv_mj.policies.manifest`)
lists for the team size; a path an actor file (:mod:`usvauv_mj.policies.actors`), checked
against the task's observation before anything runs. The shipped USV actors of the learned USV
planners are named in the same manifest and read by the planner
(:func:`usvauv_mj.planning.usv_agent.load_usv_actor`).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from usvauv_mj.policies.actors import NumpyActor, load_actor
from usvauv_mj.policies.scripted import make_policy

__all__ = ["POLICY_NAMES", "Policy", "ActorPolicy", "load_policy", "resolve_policy",
           "frozen_auv_policy"]

POLICY_NAMES = ("auto", "td3", "greedy", "random")
"""Named policies: ``auto`` is the shipped actor for the run's N
(``usvauv_mj/assets/policies.json``, whatever the planner and the sea), else ``greedy``, and
says so; ``td3`` is the shipped actor (an error if none); anything else is a path to an actor
checkpoint."""

Policy = Callable[[object], np.ndarray]


class ActorPolicy:
    """``policy(time_step) -> (N, 2)`` eq. 22 actions from an actor: reads the observation
    the actor was trained on and turns a target-frame heading into an absolute one."""

    def __init__(self, actor: NumpyActor) -> None:
        self.actor = actor

    def reset(self) -> None:
        pass

    def actor_action(self, observation: dict) -> np.ndarray:
        """The actor's own action (its frame) for a task observation dict."""
        return self.actor(np.asarray(observation[self.actor.observation], np.float64))

    def __call__(self, time_step) -> np.ndarray:
        obs = time_step.observation
        a = np.clip(self.actor_action(obs), -1.0, 1.0)
        if self.actor.action_frame == "target":
            from usvauv_mj.suite.actions import from_target_frame

            a = from_target_frame(a, obs["position_estimate"], obs["target_position"])
        return a


class _CheckedActorPolicy:
    """``time_step -> action``: the actor on the observation it was trained on (``state`` or
    ``team``), its heading turned into eq. 22's frame, clipped to [-1, 1]."""

    def __init__(self, actor, n_auvs: int) -> None:
        self.actor = actor
        self.n = n_auvs
        self.policy = ActorPolicy(actor)

    def reset(self) -> None:
        pass

    def __call__(self, time_step) -> np.ndarray:
        a = np.asarray(self.policy(time_step), dtype=np.float64)
        if a.shape != (self.n, 2):
            raise ValueError(f"the actor returned actions of shape {a.shape}; expected "
                             f"({self.n}, 2)")
        return np.clip(a, -1.0, 1.0)


def load_policy(path: str | os.PathLike, n_auvs: int) -> Policy:
    """A policy ``time_step -> action (N, 2)`` from an actor checkpoint.

    The checkpoint is read by :func:`usvauv_mj.policies.actors.load_actor`, which returns
    ``actor(obs_state (N, D)) -> actions (N, 2)``; the policy feeds it the observation it was
    trained on and clips its output to [-1, 1].

    Args:
        path: the checkpoint file.
        n_auvs: the number of AUVs it must drive.

    Returns:
        The policy (with a no-op ``reset()``).

    Raises:
        FileNotFoundError: no such file.
        ValueError: the file is not a readable actor, or the actor is for another number of
            AUVs or another observation.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"policy checkpoint {str(p)!r} not found (expected a file; "
                                f"named policies: {', '.join(POLICY_NAMES)})")
    try:
        actor = load_actor(str(p))
    except Exception as exc:  # noqa: BLE001 - any failure to read is the same user error
        raise ValueError(f"{str(p)!r} is not a readable actor checkpoint "
                         f"({type(exc).__name__}: {exc})") from None
    n_agents = getattr(actor, "n_agents", None)
    shared = bool(getattr(actor, "shared", False))
    if n_agents is not None and not shared and int(n_agents) != n_auvs:
        raise ValueError(f"the checkpoint {str(p)!r} drives {n_agents} AUVs, the run has "
                         f"{n_auvs} (--n-auvs)")
    from usvauv_mj.suite.observations import team_dim
    from usvauv_mj.suite.usv_auv import state_dim

    key = getattr(actor, "observation", "state")
    width = team_dim() if key == "team" else state_dim(n_auvs)
    obs_dim = getattr(actor, "obs_dim", None)
    if obs_dim is not None and int(obs_dim) != width:
        raise ValueError(f"the checkpoint {str(p)!r} reads {obs_dim}-wide {key!r} "
                         f"observations, this environment's are {width} wide for N = {n_auvs} "
                         "(an actor trained on another observation layout)")
    # a dry run on a neutral state: NaN weights, a wrong output width or a crash show here,
    # before any folder or log exists, with the file's name
    try:
        a = np.asarray(actor(np.zeros((n_auvs, width))), dtype=np.float64)
    except Exception as exc:  # noqa: BLE001 - any failure of the actor is the file's fault
        raise ValueError(f"the checkpoint {str(p)!r} cannot compute an action "
                         f"({type(exc).__name__}: {exc})") from None
    if a.shape != (n_auvs, 2):
        raise ValueError(f"the checkpoint {str(p)!r} returns actions of shape {a.shape}; "
                         f"expected ({n_auvs}, 2)")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"the checkpoint {str(p)!r} returns non-finite actions (NaN or inf "
                         "weights?)")
    return _CheckedActorPolicy(actor, n_auvs)


def resolve_policy(spec: str, n_auvs: int, seed: int, notify=None) -> tuple[Policy, str]:
    """Resolves ``--policy``: the AUV policy depends on the team size alone (not on the sea
    or the USV planner).

    Args:
        spec: one of :data:`POLICY_NAMES` or a checkpoint path.
        n_auvs: the run's number of AUVs: ``auto`` and ``td3`` take the shipped actor that
            ``usvauv_mj/assets/policies.json`` lists for it (:mod:`usvauv_mj.policies.manifest`).
        seed: seed of a random policy.
        notify: ``notify(line)`` is called with one line saying why, when ``auto`` falls back
            to ``greedy`` (the command line prints it on stderr).

    Returns:
        (policy, description).

    Raises:
        FileNotFoundError: a checkpoint path that does not exist, or ``td3`` without a
            shipped actor for ``n_auvs``.
        ValueError: an unreadable checkpoint or a malformed manifest.
    """
    if spec in ("greedy", "random"):
        return make_policy(spec, n_auvs, seed), spec
    if spec in ("auto", "td3"):
        from usvauv_mj.policies import manifest

        shipped = manifest.policy_for(n_auvs)
        if shipped is None:
            ns = manifest.served()
            why = (f"no shipped actor for N = {n_auvs} (usvauv_mj/assets/policies.json serves "
                   f"N = {', '.join(map(str, ns))})" if ns else
                   f"no shipped actor in this installation ({manifest.MANIFEST})")
            if spec == "td3":
                raise FileNotFoundError(f"--policy td3: {why}")
            if notify is not None:
                notify(f"--policy auto: {why}; using the greedy policy")
            return make_policy("greedy", n_auvs, seed), f"greedy ({why})"
        return load_policy(shipped.path, n_auvs), f"{shipped.algorithm} ({shipped.path})"
    return load_policy(spec, n_auvs), f"checkpoint {spec}"


def frozen_auv_policy(spec: str, n_auvs: int, seed: int) -> tuple[Policy, str]:
    """The AUV policy that drives the AUVs under a learned USV (in training and in Table V):
    :func:`resolve_policy` (``auto`` is the shipped AUV actor for N, so that a new shipped
    actor is followed; a path is that actor).

    Returns:
        (policy ``time_step -> (N, 2)``, description).
    """
    return resolve_policy(spec, n_auvs, seed)
