"""Parameter sweeps: a TOML spec's Cartesian product of tasks, run on Dask distributed.

- `spec`: the spec file, validated up front (`load_spec`);
- `tasks`: one task as a pure function of its inputs (`run_task`);
- `store`: the results table, written as tasks finish (resume);
- `cluster`: the tasks on a LocalCluster or a running cluster
  (`run_sweep`); the only module that imports dask.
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
