"""Recovery that escalates instead of giving up (after Nav2's recovery behaviour tree).

The robot *makes no progress* when its reported cell has not changed for ``after_s``
seconds (counted from the last cell change or the end of the last recovery), or when it has
been pressed against a wall for ``contact_s``. Each time that happens a recovery runs, one
step further along the ladder than the last since the robot's last cell change:

1. **wait** ``wait_s`` standing still (a push passes, the estimate settles: Nav2's Wait);
2. **back up** in a straight line at half the top speed until ``backup_m`` from where it
   started (by its own estimate), for at most twice the time that should take (BackUp);
3. **rotate** in place towards the waypoint until it faces it within 0.1 rad, for at most
   the time of a half turn and one second (Spin);
4. **re-plan**: the planner decides again from the believed cell (the loop does it; it
   counts as a planner step);

then round again from 1. No phase lasts more than 10 s, and a robot that cannot move or
turn skips it, so a recovery always ends. A new cell change starts the ladder again at 1.

Time beyond ``after_s`` without a cell change is *stalled*; the trial ends ``stuck`` only
when its stalled time, summed over the trial, reaches ``budget_s``, whether or not
recoveries are ``enabled``, or when it has gone `apf_robot.params.MAX_STILL_S` (an hour)
without a cell change, whatever ``after_s`` and ``budget_s`` allow. Nav2 gives up after a
number of retries; a time budget is the same idea in a unit that does not depend on how long
each try takes.
"""

from __future__ import annotations

import math

from apf_robot.params import MAX_STILL_S, RecoveryParams, RobotParams
from apf_robot.robot.control import wrap

IDLE, WAITING, BACKING, TURNING = "idle", "waiting", "backing", "turning"
LADDER = ("wait", "back up", "rotate", "re-plan")  # the phases, in the order they escalate
FACING = 0.1  # rad: close enough to the waypoint's bearing to stop turning
PHASE_CAP_S = 10.0  # s: no phase of a recovery lasts longer, whatever the robot's limits


def backup_cap_s(params: RecoveryParams, robot: RobotParams) -> float:
    """The longest a back-up lasts (s): twice its length at half the top speed, capped."""
    speed = 0.5 * robot.max_speed
    allowed = 2.0 * params.backup_m / speed if speed > 0 else 0.0
    return min(allowed, PHASE_CAP_S)


def turn_cap_s(robot: RobotParams) -> float:
    """The longest a rotation lasts (s): a half turn at the top turn rate and 1 s, capped."""
    turn = math.pi / robot.max_turn_rate + 1.0 if robot.max_turn_rate > 0 else 0.0
    return min(turn, PHASE_CAP_S)


class Recovery:
    """The recovery state of one trial. Times in seconds (trial clock), lengths in metres."""

    def __init__(self, params: RecoveryParams, robot: RobotParams):
        self.params, self.robot = params, robot
        self.phase = IDLE
        self.rung = 0  # the next phase of the ladder (recoveries since the last cell change)
        self.count = 0  # recoveries in the trial
        self.quiet_since = 0.0  # last cell change or end of a recovery
        self.last_change = 0.0  # last cell change
        self.stalled_before = 0.0  # stalled time of the trial before the last cell change
        self._until = 0.0
        self._origin = (0.0, 0.0)

    @property
    def active(self) -> bool:
        return self.phase != IDLE

    def progress(self, t: float) -> None:
        """The reported cell changed at ``t``."""
        self.stalled_before += max(0.0, t - self.last_change - self.params.after_s)
        self.rung = 0
        self.quiet_since = self.last_change = t

    def stalled(self, t: float) -> float:
        """The trial's stalled time at ``t`` (s)."""
        return self.stalled_before + max(0.0, t - self.last_change - self.params.after_s)

    def spent(self, t: float) -> bool:
        """Whether the trial's recovery budget is spent at ``t``, or it has gone
        `MAX_STILL_S` without a cell change (whatever ``after_s`` and ``budget_s`` allow,
        as docs/promises.md promises): it ends ``stuck``."""
        return self.stalled(t) >= self.params.budget_s or t - self.last_change >= MAX_STILL_S

    def due(self, t: float, pressed_since: float | None) -> str | None:
        """Why the robot makes no progress at ``t``, or None when it does or recoveries are
        off (``pressed_since``: when its current wall contact began, or None)."""
        if self.active or not self.params.enabled:
            return None
        if pressed_since is not None and t - pressed_since >= self.params.contact_s:
            return "pressed against a wall"
        if t - self.quiet_since >= self.params.after_s:
            return f"no cell change for {t - self.quiet_since:.1f} s"
        return None

    def start(self, t: float, x: float, y: float) -> str:
        """Start the next recovery at ``t`` from the estimated position ``(x, y)``; its phase
        (one of `LADDER`). A ``re-plan`` ends at once: the caller decides again."""
        what = LADDER[self.rung % len(LADDER)]
        self.rung += 1
        self.count += 1
        if what == "wait":
            self.phase, self._until = WAITING, t + min(self.params.wait_s, PHASE_CAP_S)
        elif what == "back up":
            self.phase, self._origin = BACKING, (x, y)
            self._until = t + backup_cap_s(self.params, self.robot)
        elif what == "rotate":
            self.phase, self._until = TURNING, t + turn_cap_s(self.robot)
        else:
            self.quiet_since = t
        return what

    def command(
        self, t: float, pose: tuple[float, float, float], waypoint: tuple[float, float]
    ) -> tuple[float, float]:
        """The wheel rim speeds (m/s) of the running recovery at ``t``; ends it when done."""
        x, y, heading = pose
        r = self.robot
        if self.phase == WAITING and t < self._until:
            return 0.0, 0.0
        if self.phase == BACKING:
            backed = math.hypot(x - self._origin[0], y - self._origin[1])
            if backed < self.params.backup_m and t < self._until:
                return -0.5 * r.max_speed, -0.5 * r.max_speed
        if self.phase == TURNING and t < self._until:
            err = wrap(math.atan2(waypoint[1] - y, waypoint[0] - x) - heading)
            if abs(err) > FACING:
                half = 0.5 * r.wheel_separation * math.copysign(r.max_turn_rate, err)
                peak = min(abs(half), r.max_speed)
                return -math.copysign(peak, err), math.copysign(peak, err)
        self.phase = IDLE
        self.quiet_since = t
        return 0.0, 0.0
