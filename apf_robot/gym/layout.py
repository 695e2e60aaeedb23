"""One MiniGrid layout for every episode: what "the layout fixed by ``reset(seed=s)``" means
for a learner that resets many times (Stable-Baselines3's vectorised envs reset each episode,
with seeds of their own).

[`FixedLayout`][apf_robot.gym.layout.FixedLayout] resets the env with the layout's seed
every time, then gives the env's ``np_random`` the seed the caller passed (or, without one,
the generator it had before), so the seed contract Gymnasium's ``check_env`` checks holds
while the grid stays the same. MiniGrid's ``ReseedWrapper`` fixes the layout too, but
ignores the caller's seed (with a warning at every seeded reset), which ``check_env``
refuses. MiniGrid's steps draw nothing from ``np_random`` (its worlds are deterministic), so
only the layout depends on the seed.
"""

from __future__ import annotations

from typing import Any

import gymnasium
from gymnasium.utils import seeding

from apf_robot.errors import ArgumentError


class FixedLayout(
    gymnasium.Wrapper,
    gymnasium.utils.RecordConstructorArgs,
):
    """Every reset gives the layout of ``env.reset(seed=layout_seed)``.

    Args:
        env: a MiniGrid env (any wrappers).
        layout_seed: the seed whose layout every episode has, ``>= 0``.

    Raises:
        ArgumentError: a ``layout_seed`` that is not a non-negative integer.
    """

    def __init__(self, env: gymnasium.Env[Any, Any], layout_seed: int) -> None:
        if isinstance(layout_seed, bool) or not isinstance(layout_seed, int) or layout_seed < 0:
            raise ArgumentError(f"layout_seed: must be an integer >= 0, not {layout_seed!r}")
        gymnasium.utils.RecordConstructorArgs.__init__(self, layout_seed=layout_seed)
        gymnasium.Wrapper.__init__(self, env)
        self.layout_seed = layout_seed

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        u = self.env.unwrapped
        before = u._np_random  # None before the first reset
        obs, info = self.env.reset(seed=self.layout_seed, options=options)
        if seed is not None:
            u._np_random, u._np_random_seed = seeding.np_random(seed)
        elif before is not None:
            u._np_random = before
        return obs, info
