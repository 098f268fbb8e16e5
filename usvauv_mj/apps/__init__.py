"""The applications: what a person runs, on top of the library.

The command line (:mod:`~usvauv_mj.apps.cli`, the ``usvauv-mj`` command), the main job
(:mod:`~usvauv_mj.apps.runner`, ``usvauv-mj run``), the analysis of logs
(:mod:`~usvauv_mj.apps.analysis`), the figure commands (:mod:`~usvauv_mj.apps.sea_plot`,
:mod:`~usvauv_mj.apps.fim_plot`, :mod:`~usvauv_mj.apps.control_demo`,
:mod:`~usvauv_mj.apps.still`), the paper's experiments on Ray, every table among them
(:mod:`~usvauv_mj.apps.experiments`), the benchmarks (:mod:`~usvauv_mj.apps.bench`), the
first-run build of the native kernels (:mod:`~usvauv_mj.apps.native_build`) and where the
training scripts are (:mod:`~usvauv_mj.apps.training_scripts`). Nothing in the library imports
this package.
"""
