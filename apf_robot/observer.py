"""What a run tells whoever watches it: the one observer protocol of both runners.

The grid runner (`apf_robot.grid.runner`) and the robot's loop
(`apf_robot.robot.loop`) call the same four methods (the loop two more: `Observer.scan`
for a robot with a lidar, `Observer.particles` for a particle filter's); a recording
(`apf_robot.files.recording.Recorder`) implements them. The grid has no clock, so it
leaves ``t`` and ``sim_time`` at 0 and never calls `Observer.pose` or `Observer.note`. An
observer never changes a run's results.

Both runners keep their potentials overflow-free (`apf_robot.method.potentials`), and
an observer is told them as they are: ``field`` is the runner's own ``(n_states,)``
`Potentials` (raised in place: read it, never keep or
change it), and a potential at one state (``old``, ``new``) is a float where float64 holds
it and a one-value ``Potentials`` beyond (`apf_robot.method.potentials.value`). A
potential past ``2^1024`` is therefore something to show, never an error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

from apf_robot.method.potentials import Potentials

if TYPE_CHECKING:
    from apf_robot.robot.lidar import Scan


class Observer(Protocol):
    def decision(
        self,
        state: int,
        planned: int,
        raised: bool,
        old: float | Potentials,
        new: float | Potentials,
        field: Potentials,
        t: float = 0.0,
    ) -> None:
        """One planner decision from ``state`` to ``planned``; ``raised`` when it filled a
        local minimum (the field at ``state`` went from ``old`` to ``new``); ``t`` is the
        trial's clock (s)."""

    def pose(
        self,
        t: float,
        x: float,
        y: float,
        heading: float,
        estimate: tuple[float, float, float] | None = None,
    ) -> None:
        """The robot's true pose (m, rad) at ``t`` and, under pose noise, its estimate."""

    def scan(self, scan: Scan, pose: tuple[float, float, float]) -> None:
        """A lidar scan (`apf_robot.robot.lidar.Scan`, taken ``scan.t`` seconds into
        the trial) and the true pose ``(x, y, heading)`` it was taken from. Called only for
        a robot with a lidar."""

    def particles(self, t: float, cloud: np.ndarray) -> None:
        """The particle filter's cloud, float64 ``(n, 2)`` positions (m), after an update at
        ``t`` (only with ``[estimator] kind = "particle"``)."""

    # Optional hooks (called only when an observer has them), on a map the agent does not
    # know ([knowledge] map = "unknown"):
    #   discovered(known, t=0.0, believed=None): sensing made cells known; ``known`` is the
    #     (rows, cols) known cells, ``believed`` (the robot's lidar) the cells its field holds
    #     as obstacles when its sensor can be wrong;
    #   occupancy(t, probability): the robot's occupancy map after a scan, (rows, cols)
    #     occupied probabilities (with a lidar).

    def note(self, text: str, t: float = 0.0, kind: str | None = None) -> None:
        """An event in words (a push, a collision, a recovery...)."""

    def trial_end(
        self,
        steps: int,
        outcome: str,
        collisions: int,
        raised: int,
        field: Potentials,
        sim_time: float = 0.0,
        counts: dict[str, float] | None = None,
    ) -> None:
        """A trial's end; ``counts`` (robot runs) are its per-trial counts."""
