"""How a trial ends, and what a run of trials adds up to: the one home of outcome names.

- ``reached``: the goal (with the key, in a key world);
- ``step_limit``: the trial's limit on decisions ran out;
- ``time_limit``: (robot) the limit on simulated time ran out;
- ``stuck``: (robot) the trial's recovery time budget (``[recovery] budget_s``) is spent;
- ``local_minimum``: (plain potential-field descent) stopped at the first local minimum;
- ``failed``: the trial entered a punishing terminal state, a model's ``failure`` state
  (MiniGrid's lava, `apf_robot.method.model.TabularModel.failure`): a learner that
  steps in (Q-learning while it learns, a random walk) ends the trial there; a path played
  back in MiniGrid ends the same way
  ([`apf_robot.gym.minigrid.minigrid_replay`][apf_robot.gym.minigrid.minigrid_replay]).
  `converged_trial` counts it as not reached.
"""

from __future__ import annotations

import numpy as np

REACHED = "reached"
STEP_LIMIT = "step_limit"
TIME_LIMIT = "time_limit"
STUCK = "stuck"
LOCAL_MINIMUM = "local_minimum"
FAILED = "failed"
OUTCOMES = (REACHED, STEP_LIMIT, TIME_LIMIT, STUCK, LOCAL_MINIMUM, FAILED)


def converged_trial(steps: np.ndarray, reached: np.ndarray, optimal: int | None) -> int | None:
    """The first trial (1-based) from which every later trial reached the goal in ``optimal``
    steps, or None. ``steps`` and ``reached`` are one simulation's ``(trials,)`` arrays."""
    if optimal is None:
        return None
    steps, reached = np.asarray(steps), np.asarray(reached, dtype=bool)
    good = reached & (steps == optimal)
    if not good.size or not good[-1]:
        return None
    bad = np.flatnonzero(~good)
    return int(bad[-1]) + 2 if bad.size else 1
