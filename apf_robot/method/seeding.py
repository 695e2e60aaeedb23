"""One seed per run; every random stream derives from it by a fixed spawn key.

Simulation ``i`` of a run seeded ``seed`` owns the streams ``(i, purpose)``. The keys are
explicit (not the order of ``spawn`` calls), so a stream is the same whichever mode, batch
size or code path asks for it: the planner of simulation 3 draws the same numbers in a grid
batch of 100 and in a lone robot run.
"""

from __future__ import annotations

import numpy as np

PLANNER = 0  # tie-breaking in the water-flow planner
RANDOM_WALK = 1  # the random-walk baseline's actions
PHYSICS = 2  # anything a physics or noise model may draw
Q_LEARNING = 3  # the Q-learning baseline: exploration and greedy tie-breaking
LRTA_STAR = 4  # the LRTA* baselines: tie-breaking between equally good successors
LIDAR = 5  # the lidar's range noise (part 0) and dropouts (part 1)
LOCALIZATION = 6  # the robot's particle filter: its cloud, motion draws and resampling
DSTAR_LITE = 7  # D* Lite: drawn one per decision and unused (its tie rule is the action order)
# The plain potential-field baseline (steepest descent, no water) draws from PLANNER: it is
# the water-flow planner's own tie-breaking on the same field, so with the same seed it takes
# exactly the method's first-trial path up to the method's first filled minimum.


def stream(seed: int, simulation: int, purpose: int) -> np.random.Generator:
    """The generator of ``purpose`` for simulation ``simulation`` (0-based) of run ``seed``."""
    ss = np.random.SeedSequence(seed, spawn_key=(simulation, purpose))
    return np.random.Generator(np.random.PCG64(ss))


def substream(seed: int, simulation: int, purpose: int, part: int) -> np.random.Generator:
    """Part ``part`` of stream ``purpose``: independent generators for the components of one
    purpose (the noise model's wheels, bias, sensing and pushes), so that switching one
    component on does not shift another's numbers."""
    ss = np.random.SeedSequence(seed, spawn_key=(simulation, purpose, part))
    return np.random.Generator(np.random.PCG64(ss))


def streams(seed: int, simulations: int, purpose: int) -> list[np.random.Generator]:
    return [stream(seed, i, purpose) for i in range(simulations)]
