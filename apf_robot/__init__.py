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
- ``from_gymnasium``: a Gymnasium toy-text environment as a ``TabularModel`` (needs the
  ``gym`` extra);
- ``from_minigrid``, ``minigrid_replay``, ``MinigridReplay``: a MiniGrid environment as a
  ``World``, and a learned path played back in MiniGrid (the ``minigrid`` extra; gymnasium
  and minigrid are imported when they are called).

The package: :mod:`apf_robot.method` (the method, nothing else), :mod:`apf_robot.maze`
(world files and the maze model), :mod:`apf_robot.grid` (grid experiments),
:mod:`apf_robot.robot` (the simulated robot), :mod:`apf_robot.files` (results, field files,
recordings), :mod:`apf_robot.gym` (Gymnasium both ways), :mod:`apf_robot.cli`.
"""

__version__ = "0.2.0"

from apf_robot.maze.model import maze_model  # noqa: E402
from apf_robot.maze.world import World, WorldError, load_world  # noqa: E402
from apf_robot.method.field import potential  # noqa: E402
from apf_robot.method.model import TabularModel, shortest_path_length  # noqa: E402
from apf_robot.method.planner import WaterFlowPlanner  # noqa: E402
from apf_robot.method.space import StateSpace  # noqa: E402
from apf_robot.runs import (  # noqa: E402
    Comparison,
    GridRun,
    RobotRun,
    compare,
    run_grid,
    run_robot,
)

try:  # the gym extra: register our environments with gymnasium when it is installed
    import gymnasium as _gymnasium  # noqa: F401
except ImportError:

    def from_gymnasium(env):
        """A Gymnasium toy-text environment as a ``TabularModel`` (needs the ``gym`` extra)."""
        raise ImportError("from_gymnasium needs gymnasium: pip install 'apf-robot[gym]'")

else:
    from apf_robot.gym import from_gymnasium
    from apf_robot.gym import register as _register_gym

    _register_gym()


def from_minigrid(env):
    """A MiniGrid environment, after ``env.reset(seed=...)``, as a ``World``
    (:func:`apf_robot.gym.minigrid.from_minigrid`; the ``minigrid`` extra)."""
    from apf_robot.gym.minigrid import from_minigrid as impl

    return impl(env)


def minigrid_replay(env, run):
    """Play ``run``'s last trial in MiniGrid (:func:`apf_robot.gym.minigrid.minigrid_replay`)."""
    from apf_robot.gym.minigrid import minigrid_replay as impl

    return impl(env, run)


def __getattr__(name: str):
    if name == "MinigridReplay":  # the result type, without importing gymnasium early
        from apf_robot.gym.minigrid import MinigridReplay

        return MinigridReplay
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
    "load_world",
    "maze_model",
    "potential",
    "run_grid",
    "run_robot",
    "shortest_path_length",
]
