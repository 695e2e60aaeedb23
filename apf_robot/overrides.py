"""Parameters overridden by key name (``fill_speed=3.0``, ``cell_size=0.4``): flat keyword
arguments grouped by the world-file table that holds each key
([`apf_robot.params`][apf_robot.params]), checked, and applied to a world or to a bare model's
defaults."""

from __future__ import annotations

from typing import Any

from apf_robot import params as P
from apf_robot.errors import ArgumentError, ParameterError
from apf_robot.maze.world import World
from apf_robot.messages import suggest

GRID_TABLES = ("rewards", "field", "planner", "knowledge")
ROBOT_TABLES = ("continuous", "robot", "controller", "recovery", "estimator", "noise", "lidar")


def override(world: World, **overrides) -> World:
    """``world`` with parameters replaced by key name (``fill_speed=3``); None keeps a value.

    Values are validated like the world file's own (`WorldError` if out of range).
    """
    overrides = {k: v for k, v in overrides.items() if v is not None}
    return with_overrides(world, overrides, GRID_TABLES + ROBOT_TABLES)


def with_lidar(world: World) -> World:
    """``world`` whose robot has a 2D lidar and localises with it: the world's own ``[lidar]``
    table (its defaults, the TurtleBot3's LDS-01, when it has none) and ``[estimator] kind =
    "particle"``, ``measurement = "lidar"`` (AMCL's models, docs/robot.md); the command
    line's ``--lidar``. The estimator's other keys (``particles``, ``alpha1``, ...) stay the
    world's.

    Raises:
        WorldError: the world's other tables do not allow it (its robot too large, say).
    """
    return world.with_params(
        lidar=dict(world.params["lidar"]),
        estimator={"kind": "particle", "measurement": "lidar"},
    )


def with_overrides(world: World, overrides: dict[str, Any], allowed: tuple[str, ...]) -> World:
    """``world`` with ``overrides`` (flat, by key name) applied, each key in a table of
    ``allowed``; ``world`` itself when there are none.

    Raises:
        ParameterError: a key of no table in ``allowed``.
        ArgumentError: a ``[knowledge]`` key other than ``map`` (``sense_radius``, the
            occupancy grid's) on a world whose map stays known, where it would be ignored.
    """
    if not overrides:
        return world
    grouped = by_table(overrides, allowed)
    out = world.with_params(**grouped)
    idle = sorted(k for k in grouped.get("knowledge", {}) if k != "map")
    if idle and out.table("knowledge").map == "known":
        raise ArgumentError(
            f"{', '.join(idle)}: only a map the agent does not know is sensed, and "
            f"{world.name}'s is known; give map='unknown' too, or leave {idle[0]} out"
        )
    return out


def by_table(overrides: dict[str, Any], allowed: tuple[str, ...], context: str = ""):
    """Flat overrides (``fill_speed=3``) grouped by their table.

    Raises:
        ParameterError: a key that no table in ``allowed`` has (an ``InputError`` and a
            ``TypeError``), with the closest valid key.
    """
    where = P.key_table()
    grouped: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        table = where.get(key)
        if table not in allowed:
            valid = sorted(k for k, t in where.items() if t in allowed)
            hint = suggest(key, valid, f"valid: {', '.join(valid)}")
            raise ParameterError(f"unknown parameter '{key}'{context}; {hint}")
        grouped.setdefault(table, {})[key] = value
    return grouped


def model_params(overrides: dict[str, Any]) -> tuple[P.FieldParams, P.PlannerParams]:
    """The field and planner parameters of a run on a bare model: defaults, overridden."""
    grouped = by_table(overrides, ("field", "planner"), " for a model")
    tables = {
        t: {**P.defaults(t), **{k: P.argument(t, k, v) for k, v in grouped.get(t, {}).items()}}
        for t in ("field", "planner")
    }
    return P.build(P.FieldParams, tables["field"]), P.build(P.PlannerParams, tables["planner"])
