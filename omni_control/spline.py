"""The clamped cubic spline a TRAJECTORY goal follows (position and velocity at any time).

A TRAJECTORY ``MotionGoal`` gives timed waypoints; the controller tracks the C2 cubic through
them that starts and ends at rest (first derivative 0 at both ends: "clamped"), the curve
``scipy.interpolate.CubicSpline(t, y, bc_type="clamped")`` gives (the tests check the two
against each other). It is written out here, not taken from scipy, because importing
``scipy.interpolate`` cost every robot's process 0.32 s of its 0.58 s of imports at start-up
(``python -X importtime``, this machine), and a robot's process runs one controller.

Per axis, with knots t_0 < ... < t_n, steps h_i = t_{i+1} - t_i and second derivatives M_i:
interior rows h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (d_i - d_{i-1}) with
slopes d_i = (y_{i+1} - y_i) / h_i; clamped ends 2 h_0 M_0 + h_0 M_1 = 6 d_0 and
h_{n-1} M_{n-1} + 2 h_{n-1} M_n = -6 d_{n-1}. Before t_0 and after t_n the end pieces extend
(as scipy's ``extrapolate=True``).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

import numpy as np

__all__ = ["ClampedCubic"]


class ClampedCubic:
    """The clamped cubic spline through ``(t[i], y[i])``; ``t`` strictly increasing, at least
    two knots (ValueError otherwise)."""

    def __init__(self, t: Sequence[float], y: Sequence[float]) -> None:
        n = len(t) - 1
        if n < 1 or len(y) != n + 1:
            raise ValueError(f"a clamped cubic needs >= 2 knots and one value per knot, not "
                             f"{len(t)} knots and {len(y)} values")
        h = [t[i + 1] - t[i] for i in range(n)]
        if not all(step > 0.0 for step in h):
            raise ValueError("the knots of a clamped cubic must strictly increase")
        d = [(y[i + 1] - y[i]) / h[i] for i in range(n)]
        a = np.zeros((n + 1, n + 1))
        rhs = np.zeros(n + 1)
        a[0, 0], a[0, 1], rhs[0] = 2.0 * h[0], h[0], 6.0 * d[0]
        for i in range(1, n):
            a[i, i - 1], a[i, i], a[i, i + 1] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
            rhs[i] = 6.0 * (d[i] - d[i - 1])
        a[n, n - 1], a[n, n], rhs[n] = h[n - 1], 2.0 * h[n - 1], -6.0 * d[n - 1]
        self.t = [float(v) for v in t]
        self.y = [float(v) for v in y]
        self.h = h
        self.m = [float(v) for v in np.linalg.solve(a, rhs)]

    def _piece(self, s: float) -> tuple[int, float, float]:
        """The piece ``s`` is on (the first or last beyond the knots) and its a, b."""
        i = min(max(bisect.bisect_right(self.t, s) - 1, 0), len(self.h) - 1)
        return i, self.t[i + 1] - s, s - self.t[i]

    def value(self, s: float) -> float:
        i, a, b = self._piece(s)
        h, m0, m1 = self.h[i], self.m[i], self.m[i + 1]
        return (m0 * a ** 3 + m1 * b ** 3) / (6.0 * h) \
            + (self.y[i] / h - m0 * h / 6.0) * a + (self.y[i + 1] / h - m1 * h / 6.0) * b

    def slope(self, s: float) -> float:
        """The first derivative at ``s``."""
        i, a, b = self._piece(s)
        h, m0, m1 = self.h[i], self.m[i], self.m[i + 1]
        return (m1 * b * b - m0 * a * a) / (2.0 * h) \
            - (self.y[i] / h - m0 * h / 6.0) + (self.y[i + 1] / h - m1 * h / 6.0)
