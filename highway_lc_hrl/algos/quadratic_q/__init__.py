"""QuadraticQ: the quadratic Q-function of Shi et al. (2019), eq. (7), as a Stable-Baselines3 algorithm.

``Q(s, a) = A(s) (B(s) - a)^2 + C(s)`` with ``A <= 0``, so the greedy action is ``B(s)`` in closed form.
Independent of highway-env: usable on any gymnasium env with a bounded ``Box`` action space.
"""

from highway_lc_hrl.algos.quadratic_q.policies import MlpPolicy, QuadraticQNetwork, QuadraticQPolicy
from highway_lc_hrl.algos.quadratic_q.quadratic_q import MAX_ACTION_MAGNITUDE, NonFiniteError, QuadraticQ

__all__ = [
    "MAX_ACTION_MAGNITUDE",
    "MlpPolicy",
    "NonFiniteError",
    "QuadraticQ",
    "QuadraticQNetwork",
    "QuadraticQPolicy",
]
