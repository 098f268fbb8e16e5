"""usvauv-mj: a MuJoCo simulator and research toolkit for USV-guided multi-AUV missions.

With gymnasium installed, importing the package registers ``usvauv_mj/DataCollection-v0``
(``gymnasium.make("usvauv_mj/DataCollection-v0", sea=..., usv_planner=..., seed=...)``).
"""

__version__ = "0.1.0"
__all__ = ["__version__"]


def _register_envs() -> None:
    from usvauv_mj.wrappers import _register_gymnasium

    _register_gymnasium()


_register_envs()
