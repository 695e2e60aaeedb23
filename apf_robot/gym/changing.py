"""Episodes of a world that changes (issue 26): which version of the world an episode of
``apf_robot/Maze-v0`` or ``apf_robot/Robot-v0`` runs in (docs/gymnasium.md#worlds-that-change).

An episode is a trial: episode ``K`` (counted from 1, see `EpisodeWorlds.trial_of`) runs in
the world with every ``at_trial`` event at or before ``K`` applied, in order of trial and
those of one trial in file order, as a grid run's phases (`apf_robot.grid.changing.phases`)
and a robot run (`apf_robot.robot.changing.change_world`) apply them. Each version is built
once, when an episode first needs it.
"""

from __future__ import annotations

import bisect
import numbers
from collections.abc import Callable, Mapping
from typing import Any

from apf_robot.errors import ArgumentError
from apf_robot.maze.events import MAX_AT_TRIAL, Change, Event, trial_events
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World
from apf_robot.method.model import TabularModel


class EpisodeWorlds:
    """The versions of a world across its ``at_trial`` events.

    Args:
        world: the world as drawn, with its events.
        change: the world after a change: `apf_robot.maze.events.apply_change` (the grid's)
            or `apf_robot.robot.changing.robot_change` (the robot's, which on an occupancy
            map changes the polygons it drives in too).
    """

    def __init__(self, world: World, change: Callable[[World, Change], World]) -> None:
        self.drawn = world
        self._change = change
        groups = trial_events(world.events)
        self._at = list(groups)  # the trials events come before, ascending
        self._events = [groups[k] for k in self._at]
        self._worlds: list[World] = [world]  # version i: the first i groups applied
        self._models: dict[int, TabularModel] = {}

    def version(self, trial: int) -> int:
        """The version trial ``trial`` (1-based) runs in: how many of the event trials are
        at or before it."""
        return bisect.bisect_right(self._at, trial)

    def world(self, trial: int) -> World:
        """The world trial ``trial`` runs in."""
        v = self.version(trial)
        while len(self._worlds) <= v:
            w = self._worlds[-1]
            for e in self._events[len(self._worlds) - 1]:
                w = self._change(w, e.change)
            self._worlds.append(w)
        return self._worlds[v]

    def model(self, trial: int) -> TabularModel:
        """The RL model (`apf_robot.maze.model.maze_model`) of the world trial ``trial``
        runs in."""
        v = self.version(trial)
        if v not in self._models:
            self._models[v] = maze_model(self.world(trial))
        return self._models[v]

    def applied_before(self, trial: int) -> list[Event]:
        """The events applied just before trial ``trial`` (those with ``at_trial`` equal to
        it)."""
        i = bisect.bisect_left(self._at, trial)
        return list(self._events[i]) if i < len(self._at) and self._at[i] == trial else []

    @staticmethod
    def trial_of(previous: int, seed: int | None, options: dict[str, Any] | None) -> int:
        """The trial an episode starting now is: ``options["trial"]`` when given (a whole
        number from 1), else 1 after a seeded reset (``reset(seed=...)`` begins a new run, as a
        new environment would: the same seed gives the same episodes), else the one after
        ``previous`` (0 before the first reset).

        Raises:
            ArgumentError: ``options`` that is not a dict or holds a key other than
                ``"trial"`` (a misspelt key would silently start the next trial), or an
                ``options["trial"]`` that is not a whole number from 1 to the largest trial
                count a run takes.
        """
        if options is not None and not isinstance(options, Mapping):
            raise ArgumentError(
                f"reset: options must be a dict such as {{'trial': 2}} or None, not "
                f"{type(options).__name__}"
            )
        unknown = sorted(str(k) for k in (options or {}) if k != "trial")
        if unknown:
            raise ArgumentError(
                f"reset: options takes 'trial' only (the episode's trial, 1-based), not "
                f"{', '.join(repr(k) for k in unknown):.60}; remove or correct it"
            )
        if options is not None and "trial" in options:
            k = options["trial"]
            ok = isinstance(k, numbers.Integral) and not isinstance(k, bool)
            if not ok or not 1 <= int(k) <= MAX_AT_TRIAL:
                raise ArgumentError(
                    f"reset: options['trial'] must be a whole number from 1 to "
                    f"{MAX_AT_TRIAL:,} (the episode's trial, 1-based), not {k!r:.30}"
                )
            return int(k)
        if seed is not None:
            return 1
        return previous + 1
