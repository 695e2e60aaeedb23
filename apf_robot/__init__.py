"""apf-robot: reinforcement-learning navigation with an artificial potential field and a
virtual water-flow escape from local minima (the paper in ``docs/`` and the README).

The pieces, one module each: :mod:`~apf_robot.world` (world files), :mod:`~apf_robot.model`
(the tabular RL model), :mod:`~apf_robot.field` (eqs. 5-7), :mod:`~apf_robot.planner`
(eq. 8), :mod:`~apf_robot.experiments` (grid batches, Table 1), :mod:`~apf_robot.cli`.
"""

__version__ = "0.1.0"
