"""A one-dimensional discounted LQR as a gymnasium env, with its exact solution (for tests of QuadraticQ).

Dynamics ``x' = a x + b u``, reward ``-(q x^2 + r u^2)``, discount ``gamma``, no noise. With an unbounded
action the optimal policy is the linear feedback ``u = -K x`` from the discounted Riccati equation

    P = q + gamma a^2 P - (gamma a b P)^2 / (r + gamma b^2 P),   K = gamma a b P / (r + gamma b^2 P),

and ``Q*(x, u) = -(r + gamma b^2 P) (u + K x)^2 - P x^2`` is exactly the quadratic form of eq. (7) with
``A = -(r + gamma b^2 P)``, ``B = -K x``, ``C = -P x^2``. The action box ``[-u_max, u_max]`` only binds for
``|x| > u_max / K``; from ``|x| <= u_max / K`` the optimal closed loop ``x' = (a - b K) x`` never leaves
that region when ``|a - b K| < 1``, so there the linear feedback is also optimal for the boxed problem.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces


@dataclass(frozen=True)
class LQRSolution:
    """Exact solution of the discounted scalar LQR.

    :param p: value coefficient, ``V(x) = -p x^2``
    :param k: optimal gain, ``u* = -k x``
    :param a_coef: curvature of Q in u, ``A = -(r + gamma b^2 p)``
    """

    p: float
    k: float
    a_coef: float


def solve_discounted_lqr(a: float, b: float, q: float, r: float, gamma: float) -> LQRSolution:
    """Solve the scalar discounted Riccati equation by fixed-point iteration.

    :param a: state transition coefficient
    :param b: input coefficient
    :param q: state cost weight (> 0)
    :param r: input cost weight (> 0)
    :param gamma: discount factor in (0, 1)
    :return: the exact ``P``, ``K`` and Q curvature
    """
    p = q
    for _ in range(100_000):
        p_next = q + gamma * a * a * p - (gamma * a * b * p) ** 2 / (r + gamma * b * b * p)
        if abs(p_next - p) < 1e-14:
            p = p_next
            break
        p = p_next
    k = gamma * a * b * p / (r + gamma * b * b * p)
    return LQRSolution(p=p, k=k, a_coef=-(r + gamma * b * b * p))


class ScalarLQREnv(gym.Env[np.ndarray, np.ndarray]):
    """``x' = a x + b u`` with reward ``-(q x^2 + r u^2)``; episodes are truncated after ``horizon`` steps.

    :param a: state transition coefficient
    :param b: input coefficient
    :param q: state cost weight
    :param r: input cost weight
    :param u_max: action bound, the action space is ``[-u_max, u_max]``
    :param x0_max: initial state drawn uniformly from ``[-x0_max, x0_max]``
    :param horizon: episode length (truncation, bootstrapped by SB3) [steps]
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        a: float = 1.0,
        b: float = 1.0,
        q: float = 1.0,
        r: float = 1.0,
        u_max: float = 2.0,
        x0_max: float = 2.0,
        horizon: int = 10,
    ) -> None:
        self.a, self.b, self.q, self.r = a, b, q, r
        self.x0_max, self.horizon = x0_max, horizon
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(-u_max, u_max, shape=(1,), dtype=np.float32)
        self._x = 0.0
        self._t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._x = float(self.np_random.uniform(-self.x0_max, self.x0_max))
        self._t = 0
        return np.array([self._x], dtype=np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        u = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], *self._bounds()))
        reward = -(self.q * self._x**2 + self.r * u**2)
        self._x = self.a * self._x + self.b * u
        self._t += 1
        return np.array([self._x], dtype=np.float32), reward, False, self._t >= self.horizon, {}

    def _bounds(self) -> tuple[float, float]:
        return float(self.action_space.low[0]), float(self.action_space.high[0])
