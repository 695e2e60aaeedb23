"""An imperfect robot: what its wheels, its localization and the people around it do to it.

`Noise` draws, for one simulation, everything the ``[noise]`` table asks for:

- **wheel speed** (``wheel_speed``): each wheel turns at ``commanded * (1 + e)``, ``e ~
  N(0, wheel_speed^2)`` drawn per wheel and control tick: the multiplicative model of
  Probabilistic Robotics' velocity motion model, per wheel instead of per (v, omega);
- **wheel bias** (``wheel_bias``): per trial, ``b ~ N(0, wheel_bias^2)``; the right wheel
  turns ``(1 + b/2)`` and the left ``(1 - b/2)`` times as fast (a slightly flat tyre: the
  robot curves), like UMBmark's unequal wheel diameters;
- **localization** (``pose``, ``heading``): every control tick the robot measures its position
  with ``N(0, pose^2)`` error per axis (metres) and its heading with ``N(0, heading^2)``
  (radians); `apf_robot.robot.estimate` turns the measurements into the pose it acts on;
- **pushes** (``push_rate``, ``push_impulse``): a Poisson process of ``push_rate`` pushes per
  simulated minute; each is an impulse of ``push_impulse`` N s at the robot's centre, in a
  uniformly random direction.

Every number comes from the simulation's physics stream (`seeding.PHYSICS`), one
sub-stream per component ([`seeding.substream`][apf_robot.method.seeding.substream]), never from the
planner's stream: noise never changes which random numbers the planner sees, and switching one
component on does not change another's draws. With every key 0 nothing is drawn and nothing is
changed."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from apf_robot.method import seeding
from apf_robot.params import NoiseParams

WHEELS, BIAS, SENSING, PUSHES = 0, 1, 2, 3  # sub-streams of the physics stream
BLOCK = 4096  # draws are made in blocks: the same numbers as one at a time, far cheaper


def _normals(gen: np.random.Generator, width: int) -> Iterator[tuple[float, ...]]:
    """Standard normal draws, ``width`` per ``next()``, from ``gen`` in blocks (a generator:
    resuming it costs less than a method call, and it runs every control tick).

    A block is one flat list of floats, handed out ``width`` at a time by ``zip``, not a
    list of ``BLOCK`` small lists: floats are not tracked by Python's garbage collector,
    and ``zip`` reuses its tuple, so a block allocates no container per tick. The small
    lists (two blocks of 4,096 each per 4,096 ticks with pose noise) lived long enough to be
    promoted, and so made about 100 young, 9 middle and one full collection of the whole
    heap per 40,000 ticks (docs/speed.md). The numbers are the same, in the same order."""
    while True:
        block = iter(gen.standard_normal((BLOCK, width)).ravel().tolist())
        yield from zip(*([block] * width), strict=True)  # BLOCK * width floats


class Noise:
    """The noise of simulation ``simulation`` of run ``seed``; one object across its trials."""

    def __init__(self, params: NoiseParams, seed: int, simulation: int):
        self.params = params
        p = params
        self.wheels_on = p.wheel_speed > 0 or p.wheel_bias > 0
        self.sensing_on = p.pose > 0 or p.heading > 0
        self.pushes_on = p.push_rate > 0 and p.push_impulse > 0
        self._wheels = _normals(seeding.substream(seed, simulation, seeding.PHYSICS, WHEELS), 2)
        self._bias = seeding.substream(seed, simulation, seeding.PHYSICS, BIAS)
        self._sense = _normals(seeding.substream(seed, simulation, seeding.PHYSICS, SENSING), 3)
        self._push = seeding.substream(seed, simulation, seeding.PHYSICS, PUSHES)
        self.left_gain = self.right_gain = 1.0
        self.next_push = math.inf

    def start_trial(self, t: float = 0.0) -> None:
        """Draw the trial's wheel bias and its first push time (``t`` seconds, trial clock)."""
        p = self.params
        if p.wheel_bias > 0:
            b = float(self._bias.standard_normal()) * p.wheel_bias
            self.left_gain, self.right_gain = 1.0 - b / 2, 1.0 + b / 2
        if self.pushes_on:
            self.next_push = t + float(self._push.exponential(60.0 / p.push_rate))

    def wheels(self, left: float, right: float) -> tuple[float, float]:
        """The wheel rim speeds (m/s) the robot actually gets for the commanded ones."""
        if not self.wheels_on:
            return left, right
        el, er = next(self._wheels)
        s = self.params.wheel_speed
        return (left * (1.0 + s * el) * self.left_gain, right * (1.0 + s * er) * self.right_gain)

    def measure(self, x: float, y: float, heading: float) -> tuple[float, float, float]:
        """A position (m) and heading (rad) measurement of the true pose."""
        ex, ey, eh = next(self._sense)
        p = self.params
        return x + p.pose * ex, y + p.pose * ey, heading + p.heading * eh

    def pushes(self, t: float) -> list[tuple[float, float]]:
        """The impulses ``(jx, jy)`` (N s) of every push due by time ``t`` (trial clock)."""
        out = []
        while t >= self.next_push:
            angle = float(self._push.uniform(0.0, 2.0 * math.pi))
            j = self.params.push_impulse
            out.append((j * math.cos(angle), j * math.sin(angle)))
            self.next_push += float(self._push.exponential(60.0 / self.params.push_rate))
        return out
