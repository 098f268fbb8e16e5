"""What each interface's vectors hold, entry by entry: names, units and where they are.

One source for every interface: the task's per-AUV layouts
(:func:`usvauv_mj.suite.observations.observation_layout`) and its global state
(:func:`usvauv_mj.suite.global_state.state_layout`). The environments carry theirs as
``env.observation_layout`` and ``env.state_layout``; :func:`observation_layout` gives them
without building one, and the docs' tables are generated from the same functions.

===================  ==========================================  ================================
interface            observation vector                          ``observation=`` choices
===================  ==========================================  ================================
``dm_control``       one row of ``time_step.observation[kind]``  ``state``, ``team``
``gymnasium``        the one AUV's vector (D,)                   ``state``, ``team``
``gymnasium_multi``  every AUV's vector, concatenated (N D,),     ``state``, ``team``
                     AUV k's entries named ``auv{k}.<name>``
``pettingzoo``       one agent's vector (D,) (parallel and AEC)  ``state``, ``team``
``torchrl``          one row of ``("agents", "observation")``    ``state``, ``team``
``torchrl_usv``      the USV agent's vector (26,)                ``usv``
===================  ==========================================  ================================
"""

from __future__ import annotations

from usvauv_mj.suite.global_state import state_layout
from usvauv_mj.suite.observations import (
    OBSERVATIONS,
    USV_OBSERVATIONS,
    Layout,
    check_observation,
)
from usvauv_mj.suite.observations import observation_layout as _task_layout

__all__ = ["INTERFACES", "observation_choices", "observation_layout", "state_layout",
           "joint_layout"]

#: The interfaces, as :func:`observation_layout` names them.
INTERFACES = ("dm_control", "gymnasium", "gymnasium_multi", "pettingzoo", "torchrl",
              "torchrl_usv")


def observation_choices(interface: str) -> tuple[str, ...]:
    """The ``observation=`` values ``interface`` accepts.

    Raises:
        ValueError: an unknown interface.
    """
    if interface not in INTERFACES:
        raise ValueError(f"interface = {interface!r}; expected one of {', '.join(INTERFACES)}")
    return USV_OBSERVATIONS if interface == "torchrl_usv" else OBSERVATIONS


def joint_layout(observation: str, n_auvs: int) -> Layout:
    """The concatenation of every AUV's ``observation`` vector (kind ``joint_<observation>``),
    AUV k's entries prefixed ``auv{k}.``: the joint observation of the multi-AUV Gymnasium
    environment."""
    one = _task_layout(observation, n_auvs)
    return Layout.joint(f"joint_{observation}",
                        (one.prefixed(f"auv{k}.") for k in range(int(n_auvs))))


def observation_layout(interface: str, observation: str | None = None,
                       n_auvs: int = 2) -> Layout:
    """The entries of ``interface``'s observation vector, in order (see the module table).

    Args:
        interface: one of :data:`INTERFACES`.
        observation: an ``observation=`` choice of the interface (default: its default,
            ``state``, or ``usv`` for ``torchrl_usv``).
        n_auvs: AUVs, 1..4 (``gymnasium`` has 1).

    Returns:
        A :class:`~usvauv_mj.features.Layout`: ``layout.rows()`` is the ordered
        ``(name, unit, slice)``; ``layout.slice("vx")`` / ``layout.index("vx")`` find an
        entry, ``layout.slice("mate1_")`` a block.

    Raises:
        ValueError: an unknown interface or observation, or an ``n_auvs`` the interface does
            not take.
    """
    choices = observation_choices(interface)
    observation = check_observation(choices[0] if observation is None else observation,
                                    choices)
    if interface == "gymnasium" and n_auvs != 1:
        raise ValueError(f"n_auvs = {n_auvs!r}; the gymnasium interface has one AUV "
                         "(gymnasium_multi has N)")
    if interface == "gymnasium_multi":
        _task_layout(observation, n_auvs)  # checks n_auvs
        return joint_layout(observation, n_auvs)
    return _task_layout(observation, n_auvs)
