"""Worlds that change (issue 26): the ``[[events]]`` of a world file, and a change applied to
a world.

An event has one *trigger* and one *change*::

    [[events]]
    at_trial = 100          # before trial 100 (1-based, as the trial records count)
    block = [[5, 7], [6, 7]]  # these cells become walls ([row, col], 0-based)

    [[events]]
    at_trial = 200
    door = "open"           # or "shut"

- ``at_trial = K`` (a whole number >= 1): the change is made before trial ``K``; trial
  ``K`` is the first to run in the changed world. Grid and robot.
- ``at_time_s = T`` (seconds, > 0): the change is made at simulated time ``T`` of every
  trial of a robot run (the robot's own events; a grid run lists them and does not apply
  them).
- ``block = [[row, col], ...]`` / ``free = [[row, col], ...]``: cells (0-based, as the API
  counts) that become walls / free cells. On an occupancy map the entries are rectangles
  ``[x0, y0, x1, y1]`` in metres in the map frame, and the change takes the planning cells
  whose centres lie inside (edges included). A cell off the map, the start, the goal, the
  key or a door cell is refused (a door changes with ``door``).
- ``door = "shut"``: every door cell of the map becomes a wall (the key no longer opens it);
  ``door = "open"``: every door cell is a door again, as drawn (it opens with the key). Only
  in a world with doors.

Events take effect in order of their trigger, and those of one trigger in file order. A
change may leave the goal unreachable: that is allowed, and a run reports it
(`goal_reachable`). The state space never changes (a shut door keeps the key's plane), so a
learned field carries over.

[`parse_events`][apf_robot.maze.events.parse_events] validates the table (a
[`WorldError`][apf_robot.errors.WorldError] naming the file and the event's 1-based index);
[`apply_change`][apf_robot.maze.events.apply_change] returns the changed world.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot.errors import WorldError
from apf_robot.messages import cut
from apf_robot.params import COUNTS

AT_TRIAL, AT_TIME = "at_trial", "at_time_s"
BLOCK, FREE, DOOR = "block", "free", "door"
TRIGGERS = (AT_TRIAL, AT_TIME)
CHANGES = (BLOCK, FREE, DOOR)
DOOR_STATES = ("open", "shut")
MAX_EVENTS = 10_000  # a world file's events (each applied by rebuilding the model)
MAX_AT_TRIAL = COUNTS["trials"][1]  # the largest trial count a run accepts
MAX_AT_TIME = 1e9  # seconds


@dataclass(frozen=True)
class Trigger:
    """When an event happens.

    Attributes:
        kind: ``"at_trial"`` or ``"at_time_s"``.
        value: the trial (1-based, a whole number) or the simulated time (seconds).
    """

    kind: str
    value: float


@dataclass(frozen=True)
class Change:
    """What an event changes.

    Attributes:
        kind: ``"block"``, ``"free"`` or ``"door"``.
        cells: the cells changed, ``((row, col), ...)`` 0-based: those listed (on an
            occupancy map, those whose centres lie in the rectangles), or the map's door
            cells for ``door``.
        door: ``"open"`` or ``"shut"`` for a door change, else ``""``.
        rects: on an occupancy map, the ``block``/``free`` rectangles as written,
            ``((x0, y0, x1, y1), ...)`` in metres in the map frame (what a robot run makes
            walls of, `apf_robot.robot.changing.robot_change`); else ``()``.
    """

    kind: str
    cells: tuple[tuple[int, int], ...]
    door: str = ""
    rects: tuple[tuple[float, float, float, float], ...] = ()


@dataclass(frozen=True)
class Event:
    """One ``[[events]]`` entry.

    Attributes:
        index: its 1-based place in the file (messages and documents name it so).
        trigger: when.
        change: what.
    """

    index: int
    trigger: Trigger
    change: Change

    def to_dict(self) -> dict[str, Any]:
        """The event as a result document records it."""
        trig: int | float = (
            int(self.trigger.value) if self.trigger.kind == AT_TRIAL else self.trigger.value
        )
        what: Any = self.change.door or [list(c) for c in self.change.cells]
        return {"event": self.index, self.trigger.kind: trig, self.change.kind: what}


def parse_events(source: str, entries: Any, world: Any) -> tuple[Event, ...]:
    """The ``[[events]]`` of a world file, validated against its (unchanged) world.

    Args:
        source: the file, for messages.
        entries: the TOML value of ``events``: a list of tables.
        world: the parsed [`World`][apf_robot.maze.world.World] (its shape, start, goal, key,
            doors and occupancy map).

    Returns:
        The events in file order.

    Raises:
        WorldError: one line naming the file, the event's 1-based index and the fix.
    """
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise WorldError(
            f"{source}: events must be an array of tables, written [[events]] (one per event)"
        )
    if len(entries) > MAX_EVENTS:
        raise WorldError(
            f"{source}: {len(entries):,} [[events]]; a world holds at most {MAX_EVENTS:,}"
        )
    return tuple(_event(f"{source}: [[events]] {i}", e, world, i) for i, e in enumerate(entries, 1))


def _event(where: str, entry: dict[str, Any], world: Any, index: int) -> Event:
    for key in entry:
        if key not in TRIGGERS + CHANGES:
            from apf_robot.messages import suggest

            valid = list(TRIGGERS + CHANGES)
            hint = suggest(str(key), valid, f"valid keys are: {', '.join(valid)}")
            raise WorldError(f"{where}: unknown key {cut(str(key), 40)}; {hint}")
    triggers = [k for k in TRIGGERS if k in entry]
    changes = [k for k in CHANGES if k in entry]
    if len(triggers) != 1:
        raise WorldError(
            f"{where}: needs exactly one trigger, at_trial = K or at_time_s = T, found "
            f"{len(triggers)}" + (f" ({', '.join(triggers)})" if triggers else "")
        )
    if len(changes) != 1:
        raise WorldError(
            f"{where}: needs exactly one change, block, free or door, found {len(changes)}"
            + (f" ({', '.join(changes)}); write one event per change" if changes else "")
        )
    return Event(
        index,
        _trigger(where, triggers[0], entry[triggers[0]]),
        _change(where, changes[0], entry[changes[0]], world),
    )


def _trigger(where: str, kind: str, value: Any) -> Trigger:
    if kind == AT_TRIAL:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise WorldError(
                f"{where}: at_trial must be a whole number (a trial, 1-based), "
                f"got {cut(repr(value), 30)}"
            )
        if not 1 <= int(value) <= MAX_AT_TRIAL:
            raise WorldError(
                f"{where}: at_trial must be between 1 and {MAX_AT_TRIAL:,} (trials "
                f"count from 1), got {str(value)[:30]}"
            )
        return Trigger(AT_TRIAL, int(value))
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise WorldError(
            f"{where}: at_time_s must be a number of seconds, got {cut(repr(value), 30)}"
        )
    t = float(value)
    if not (math.isfinite(t) and 0 < t <= MAX_AT_TIME):
        raise WorldError(
            f"{where}: at_time_s must be above 0 and at most {MAX_AT_TIME:g} s, got {t:g}"
        )
    return Trigger(AT_TIME, t)


def _change(where: str, kind: str, value: Any, world: Any) -> Change:
    if kind == DOOR:
        if value not in DOOR_STATES:
            raise WorldError(f'{where}: door must be "open" or "shut", got {cut(repr(value), 30)}')
        if not world.doors:
            raise WorldError(
                f"{where}: door = {value!r} in a world without door cells 'D'; "
                "draw a door or change cells with block/free"
            )
        return Change(DOOR, tuple(world.doors), value)
    if not isinstance(value, list) or not value:
        raise WorldError(f"{where}: {kind} must be a non-empty list of {_entry_form(world)}")
    rects: tuple[tuple[float, float, float, float], ...] = ()
    if world.occupancy is not None:
        cells = _rectangles(where, kind, value, world)
        rects = tuple((float(a), float(b), float(c), float(d)) for a, b, c, d in value)
    else:
        cells = tuple(_cell(where, kind, i, v, world) for i, v in enumerate(value, 1))
    cells = tuple(dict.fromkeys(cells))  # a cell listed twice changes once
    _check_cells(where, kind, cells, world)
    return Change(kind, cells, rects=rects)


def _entry_form(world: Any) -> str:
    if world.occupancy is not None:
        return "rectangles [x0, y0, x1, y1] (metres, map frame)"
    return "cells [row, col] (0-based)"


def _cell(where: str, kind: str, i: int, v: Any, world: Any) -> tuple[int, int]:
    ok = (
        isinstance(v, list)
        and len(v) == 2
        and all(isinstance(x, numbers.Integral) and not isinstance(x, bool) for x in v)
    )
    if not ok:
        raise WorldError(
            f"{where}: {kind} entry {i} must be a cell [row, col] of two whole "
            f"numbers (0-based), got {cut(repr(v), 40)}"
        )
    r, c = int(v[0]), int(v[1])
    rows, cols = world.shape
    if not (0 <= r < rows and 0 <= c < cols):
        raise WorldError(
            f"{where}: {kind} entry {i}, cell [{str(r)[:20]}, {str(c)[:20]}], is off "
            f"the {rows}x{cols} map (rows 0..{rows - 1}, columns 0..{cols - 1}, "
            "0-based)"
        )
    return r, c


def _rectangles(where: str, kind: str, value: list[Any], world: Any) -> tuple[tuple[int, int], ...]:
    occ = world.occupancy
    rows, cols = world.shape
    # the map-frame centre of every planning cell (the lattice's cell size, internal frame
    # y up from the bottom as `apf_robot.maze.map_world` lays it out)
    cc, rr = np.meshgrid(np.arange(cols), np.arange(rows))
    x, y = occ.to_map((cc + 0.5) * occ.cell, (rr + 0.5) * occ.cell)
    out: list[tuple[int, int]] = []
    for i, v in enumerate(value, 1):
        ok = (
            isinstance(v, list)
            and len(v) == 4
            and all(isinstance(t, numbers.Real) and not isinstance(t, bool) for t in v)
            and all(math.isfinite(float(t)) for t in v)
        )
        if not ok:
            raise WorldError(
                f"{where}: {kind} entry {i} must be a rectangle [x0, y0, x1, y1] of "
                f"four numbers (metres, map frame), got {cut(repr(v), 40)}"
            )
        x0, y0, x1, y1 = (float(t) for t in v)
        if not (x0 < x1 and y0 < y1):
            raise WorldError(
                f"{where}: {kind} entry {i}: a rectangle needs x0 < x1 and y0 < y1, "
                f"got {cut(repr(v), 40)}"
            )
        inside = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        if not inside.any():
            raise WorldError(
                f"{where}: {kind} entry {i}, rectangle {cut(repr(v), 40)}, holds no "
                f"planning cell's centre (cells of {occ.cell:g} m); enlarge it or "
                "move it onto the map"
            )
        out += [(int(r), int(c)) for r, c in np.argwhere(inside)]
    return tuple(out)


def _check_cells(where: str, kind: str, cells: tuple[tuple[int, int], ...], world: Any) -> None:
    named = {world.start: "the start", world.goal: "the goal"}
    if world.key is not None:
        named[world.key] = "the key"
    doors = set(world.doors)
    for r, c in cells:
        what = named.get((r, c)) or ("a door cell" if (r, c) in doors else None)
        if what is not None:
            fix = (
                'change doors with door = "open" | "shut"'
                if what == "a door cell"
                else ("leave it out")
            )
            raise WorldError(f"{where}: {kind} cell [{r}, {c}] (0-based) is {what}; {fix}")


# ------------------------------------------------------------------------ applying changes


def apply_change(world: Any, change: Change) -> Any:
    """The world after ``change``: a new [`World`][apf_robot.maze.world.World] with the same
    shape, start, goal, key and parameters (and no events: they are the caller's).

    ``block`` makes its cells walls (``#``), ``free`` makes them free (``.``); ``door`` with
    ``"shut"`` makes the door cells walls and drops them from ``doors``, with ``"open"`` makes
    them doors again (``D``, in ``doors``). On an occupancy map only the planning cells change
    (its cuts, the moves that lose clearance, stay as the map drew them).

    Args:
        world: the world before.
        change: what changes.

    Returns:
        The changed world; ``world`` itself is untouched.
    """
    cells = world.cells.copy()
    doors = list(world.doors)
    if change.kind == DOOR:
        mark = "#" if change.door == "shut" else "D"
        for rc in change.cells:
            cells[rc] = mark
        doors = [] if change.door == "shut" else list(change.cells)
        rest = [d for d in world.doors if d not in change.cells]
        doors = sorted(set(rest) | set(doors))
    else:
        mark = "#" if change.kind == BLOCK else "."
        for rc in change.cells:
            cells[rc] = mark
    return dataclasses.replace(world, cells=cells, doors=tuple(doors), events=())


def changed_cells(before: Any, after: Any) -> np.ndarray:
    """The cells a change made different, ``(rows, cols)`` bool: those whose drawing (wall,
    free, door) differs between the two worlds. The one home of "the cells an event
    changed", which an agent that does not know the map must sense again (the grid's and
    the robot's unknown maps, docs/changing-worlds.md): a ``block`` on a cell that is
    already a wall, or a ``free`` on a free one, changes nothing, and nothing is forgotten.

    Args:
        before: the world before the change (or changes).
        after: the world after them, of the same shape.

    Returns:
        ``(rows, cols)`` bool.
    """
    out: np.ndarray = before.cells != after.cells
    return out


def trial_events(events: tuple[Event, ...]) -> dict[int, list[Event]]:
    """The ``at_trial`` events by trial (1-based), each trial's in file order."""
    out: dict[int, list[Event]] = {}
    for e in events:
        if e.trigger.kind == AT_TRIAL:
            out.setdefault(int(e.trigger.value), []).append(e)
    return dict(sorted(out.items()))


def time_events(events: tuple[Event, ...]) -> list[Event]:
    """The ``at_time_s`` events in order of time (file order at equal times)."""
    return sorted((e for e in events if e.trigger.kind == AT_TIME), key=lambda e: e.trigger.value)


def refuse_events_and_movers(world: Any, what: str) -> None:
    """Refuse a world with ``[[movers]]`` (`refuse_movers`) or ``[[events]]`` where they are
    not modelled yet, rather than run it as if it never changed (a grid run applies events;
    docs/changing-worlds.md).

    Raises:
        WorldError: one line naming the file and what to run instead.
    """
    refuse_movers(world, what)
    if world.events:
        raise WorldError(
            f"{world.source}: {what} does not apply [[events]] yet (worlds that change run "
            "on the grid: run --mode grid, run_grid); remove the events to run it here"
        )


def refuse_movers(world: Any, what: str) -> None:
    """Refuse a world with ``[[movers]]`` where they are not modelled (everywhere but
    ``run``'s robot and grid runs, `apf_robot.maze.movers`, `apf_robot.grid.movers`,
    ``compare`` and ``study``, which run both, ``baselines``,
    `apf_robot.grid.movers_learners`, and the single-agent Gymnasium environments), rather
    than run it as if nothing moved.

    Raises:
        WorldError: one line naming the file and what to run instead.
    """
    if getattr(world, "movers", ()):
        raise WorldError(
            f"{world.source}: {what} does not model [[movers]] yet (they move in run, "
            "compare, study, baselines and the Gymnasium envs only); remove them to run it "
            "here, or run or "
            "compare the world"
        )
