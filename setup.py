"""Package layout for setuptools (the metadata is in pyproject.toml).

The repository keeps ``models/`` (MuJoCo Menagerie layout) and ``training/`` (TorchRL sota
layout) at its top level; the wheel carries them as ``usvauv_mj.models`` (package data) and
``usvauv_mj.training``, so an installed package finds its vehicles and can train.
"""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["usvauv_mj", "usvauv_mj.*"]), "usvauv_mj.models",
              "usvauv_mj.training"],
    package_dir={"usvauv_mj.models": "models", "usvauv_mj.training": "training"},
)
