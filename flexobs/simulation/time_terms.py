"""Piecewise Chebyshev tables of a closed loop's time-only inputs.

With an affine controller, everything the closed-loop right-hand side needs that depends on time
alone, the controller's w(t) and the observer's qd, qd', qd'' (4 n numbers), is a smooth function
of t. :class:`TimeTable` replaces its exact evaluation (an RNEA-derivative call, two RNEA calls
and two reference evaluations, most of a right-hand-side call) by a Chebyshev interpolant per
window of the span, built on first use from exact values at the window's Chebyshev points.

A window's interpolant is kept only if, for every component, its last three Chebyshev
coefficients are below :data:`TAIL_TOLERANCE` times the scale of the component's block (the
largest value in the window of w, of qd, of qd' or of qd''): for a smooth function the neglected
tail is of that size, some 1e4 times below the integrator's default relative tolerance, and
about the rounding noise of the exact values (τd'' is a second difference). A window that fails
the test (a kink or a fast feature of a sampled reference) is evaluated exactly instead, as is
any time outside the span.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["TimeTable", "DEGREE", "TAIL_TOLERANCE", "WINDOW"]

#: Chebyshev degree per window.
DEGREE = 24
#: Window length [s].
WINDOW = 0.25
#: Largest size of the three highest coefficients, relative to their block's scale, for a window
#: to be tabulated.
TAIL_TOLERANCE = 1e-12


class TimeTable:
    """A lazily built piecewise Chebyshev table of ``function`` over [0, ``t_final``].

    Parameters
    ----------
    function : callable(t, out)
        Writes the exact values at time t [s] into ``out``, shape (m,).
    size : int
        m, the number of values [count].
    t_final : float
        End of the tabulated span [s].
    block : int
        The values come in blocks of this many of the same kind and unit (n: w, qd, qd', qd'')
        [count].
    """

    def __init__(
        self,
        function: Callable[[float, np.ndarray], None],
        size: int,
        t_final: float,
        block: int | None = None,
    ):
        self.function = function
        self.size = int(size)
        self.block = int(block or size)
        self.t_final = float(t_final)
        self.windows = max(1, math.ceil(self.t_final / WINDOW))
        self.width = self.t_final / self.windows
        k = np.arange(DEGREE + 1)
        theta = math.pi * (k + 0.5) / (DEGREE + 1)  # Chebyshev points of the first kind
        self._nodes = np.cos(theta)
        transform = np.cos(np.outer(k, theta)) * (2.0 / (DEGREE + 1))
        transform[0] *= 0.5
        self._transform = transform  # values at the nodes -> coefficients
        self._orders = k.astype(float)
        self._basis = np.zeros(DEGREE + 1)
        self._tables: list = [None] * self.windows  # None: not built; False: exact only
        self.exact_windows = 0
        self.exact_calls = 0

    def _build(self, index: int):
        start = index * self.width
        values = np.empty((DEGREE + 1, self.size))
        for j, x in enumerate(self._nodes):
            self.function(start + 0.5 * self.width * (x + 1.0), values[j])
        coefficients = self._transform @ values  # (DEGREE + 1, m)
        magnitude = np.max(np.abs(values), axis=0).reshape(-1, self.block)
        scale = np.repeat(np.max(magnitude, axis=1), self.block)
        tail = np.max(np.abs(coefficients[-3:]), axis=0)
        if np.all(tail <= TAIL_TOLERANCE * scale):
            table = np.ascontiguousarray(coefficients.T)  # (m, DEGREE + 1)
        else:
            table = False
            self.exact_windows += 1
        self._tables[index] = table
        return table

    def evaluate(self, t: float, out: np.ndarray) -> np.ndarray:
        """The values at ``t`` [s] into ``out`` (m,): from the table, or exact where untabulated.

        Parameters
        ----------
        t : float
            Time [s].
        out : numpy.ndarray, shape (m,)
            Where to write the values, in the units ``function`` gives them [various].
        """
        index = int(t / self.width) if 0.0 <= t <= self.t_final else -1
        if index == self.windows:
            index -= 1
        table = self._tables[index] if index >= 0 else False
        if table is None:
            table = self._build(index)
        if table is False:
            self.exact_calls += 1
            self.function(t, out)
            return out
        x = (t - index * self.width) * (2.0 / self.width) - 1.0
        # T_k(x) = cos(k arccos x)
        np.multiply(self._orders, math.acos(min(1.0, max(-1.0, x))), out=self._basis)
        np.cos(self._basis, out=self._basis)
        return np.dot(table, self._basis, out=out)
