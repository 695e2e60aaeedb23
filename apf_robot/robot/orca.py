"""ORCA velocity filtering for the robot team, through ``pyrvo`` (the ``orca`` extra).

With ``[team] orca = "on"``, each control tick of `apf_robot.robot.team` passes every active
robot's preferred velocity (its waypoint follower's forward speed along its heading) through
pyrvo's ORCA (van den Berg et al., "Reciprocal n-body collision avoidance", 2011): the agents
are the discs, of ``[robot] radius`` and ``[robot] max_speed``, at their pymunk positions
and velocities, with the time horizon `apf_robot.params.ORCA_TIME_HORIZON_S`. The walls are
not ORCA obstacles: the waypoint follower keeps to the cells' centres, and the reservation
keeps two robots out of one cell; ORCA only shapes how two discs pass.

ORCA's velocity is holonomic and the robot is not. The command is the nearest the drive can
do (IR-sim's conversion for differential robots): forward speed the ORCA velocity's
component along the heading (never backwards), turn rate ``[controller] heading_gain``
times the angle to the ORCA velocity. When ORCA leaves the preferred velocity unchanged
(pyrvo works in float32: unchanged to float32), the follower's own command is kept, so a
robot far from the others drives exactly as without ORCA.
"""

from __future__ import annotations

import math
from typing import Any

from apf_robot.extras import require
from apf_robot.params import ORCA_TIME_HORIZON_S, ControllerParams, RobotParams
from apf_robot.robot.control import wrap


def load_pyrvo() -> Any:
    """The ``pyrvo`` module, or an `InputError` naming the extra when it is absent."""
    require("pyrvo", "orca", '[team] orca = "on"')
    import pyrvo

    return pyrvo


def _f32(x: float) -> float:
    """``x`` rounded to float32, as pyrvo stores it."""
    import struct

    return struct.unpack("<f", struct.pack("<f", x))[0]


class Orca:
    """One ORCA step per control tick over the active discs.

    Args:
        pyrvo: the module (`load_pyrvo`).
        robot: the discs' radius and top speed.
        period: the control period (s), ORCA's time step.
    """

    def __init__(self, pyrvo: Any, robot: RobotParams, period: float):
        self.pyrvo = pyrvo
        self.period = period
        self.robot = robot
        tau = ORCA_TIME_HORIZON_S
        # two discs closing at twice the top speed meet within tau from this distance
        self.reach = 2.0 * robot.max_speed * tau + 2.0 * robot.radius

    def filter(
        self,
        states: list[tuple[float, float, float, float]],
        preferred: list[tuple[float, float]],
    ) -> list[tuple[float, float]]:
        """ORCA's new velocities (m/s) for discs at ``states`` (x, y, vx, vy) wanting
        ``preferred`` (vx, vy), in the same order."""
        r = self.robot
        # a new simulator each tick: pyrvo 0.4.3's clear_agents deletes the agents but its
        # k-d tree keeps pointers to them (KdTree::buildAgentTree only appends), so a
        # cleared simulator reads freed memory and its runs are not repeatable
        sim = self.pyrvo.RVOSimulator()
        sim.set_time_step(self.period)
        tau = ORCA_TIME_HORIZON_S
        for (x, y, vx, vy), _ in zip(states, preferred, strict=True):
            sim.add_agent(
                (x, y), self.reach, max(len(states) - 1, 1), tau, tau, r.radius, r.max_speed,
                (vx, vy),
            )  # fmt: skip
        for k, p in enumerate(preferred):
            sim.set_agent_pref_velocity(k, p)
        sim.do_step()
        return [sim.get_agent_velocity(k).to_tuple() for k in range(len(states))]


def command(
    new: tuple[float, float],
    preferred: tuple[float, float],
    follower: tuple[float, float],
    heading: float,
    robot: RobotParams,
    ctl: ControllerParams,
) -> tuple[float, float]:
    """The body command ``(v, omega)`` (m/s, rad/s) that follows ORCA's velocity ``new``.

    Args:
        new: ORCA's velocity (m/s).
        preferred: the preferred velocity that was given to ORCA (m/s).
        follower: the waypoint follower's own ``(v, omega)``.
        heading: the disc's heading (rad).
        robot: the drive's limits.
        ctl: the follower's heading gain.

    Returns:
        ``follower`` when ``new`` is ``preferred`` to float32; else the forward speed
        ``new . heading`` (at least 0) and the turn towards ``new``, scaled down together
        until no wheel exceeds ``max_speed``.
    """
    if new == (_f32(preferred[0]), _f32(preferred[1])):
        return follower
    speed = math.hypot(*new)
    if speed < 1e-6:
        return 0.0, 0.0
    v = min(max(new[0] * math.cos(heading) + new[1] * math.sin(heading), 0.0), robot.max_speed)
    err = wrap(math.atan2(new[1], new[0]) - heading)
    omega = max(-robot.max_turn_rate, min(robot.max_turn_rate, ctl.heading_gain * err))
    # the wheels' limit, as the follower keeps it: both scaled down together
    half = 0.5 * robot.wheel_separation * omega
    peak = max(abs(v - half), abs(v + half))
    if peak > robot.max_speed:
        v, omega = v * robot.max_speed / peak, omega * robot.max_speed / peak
    return v, omega
