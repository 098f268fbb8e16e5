"""DDPG (Lillicrap et al. 2016), the paper's first comparison (Table III): independent learners,
one actor and one critic per AUV, batched across agents like ``td3.py``.

    python -m training.ddpg --episodes 450 --n-auvs 2 --sea extreme --output-dir runs/ddpg_n2
"""

from __future__ import annotations

import sys

if __name__ == "__main__" and not __package__:  # python training/ddpg.py: run as -m
    import os
    import runpy

    sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    runpy.run_module("training.ddpg", run_name="__main__", alter_sys=True)
    sys.exit(0)

from . import cli
from .td3 import TD3


class DDPG(TD3):
    """DDPG update over agent ensembles: TD3's update with one critic per agent (member k,
    ``make_critic``), no target policy smoothing and, through its config, policy delay 1
    (actor and targets updated every step). Shapes as in ``td3.TD3``."""

    target_smoothing = False


def main(argv=None) -> dict | None:
    """Trains (or prints the config with ``--print-config``); the summary dict."""
    return cli.main("ddpg", DDPG, argv)


if __name__ == "__main__":
    sys.exit(cli.cli_main("ddpg", DDPG))
