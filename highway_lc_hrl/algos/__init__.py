"""Learning algorithms, as Stable-Baselines3 algorithms. Nothing here imports highway-env.

* :class:`~highway_lc_hrl.algos.quadratic_q.QuadraticQ`: Q-learning with the quadratic Q-function of
  eq. (7) (the adjustment layer of section III.B).
"""

from highway_lc_hrl.algos.quadratic_q import QuadraticQ

__all__ = ["QuadraticQ"]
