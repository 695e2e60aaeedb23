"""Parameter sweeps: a TOML spec's Cartesian product of tasks, run on Dask distributed.

- :mod:`~apf_robot.sweep.spec`: the spec file, validated up front (:func:`load_spec`);
- :mod:`~apf_robot.sweep.tasks`: one task as a pure function of its inputs (:func:`run_task`);
- :mod:`~apf_robot.sweep.store`: the results table, written as tasks finish (resume);
- :mod:`~apf_robot.sweep.cluster`: the tasks on a LocalCluster or a running cluster
  (:func:`run_sweep`); the only module that imports dask.
"""

from apf_robot.errors import SpecError, SweepError
from apf_robot.sweep.cluster import SweepReport, run_sweep
from apf_robot.sweep.spec import Spec, Task, load_spec, parse_spec
from apf_robot.sweep.tasks import run_task

__all__ = [
    "Spec",
    "SpecError",
    "SweepError",
    "SweepReport",
    "Task",
    "load_spec",
    "parse_spec",
    "run_sweep",
    "run_task",
]
