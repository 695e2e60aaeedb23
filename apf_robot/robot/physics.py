"""Top-down rigid-body physics of a differential-drive robot (pymunk 7).

No gravity; metre units (``collision_slop`` 0.01 m); a fixed step. Walls are static
segments built in a fixed order from the shapely rings; the door's segments are kept apart
so they can be removed when the robot takes the key.

The robot is a dynamic disc driven through a kinematic *control body*, pymunk's own
top-down pattern (``examples/tank.py``): a ``PivotJoint`` (no bias, a force cap standing for
floor friction) makes the disc follow the control body's velocity, a ``GearJoint`` its
turn rate. Each step the control body gets the differential drive's (v, omega) along the
disc's heading. Wall contacts stay hard because the disc itself is dynamic.

**No tunnelling.** pymunk detects a contact only once the shapes overlap, so a disc that
moves far in one step (a violent push) can sink deep into a wall or cross it. Each physics
step in which the disc would move more than `SPLIT_ABOVE` (so not at the robot's own
top speed) is split into equal substeps, as many as it takes for the disc to move at most
`TRAVEL` (and half its radius) per substep at its speed when the step begins, up to
`MAX_SPLIT`. A disc faster than that resolves (23 m/s for the default robot), or
one the contact solver speeds up within a step beyond what its substeps resolve (a kick
seen when a squeezed disc is solved in very short substeps), is slowed to that speed; each
such clip is counted in ``speed_clips``. ``max_penetration_m`` is
the deepest overlap of the disc with a wall or the door that pymunk reported (its contact
depth).
"""

from __future__ import annotations

import math

import pymunk

from apf_robot.params import RobotParams
from apf_robot.robot.geometry import ContinuousWorld

ROBOT, WALL, DOOR, MOVER = 1, 2, 3, 4
SLOP = 0.002  # m: the overlap pymunk leaves uncorrected (a resting contact's depth)
TRAVEL = 0.003  # m: the farthest the disc moves in one substep of a split step
SPLIT_ABOVE = 0.004  # m: a step is split when the disc would move farther (0.22 m/s: 3.7 mm)
MAX_SPLIT = 128  # substeps per physics step at most


class Physics:
    """One pymunk space holding the walls, the door and the robot.

    ``collisions`` counts new robot-obstacle contacts (each a hit, the obstacle reward of the
    RL model). All units SI: metres, seconds, radians.
    """

    def __init__(
        self,
        world: ContinuousWorld,
        robot: RobotParams,
        pose: tuple[float, float, float],
        dt: float = 1 / 60,
    ):
        self.dt = dt
        self.robot = robot
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.collision_slop = SLOP
        space.iterations = 20
        # kept by their end points, so a change within the trial (`rebuild`) replaces only
        # the segments it changes
        self.wall_shapes = {ab: _segment(space, ab, WALL) for ab in world.wall_segments()}
        space.add(*self.wall_shapes.values())
        self.door_keys = world.door_segments()
        self.door_shapes = [_segment(space, ab, DOOR) for ab in self.door_keys]
        space.add(*self.door_shapes)
        self.door_open = False

        body = pymunk.Body(robot.mass, pymunk.moment_for_circle(robot.mass, 0, robot.radius))
        body.position = pose[0], pose[1]
        body.angle = pose[2]
        disc = pymunk.Circle(body, robot.radius)
        disc.collision_type = ROBOT
        disc.friction = 0.0
        control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        control.position = body.position
        control.angle = body.angle  # the gear joint holds their angle difference at 0
        pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
        pivot.max_bias = 0.0
        pivot.max_force = 20.0 * robot.mass  # N: friction-like cap on the drive force
        gear = pymunk.GearJoint(control, body, 0.0, 1.0)
        gear.error_bias = 0.0
        gear.max_bias = robot.max_turn_rate
        gear.max_force = 5.0 * robot.mass  # N m
        space.add(body, disc, control, pivot, gear)
        self.space, self.body, self.control = space, body, control

        self.collisions = 0
        self._contacts = 0
        self.max_penetration_m = 0.0
        self.speed_clips = 0
        self.travel = min(TRAVEL, 0.5 * robot.radius)
        self.split_above = min(SPLIT_ABOVE, 0.5 * robot.radius)

        def begin(arbiter, space, data):
            if self._contacts == 0:
                self.collisions += 1
            self._contacts += 1

        def pre_solve(arbiter, space, data):
            for p in arbiter.contact_point_set.points:
                if -p.distance > self.max_penetration_m:
                    self.max_penetration_m = -p.distance

        def separate(arbiter, space, data):
            self._contacts = max(0, self._contacts - 1)

        for other in (WALL, DOOR):
            space.on_collision(ROBOT, other, begin=begin, pre_solve=pre_solve, separate=separate)
        self.clock = 0.0  # s: the space's own time, for the movers' paths (kept with movers)
        self.movers: list = []  # (Mover, its kinematic body)
        self.mover_contacts = 0
        self.mover_clock: list[float] = []  # s: each mover's time along its path
        self.mover_waits = 0  # physics steps a mover waited for the robot (summed)

    def add_movers(self, movers) -> None:
        """Put ``movers`` (`apf_robot.maze.movers.Mover`) in the space as kinematic discs at
        their paths' first points. Each step moves them along their paths exactly (their
        velocity set to reach the next position), and the robot cannot push them; a mover
        about to run into the robot waits (`_advance`), so contacts are the robot's. Each
        new robot-mover contact counts in ``mover_contacts`` (not in ``collisions``, the
        walls')."""
        for m in movers:
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            body.position = m.position(self.clock)
            disc = pymunk.Circle(body, m.radius_m)
            disc.collision_type = MOVER
            disc.friction = 0.0
            self.space.add(body, disc)
            self.movers.append((m, body))
            self.mover_clock.append(self.clock)
        if movers:

            def touch(arbiter, space, data):
                self.mover_contacts += 1

            self.space.on_collision(ROBOT, MOVER, begin=touch)

    def mover_discs(self) -> list[tuple[float, float, float]]:
        """``(x, y, radius)`` of every mover now (m)."""
        return [(b.position.x, b.position.y, m.radius_m) for m, b in self.movers]

    def _advance(self, h: float) -> None:
        """One pymunk step of ``h`` seconds, the movers driven along their paths. A mover
        whose next position would overlap the robot's disc waits (its path's clock stops,
        counted in ``mover_waits``): a kinematic body pushes with no force limit, and one
        that squeezed the robot against a wall would crush it (the solver's speeds explode)."""
        rx, ry = self.body.position
        for i, (m, b) in enumerate(self.movers):
            t = self.mover_clock[i]
            nx, ny = m.position(t + h)
            if math.hypot(nx - rx, ny - ry) < m.radius_m + self.robot.radius:
                b.velocity = (0.0, 0.0)
                self.mover_waits += 1
                continue
            b.position = m.position(t)
            b.velocity = ((nx - b.position.x) / h, (ny - b.position.y) / h)
            self.mover_clock[i] = t + h
        self.space.step(h)
        self.clock += h

    def rebuild(self, world: ContinuousWorld) -> None:
        """Make the static shapes those of ``world`` (an ``at_time_s`` event within a
        trial, `apf_robot.robot.changing.change_now`): the wall segments only ``world`` has
        are added, those it lacks removed, the others kept (so a contact with them goes on,
        not counted again); the door's likewise, but kept out of the space while the door is
        open. A removed segment the robot touches ends its contact (pymunk's ``separate``);
        an added one it touches counts as a new contact at the next step."""
        new = world.wall_segments()
        gone = [ab for ab in self.wall_shapes if ab not in set(new)]
        if gone:
            self.space.remove(*(self.wall_shapes.pop(ab) for ab in gone))
        added = [ab for ab in new if ab not in self.wall_shapes]
        for ab in added:
            self.wall_shapes[ab] = _segment(self.space, ab, WALL)
        if added:
            self.space.add(*(self.wall_shapes[ab] for ab in added))
        keys = world.door_segments()
        if keys != self.door_keys:
            if not self.door_open and self.door_shapes:
                self.space.remove(*self.door_shapes)
            self.door_keys = keys
            self.door_shapes = [_segment(self.space, ab, DOOR) for ab in keys]
            if not self.door_open and self.door_shapes:
                self.space.add(*self.door_shapes)

    def open_door(self) -> None:
        if not self.door_open and self.door_shapes:
            self.space.remove(*self.door_shapes)
        self.door_open = True

    @property
    def pose(self) -> tuple[float, float, float]:
        """``(x, y, heading)`` in metres and radians."""
        p = self.body.position
        return p.x, p.y, self.body.angle

    @property
    def in_contact(self) -> bool:
        """Whether the robot touches a wall or the door now."""
        return self._contacts > 0

    def push(self, jx: float, jy: float) -> None:
        """An impulse ``(jx, jy)`` (N s) at the robot's centre: someone bumps into it."""
        self.body.apply_impulse_at_world_point((jx, jy), self.body.position)

    def step(self, left: float, right: float, substeps: int = 1) -> tuple[float, float]:
        """Advance ``substeps`` fixed steps with wheel rim speeds ``left``, ``right`` (m/s),
        each clipped to the robot's limit. Returns the body motion ``(v, omega)`` they
        drove (`drive`): the wheels' odometry, so the estimator need not compute it
        again."""
        v, omega = drive(left, right, self.robot)
        body, control, dt, travel = self.body, self.control, self.dt, self.travel
        # without movers a substep is pymunk's step alone: `_advance` reads the disc's
        # position (a Vec2d) and updates the movers' clock, about an eighth of a control
        # tick's instructions, for nothing
        advance = self._advance if self.movers else self.space.step
        top = MAX_SPLIT * travel / dt  # m/s: the fastest the substeps resolve
        for _ in range(substeps):
            a = body.angle
            control.velocity = (v * math.cos(a), v * math.sin(a))
            control.angular_velocity = omega
            vx, vy = body.velocity
            if max(math.hypot(vx, vy), abs(v)) * dt <= self.split_above:  # the usual case
                advance(dt)
                continue
            # equal substeps sized from the speed now; should the solver speed the disc up
            # beyond what they resolve, it is slowed back (counted)
            n = math.ceil(max(math.hypot(vx, vy), abs(v)) * dt / travel)
            if n > MAX_SPLIT:
                self._clip(top)
                n = MAX_SPLIT
            h = dt / n
            limit = travel / h
            for _ in range(n):
                advance(h)
                vx, vy = body.velocity
                if vx * vx + vy * vy > limit * limit:
                    self._clip(limit)
        return v, omega

    def _clip(self, top: float) -> None:
        """Slow the disc to ``top`` m/s (faster than its substeps resolve): counted."""
        vx, vy = self.body.velocity
        speed = math.hypot(vx, vy)
        if speed > top:
            self.body.velocity = (vx * top / speed, vy * top / speed)
            self.speed_clips += 1


def _segment(space: pymunk.Space, ab: tuple, kind: int) -> pymunk.Segment:
    """A static segment of collision type ``kind`` (not yet added to ``space``)."""
    seg = pymunk.Segment(space.static_body, ab[0], ab[1], 0.0)
    seg.collision_type = kind
    seg.friction = 0.0
    return seg


def drive(left: float, right: float, robot: RobotParams) -> tuple[float, float]:
    """The body motion ``(v, omega)`` (m/s, rad/s) of wheel rim speeds ``left``, ``right``,
    each clipped to ``max_speed``, the turn rate clipped to ``max_turn_rate``."""
    lim = robot.max_speed
    left = min(max(left, -lim), lim)
    right = min(max(right, -lim), lim)
    tr = robot.max_turn_rate
    omega = min(max((right - left) / robot.wheel_separation, -tr), tr)
    return 0.5 * (left + right), omega
