"""One trial on the robot, as a record: the one home of its fields.

`ContinuousTrial` is what the closed loop returns per trial. Every list of its fields
elsewhere (the result documents' trials, the sweep table's columns, the summed counts, the
recording's per-trial series) is derived from it with `dataclasses.fields`, so adding
a field here adds it everywhere. Fields whose metadata says ``record=False`` (the decisions
and the poses) stay out of the documents. Importing this module loads numpy alone.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

COUNT, MAX = "count", "max"  # how a record field adds up over trials: summed or the largest


def _rec(default: Any, agg: str | None = None, digits: int | None = None) -> Any:
    return field(default=default, metadata={"agg": agg, "digits": digits})


def _off(default: Any = None) -> Any:
    return field(default=default, repr=False, metadata={"record": False})


@dataclass(eq=False)
class ContinuousTrial:
    """One trial on the robot.

    ``steps`` counts planner decisions; ``sim_time_s`` and ``path_length_m`` are the trial's
    simulated time and the true robot's path. The counts: ``collisions`` (new wall
    contacts), ``deviations`` (the reported cell is not the planned one), ``raised`` (local
    minima filled), ``misreports`` (a reported cell change while the true centre is in
    another cell), ``pushes``, ``recoveries``, ``localization_failures`` (the estimate left
    the free space and was put back into the reported cell) and ``speed_clips`` (the disc
    was faster than the physics' substeps resolve and was slowed); with ``[knowledge] map =
    "unknown"``, ``discovered`` (cells that became known in the trial, as the grid's
    ``discovered``), ``obstacles_discovered`` (the wall and door cells among them, which the
    field learned) and ``false_obstacles`` (cells the lidar's occupancy map made obstacles
    that are free in truth), all 0 on a known map. ``max_penetration_m``
    is the deepest overlap of the true disc with a wall. ``localization_error_mean_m`` and
    ``localization_error_max_m`` are the distance (m) from the believed position to the
    true one, averaged over the trial's control ticks and at its worst (0 when the robot
    is told its true pose). ``decisions`` holds
    ``(from_state, planned_state)`` pairs; ``poses`` (when recorded) is ``(k, 4)``: time,
    x, y, heading of the true pose, and ``estimates`` the same for the believed pose (None
    without pose noise). ``time_events`` lists the ``at_time_s`` events applied in the
    trial: ``(event, applied_s, waited_s)``, in the document as ``time_events`` (only when
    there are any).
    """

    steps: int = _rec(0)
    outcome: str = _rec("")
    collisions: int = _rec(0, COUNT)
    deviations: int = _rec(0, COUNT)
    sim_time_s: float = _rec(0.0, digits=4)
    path_length_m: float = _rec(0.0, digits=4)
    raised: int = _rec(0)
    misreports: int = _rec(0, COUNT)
    pushes: int = _rec(0, COUNT)
    recoveries: int = _rec(0, COUNT)
    localization_failures: int = _rec(0, COUNT)
    speed_clips: int = _rec(0, COUNT)
    discovered: int = _rec(0, COUNT)
    obstacles_discovered: int = _rec(0, COUNT)
    false_obstacles: int = _rec(0, COUNT)
    max_penetration_m: float = _rec(0.0, MAX, digits=6)
    localization_error_mean_m: float = _rec(0.0, digits=6)
    localization_error_max_m: float = _rec(0.0, MAX, digits=6)
    decisions: list[tuple[int, int]] = _off(None)
    poses: np.ndarray | None = _off()
    estimates: np.ndarray | None = _off()
    # at_time_s events applied in this trial: (event index, simulated time applied (s),
    # how long it waited for the robot to clear a cell it blocks (s)); () without them
    time_events: tuple[tuple[int, float, float], ...] = _off(())
    # new robot-mover contacts ([[movers]]); None in a world without movers
    mover_contacts: int | None = _off(None)

    def to_dict(self) -> dict[str, Any]:
        """The trial as it appears in result documents (floats rounded, no poses)."""
        out: dict[str, Any] = {}
        for f in RECORD:
            v = getattr(self, f.name)
            digits = f.metadata["digits"]
            out[f.name] = round(float(v), digits) if digits is not None else v
        if self.time_events:  # only in a world with at_time_s events: others keep their keys
            out["time_events"] = [
                {"event": i, "applied_s": round(t, 4), "waited_s": round(w, 4)}
                for i, t, w in self.time_events
            ]
        if self.mover_contacts is not None:
            out["mover_contacts"] = self.mover_contacts
        return out


RECORD = tuple(f for f in dataclasses.fields(ContinuousTrial) if f.metadata.get("record", True))
FIELDS = tuple(f.name for f in RECORD)
COUNTS = tuple(f.name for f in RECORD if f.metadata["agg"] == COUNT)
MAXIMA = tuple(f.name for f in RECORD if f.metadata["agg"] == MAX)
# a recording's per-trial series of a robot trial (``stats/NAME``): every count and maximum,
# and the mean localisation error; ``collisions`` is logged with the grid's own series
SERIES = tuple(k for k in (*COUNTS, *MAXIMA, "localization_error_mean_m") if k != "collisions")
_ARROW = {"int": "int64", "float": "float64", "str": "string"}
KINDS = {f.name: _ARROW[str(f.type)] for f in RECORD}  # the sweep table's column types


def robot_counts(trials) -> dict[str, float]:
    """The counts of robot trials summed, and the maxima (``max_penetration_m``,
    ``localization_error_max_m``) taken."""
    out: dict[str, float] = {k: int(sum(getattr(t, k) for t in trials)) for k in COUNTS}
    for k in MAXIMA:
        out[k] = max((float(getattr(t, k)) for t in trials), default=0.0)
    return out
