"""Memory estimates, checked against the budget before anything large is allocated.

The budget is ``APF_ROBOT_MEMORY_GB`` (`memory_budget`, default 8 GB).
A world's model ([`apf_robot.maze.model.maze_model`][apf_robot.maze.model.maze_model]), its
untouched field and its BFS optimum take about `MODEL_BYTES_PER_STATE` bytes per state at their peak
(measured: 76 bytes per state for a 1000x1000 maze with a key, 78 without, 64 for the keyed room
with 8 % pillars; up to 24 more once the states' coordinates are read; the figure keeps a margin),
and a batch of simulations adds `batch_bytes`. A run that would need more is refused
([`BudgetError`][apf_robot.errors.BudgetError], exit 2) with the figure, before the model is built;
a world file, from its map's size, before its picture is parsed (`check_states`)."""

from __future__ import annotations

from apf_robot.errors import BudgetError, InputError
from apf_robot.messages import cut, size
from apf_robot.method.planner import DecisionStream
from apf_robot.method.space import StateSpace

MODEL_BYTES_PER_STATE = 160
# The particle filter's likelihood field (apf_robot.robot.particle) at its build's peak, per
# raster cell: measured 261 bytes (peak RSS growth, key_door and big_maze alike: the raster's
# coordinates, shapely's points, the distances and both fields); the figure keeps a margin
FIELD_BYTES_PER_CELL = 300

# One local sweep worker's own memory: a process with Python, numpy, Dask and the package
# loaded; measured 74 MB resident (each of 2 workers, after a u_trap task, peak 70 MB inside
# the task); the figure keeps a margin
WORKER_BYTES = 100_000_000

MEMORY_GB_DEFAULT = 8.0
MEMORY_GB_RANGE = (0.001, 1e6)  # 1 MB to 1 PB


def memory_budget() -> int:
    """Bytes a run may allocate: ``APF_ROBOT_MEMORY_GB`` (a number of gigabytes, 10^9
    bytes; default 8). A value that is not a finite number in
    `MEMORY_GB_RANGE` (``nan``, ``inf``, ``16GB``, ``0``) is an
    [`InputError`][apf_robot.errors.InputError]."""
    import math
    import os

    text = os.environ.get("APF_ROBOT_MEMORY_GB")
    if text is None:
        return int(MEMORY_GB_DEFAULT * 1e9)
    from apf_robot.params import plain_number

    lo, hi = MEMORY_GB_RANGE
    gb = plain_number(text)  # plain ASCII decimals only
    if not (math.isfinite(gb) and lo <= gb <= hi):
        raise InputError(
            f"APF_ROBOT_MEMORY_GB={cut(text, 40)}: must be a number of gigabytes between {lo:g} "
            f"and {hi:g}, e.g. APF_ROBOT_MEMORY_GB=4 (no unit)"
        )
    return int(gb * 1e9)


def batch_bytes(
    n_states: int, simulations: int, trials: int, fields: bool = True, cells: int = 0
) -> int:
    """About how many bytes a lockstep batch allocates: the learned fields, the per-trial
    result arrays and the blocks of random numbers (recorded paths come on top); in a world
    the agent does not know, ``cells`` bytes more per simulation (its known-cell map) and
    the two per-trial counts of discoveries."""
    per_sim = (n_states * 8 if fields else 0) + trials * 25 + DecisionStream.BLOCK * 8 + 64
    if cells:
        per_sim += cells + trials * 16
    return simulations * per_sim


def check_budget(
    n_states: int, simulations: int, trials: int, fields: bool = True, cells: int = 0
) -> None:
    """Refuse, before allocating anything, a batch larger than the memory budget
    (``cells``: `batch_bytes`)."""
    need = batch_bytes(n_states, simulations, trials, fields, cells)
    budget = memory_budget()
    if need > budget:
        per_sim = need / max(simulations, 1)
        fit = int(budget // per_sim)
        advice = (
            f"run at most {fit:,} simulations at once"
            if fit >= 1
            else "run fewer trials (one simulation alone does not fit)"
        )
        raise BudgetError(
            f"{simulations} simulations need about {size(need)} ({size(per_sim)} each: "
            f"{'a table of ' + str(n_states) + ' values, ' if fields else ''}"
            f"{trials} trial(s) of results and a block of random numbers), more than the "
            f"{size(budget)} budget; {advice} (or raise APF_ROBOT_MEMORY_GB)"
        )


def model_bytes(n_states: int) -> int:
    """About how many bytes building a world's model, field and optimum takes at its peak."""
    return n_states * MODEL_BYTES_PER_STATE


def run_bytes(n_states: int, simulations: int = 1, trials: int = 1, cells: int = 0) -> int:
    """The model's bytes and those of a batch of ``simulations`` x ``trials``
    (``cells``: `batch_bytes`)."""
    return model_bytes(n_states) + batch_bytes(n_states, simulations, trials, cells=cells)


def world_bytes(world, simulations: int = 1, trials: int = 1) -> int:
    """`run_bytes` of a run on ``world`` (a `World`), from its size alone."""
    rows, cols = world.shape
    n = StateSpace(rows, cols, 2 if world.has_key else 1).n
    return run_bytes(n, simulations, trials)


def check_workers(workers: int, task_bytes: int) -> None:
    """Refuse, before any worker starts, a local sweep of ``workers`` processes that could
    pass the budget: each is a Python process with the package and Dask loaded
    (`WORKER_BYTES`) running a task of up to ``task_bytes`` at the same time."""
    need = workers * (WORKER_BYTES + task_bytes)
    budget = memory_budget()
    if need > budget:
        fit = int(budget // (WORKER_BYTES + task_bytes))
        raise BudgetError(
            f"--workers {workers}: {workers} worker processes running a task each need about "
            f"{size(need)}, more than the {size(budget)} budget; use at most {max(fit, 1)} "
            "(or raise APF_ROBOT_MEMORY_GB)"
        )


def check_world(world, simulations: int = 1, trials: int = 1, where: str | None = None) -> None:
    """Refuse, before its model is built, a run on ``world`` (a `World`) that would
    need more memory than the budget: the model, the field and a batch of ``simulations``
    simulations of ``trials`` trials, with each simulation's known cells in a world the agent
    does not know (``[knowledge] map = "unknown"``). ``where`` names the input in the message
    (default: the world's file)."""
    rows, cols = world.shape
    unknown = world.params.get("knowledge", {}).get("map") == "unknown"
    check_states(
        where or world.source, rows, cols, world.has_key, simulations, trials,
        cells=int(world.cells.size) if unknown else 0,
    )  # fmt: skip


def check_states(
    where: str,
    rows: int,
    cols: int,
    keyed: bool,
    simulations: int = 1,
    trials: int = 1,
    cells: int = 0,
) -> None:
    """`check_world` from a world's size alone (``rows`` x ``cols`` cells, times two
    with a key, as [`apf_robot.maze.model.maze_space`][apf_robot.maze.model.maze_space] numbers
    them): what a world file is checked with as soon as its map's rows are known, before its cells
    are parsed."""
    n = StateSpace(rows, cols, 2 if keyed else 1).n  # the numbering alone: nothing allocated
    need = run_bytes(n, simulations, trials, cells)
    budget = memory_budget()
    if need > budget:
        with_key = " with a key" if keyed else ""
        batch = (
            f", {simulations:,} simulation(s) of {trials:,} trial(s)"
            if simulations * trials > 1
            else ""
        )
        raise BudgetError(
            f"{where}: a {rows}x{cols} world{with_key} has {n:,} states; its "
            f"model and field{batch} need about {size(need)}, more than the {size(budget)} "
            "budget; use a smaller world or fewer simulations (or raise APF_ROBOT_MEMORY_GB)"
        )


def check_baselines(n_states: int, n_actions: int, simulations: int, trials: int) -> None:
    """Refuse, before any method runs, a ``baselines`` batch that one of its methods could
    not fit in the budget: the method's fields, Q-learning's Q table (``n_states`` x
    ``n_actions`` values per simulation) and LRTA*'s h table."""
    check_budget(n_states, simulations, trials)  # the method, LRTA*, plain descent
    check_budget(n_states * n_actions, simulations, trials)  # Q-learning


def check_likelihood_field(where: str, rows: int, cols: int) -> None:
    """Refuse, before it is built, a particle filter's likelihood field of ``rows`` x
    ``cols`` raster cells that would need more than the memory budget."""
    import math

    need = math.prod((rows, cols, FIELD_BYTES_PER_CELL))  # bytes: cells times their cost
    budget = memory_budget()
    if need > budget:
        raise BudgetError(
            f"{where}: the particle filter's likelihood field ({rows:,} x {cols:,} cells of "
            f"2.5 cm) needs about {size(need)}, more than the {size(budget)} budget; use a "
            "smaller map (or raise APF_ROBOT_MEMORY_GB)"
        )
