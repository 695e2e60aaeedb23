"""apf-robot: reinforcement-learning navigation with an artificial potential field and a
virtual water-flow escape from local minima, on a grid and on a simulated robot.

The public API (``from apf_robot import ...``):

- ``load_world``: read and validate a world file (a path or a bundled world's name);
- ``World``, ``WorldError``: a parsed world, and the one-line error for a bad one;
- ``TabularModel``: a deterministic tabular RL model as arrays, validated on construction;
- ``StateSpace``: the numbering of grid states, ``(row, col[, has_key]) <-> index``;
- ``maze_model``: a world as the paper's RL model (section 3.2.1);
- ``potential``: the potential field of a model (eqs. 5-7);
- ``WaterFlowPlanner``: the virtual water-flow rule (eq. 8), batched;
- ``shortest_path_length``: the breadth-first optimum of a model;
- ``run_grid``, ``GridRun``: learn on the grid; ``.to_dict()`` is the CLI's ``--out``;
- ``run_robot``, ``RobotRun``: drive or learn on the simulated robot;
- ``compare``, ``Comparison``: both with one seed, and how far their decisions agree;
- ``lidar_scan``: the noiseless 2D lidar scan of a world from a pose (ray casting against
  what the robot's physics collides with);
- ``from_gymnasium``: a Gymnasium toy-text environment as a ``TabularModel`` (needs the
  ``gym`` extra; gymnasium is imported on first use of the name, never by ``import apf_robot``).

The Gymnasium environments ``apf_robot/Maze-v0`` and ``apf_robot/Robot-v0`` are registered by
``import apf_robot.gym``, or named with their module in Gymnasium's own way:
``gymnasium.make("apf_robot.gym:apf_robot/Maze-v0")``.
- ``from_minigrid``, ``minigrid_replay``, ``MinigridReplay``: a MiniGrid environment as a
  ``World``, and a learned path played back in MiniGrid (the ``minigrid`` extra; gymnasium
  and minigrid are imported on first use of the names).

The package: :mod:`apf_robot.method` (the method, nothing else), :mod:`apf_robot.maze`
(world files and the maze model), :mod:`apf_robot.grid` (grid experiments),
:mod:`apf_robot.robot` (the simulated robot), :mod:`apf_robot.files` (results, field files,
recordings), :mod:`apf_robot.gym` (Gymnasium both ways), :mod:`apf_robot.cli`.
"""

from apf_robot._version import __version__ as __version__
from apf_robot.errors import WorldError
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World, load_world
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel, shortest_path_length
from apf_robot.method.planner import WaterFlowPlanner
from apf_robot.method.space import StateSpace
from apf_robot.runs import (
    Comparison,
    GridRun,
    RobotRun,
    compare,
    run_grid,
    run_robot,
)

# Names whose modules import an optional library (gymnasium, minigrid) or shapely (the
# lidar's geometry): resolved on first use, so that ``import apf_robot`` (and every CLI
# call) loads none of the extras, and a grid run no geometry.
_LAZY = {
    "from_gymnasium": ("apf_robot.gym", "gym"),
    "lidar_scan": ("apf_robot.robot.lidar", ""),
    "from_minigrid": ("apf_robot.gym.minigrid", "minigrid"),
    "minigrid_replay": ("apf_robot.gym.minigrid", "minigrid"),
    "MinigridReplay": ("apf_robot.gym.minigrid", "minigrid"),
}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        module_name, extra = _LAZY[name]
        try:
            module = importlib.import_module(module_name)
        except ImportError as err:
            if err.name not in ("gymnasium", "minigrid"):
                raise
            raise ImportError(f"{name} needs {err.name}: pip install 'apf-robot[{extra}]'") from err
        return getattr(module, name)
    raise AttributeError(f"module 'apf_robot' has no attribute {name!r}")


__all__ = [
    "Comparison",
    "GridRun",
    "RobotRun",
    "StateSpace",
    "TabularModel",
    "WaterFlowPlanner",
    "World",
    "WorldError",
    "compare",
    "from_gymnasium",
    "from_minigrid",
    "minigrid_replay",
    "MinigridReplay",
    "lidar_scan",
    "load_world",
    "maze_model",
    "potential",
    "run_grid",
    "run_robot",
    "shortest_path_length",
]
