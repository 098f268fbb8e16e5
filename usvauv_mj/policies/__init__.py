"""The policies: who drives the AUVs (and which actor steers a learned USV).

- :mod:`~usvauv_mj.policies.scripted`: the scripted policies ``greedy`` and ``random``;
- :mod:`~usvauv_mj.policies.actors`: the actor format, a trained TD3, DDPG or SAC actor run in
  NumPy, and its ``.npz`` file;
- :mod:`~usvauv_mj.policies.manifest`: every shipped actor file, and the manifest of the AUV
  actors that ``--policy auto`` picks from;
- :mod:`~usvauv_mj.policies.resolve`: the one resolver of a ``--policy`` name or actor file to
  a policy ``time_step -> (N, 2)``.

The actor format and the manifest know no task (the learned USV planner reads its actor
through them); the scripted policies and the resolver read the task's observations.
"""

from usvauv_mj.policies.scripted import SCRIPTED_POLICIES, GreedyPolicy, RandomPolicy, make_policy

__all__ = ["SCRIPTED_POLICIES", "GreedyPolicy", "RandomPolicy", "make_policy"]
