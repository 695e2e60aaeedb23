"""Gymnasium both ways (the ``gym`` extra; gymnasium is imported only in this package).

- [`from_gymnasium`][apf_robot.gym.adapter.from_gymnasium]: a deterministic grid toy-text
  environment (FrozenLake, CliffWalking) as a [`TabularModel`][apf_robot.method.model.TabularModel]
  ([`apf_robot.gym.adapter`][apf_robot.gym.adapter]);
- ``apf_robot/Maze-v0`` and ``apf_robot/Robot-v0``: our worlds as environments
  (`apf_robot.gym.envs`), made known to ``gymnasium.make`` when this package is imported
  (``import apf_robot.gym``, or ``gymnasium.make("apf_robot.gym:apf_robot/Maze-v0")``, which
  imports it). Gymnasium 1.x has no plugin entry point, and ``import apf_robot`` imports no
  optional library, so registration waits for this import;
- [`MultiRobotEnv`][apf_robot.gym.multi.MultiRobotEnv]: a world's team of robots as a
  PettingZoo ``ParallelEnv`` (`apf_robot.gym.multi`, which imports pettingzoo when first
  asked for);
- [`PotentialShaping`][apf_robot.gym.shaping.PotentialShaping]: the learned field as a
  potential for reward shaping (`apf_robot.gym.shaping`).
"""

from __future__ import annotations

try:
    import gymnasium
except ModuleNotFoundError as err:  # one line naming the fix, not numpy's or gymnasium's
    if err.name != "gymnasium":
        raise
    raise ModuleNotFoundError(
        "apf_robot.gym needs gymnasium, which is not installed: pip install 'apf-robot[gym]'",
        name="gymnasium",
    ) from None

from apf_robot.gym.adapter import from_gymnasium
from apf_robot.gym.shaping import PotentialShaping
from apf_robot.params import TRIAL_STEPS

MAZE_ID = "apf_robot/Maze-v0"
ROBOT_ID = "apf_robot/Robot-v0"


def register() -> None:
    """Register ``apf_robot/Maze-v0`` and ``apf_robot/Robot-v0``; calling it again is a no-op."""
    envs = (
        (MAZE_ID, "apf_robot.gym.envs:MazeEnv", TRIAL_STEPS),
        (ROBOT_ID, "apf_robot.gym.envs:RobotEnv", 20_000),  # 20000 x 0.05 s = 1000 s
    )
    for env_id, entry_point, steps in envs:
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=entry_point,
                max_episode_steps=steps,
                kwargs={"world": "key_door"},
            )


register()


def __getattr__(name: str) -> object:
    if name == "MultiRobotEnv":  # pettingzoo is imported only when the team env is asked for
        from apf_robot.gym.multi import MultiRobotEnv

        return MultiRobotEnv
    raise AttributeError(f"module 'apf_robot.gym' has no attribute {name!r}")


__all__ = [
    "MAZE_ID",
    "ROBOT_ID",
    "MultiRobotEnv",
    "PotentialShaping",
    "from_gymnasium",
    "register",
]
