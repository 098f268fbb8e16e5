"""dm_control-style suite: ``suite.load("usv_auv", "data_collection", task_kwargs=...)``."""

from __future__ import annotations

from dm_control.rl import control

__all__ = ["load", "DOMAINS", "ALL_TASKS"]


def _domains() -> dict:
    from usvauv_mj.suite import usv_auv

    return {"usv_auv": usv_auv}


DOMAINS = ("usv_auv",)
ALL_TASKS = (("usv_auv", "data_collection"),)


def load(domain_name: str, task_name: str, task_kwargs: dict | None = None,
         environment_kwargs: dict | None = None) -> control.Environment:
    """Builds an environment, as ``dm_control.suite.load`` does.

    Args:
        domain_name: ``"usv_auv"``.
        task_name: ``"data_collection"``.
        task_kwargs: e.g. ``dict(n_auvs=2, sea="extreme", usv_planner="fim", random=0)``.
        environment_kwargs: passed to ``dm_control.rl.control.Environment``.

    Raises:
        ValueError: unknown domain or task, or a bad task configuration.
    """
    domains = _domains()
    if domain_name not in domains:
        raise ValueError(f"unknown domain {domain_name!r}; known: {', '.join(DOMAINS)}")
    suite = domains[domain_name].SUITE
    if task_name not in suite:
        raise ValueError(f"unknown task {task_name!r} in {domain_name!r}; known: {list(suite)}")
    kw = dict(task_kwargs or {})
    if environment_kwargs is not None:
        kw["environment_kwargs"] = environment_kwargs
    return suite[task_name](**kw)
