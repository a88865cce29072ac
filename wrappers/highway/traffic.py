"""Seeded, endless traffic for one lane, generated lazily in the agent's frame of reference.

Every other car keeps its lane at its own constant speed, slower than the agent, so in
the agent's frame each car only moves backwards, at its *closing speed* (agent speed
minus car speed). The traffic of a lane is a stationary spatial Poisson process of cars
(``density`` cars per metre) with independent speeds drawn uniformly from a range. Such a
process can be produced lazily and exactly:

- at the start, a Poisson number of cars placed uniformly over the visible window, with
  uniform speeds;
- afterwards, cars enter at the front edge of the window as a Poisson process in *time*
  with rate ``density * mean(closing speed)``; the closing speed of an entering car is
  size-biased (density proportional to the closing speed), because faster-closing cars
  cross the edge more often.

So the traffic keeps coming for as long as an episode runs, memory stays bounded, and the
draws depend only on the generator (never on what the agent does): the same seed gives
the same traffic. Driving straight in one lane, the expected fraction of time in contact
with a car is ``1 - exp(-density * 2 * car_length)``.

Example:
    >>> import numpy as np
    >>> s = TrafficStream(2, np.random.default_rng(0), density=0.03, closing_speed=(9.0, 18.0),
    ...                   ahead_m=150.0, behind_m=100.0)
    >>> x0, v0 = s.initial_cars()
    >>> bool(np.all((x0 >= -100.0) & (x0 <= 150.0))), bool(np.all((v0 >= 9.0) & (v0 <= 18.0)))
    (True, True)
    >>> t, v = s.arrivals_until(10.0)
    >>> bool(np.all(np.diff(t) >= 0)) and bool(np.all(t <= 10.0))
    True
"""

from __future__ import annotations

import numpy as np

__all__ = ["TrafficStream"]


class TrafficStream:
    """Lazy Poisson traffic of one lane, seen from the agent (positions relative to it).

    Args:
        lane: the lane number the cars drive in (stored, not used in the maths).
        rng: the generator all draws come from; give each lane its own.
        density: mean number of cars per metre of lane (>= 0).
        closing_speed: ``(low, high)`` closing speeds [m/s], ``0 < low <= high``.
        ahead_m: the window's front edge, metres ahead of the agent, where cars enter.
        behind_m: how far behind the agent the initial cars may be placed [m].

    Example:
        >>> import numpy as np
        >>> s = TrafficStream(1, np.random.default_rng(1), density=0.0, closing_speed=(9.0, 18.0),
        ...                   ahead_m=150.0, behind_m=100.0)
        >>> s.initial_cars()[0].size, s.arrivals_until(1e6)[0].size
        (0, 0)
    """

    def __init__(
        self,
        lane: int,
        rng: np.random.Generator,
        *,
        density: float,
        closing_speed: tuple[float, float],
        ahead_m: float,
        behind_m: float,
    ) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"TrafficStream requires a numpy Generator, got {type(rng).__name__}")
        if not density >= 0:
            raise ValueError(f"TrafficStream: density must be >= 0, got {density!r}")
        low, high = (float(v) for v in closing_speed)
        if not 0 < low <= high:
            raise ValueError(f"TrafficStream: closing_speed must satisfy 0 < low <= high, got {closing_speed!r}")
        self.lane = int(lane)
        self.rng = rng
        self.density = float(density)
        self.closing_speed = (low, high)
        self.ahead_m = float(ahead_m)
        self.behind_m = float(behind_m)
        self.rate = self.density * (low + high) / 2.0
        """Arrivals per second at the front edge of the window."""
        self._next_time = self._draw_gap()

    def _draw_gap(self) -> float:
        if self.rate <= 0:
            return np.inf
        return float(self.rng.exponential(1.0 / self.rate))

    def _draw_arrival_speed(self) -> float:
        low, high = self.closing_speed
        u = self.rng.random()
        return float(np.sqrt(low * low + u * (high * high - low * low)))

    def initial_cars(self) -> tuple[np.ndarray, np.ndarray]:
        """The cars on the window at time 0: ``(relative positions [m], closing speeds [m/s])``.

        Call once per stream, before :meth:`arrivals_until`.
        """
        length = self.ahead_m + self.behind_m
        count = int(self.rng.poisson(self.density * length)) if self.density > 0 else 0
        x = -self.behind_m + length * self.rng.random(count)
        v = self.rng.uniform(*self.closing_speed, size=count)
        order = np.argsort(x, kind="stable")
        return x[order], v[order]

    def arrivals_until(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Cars that enter the window at times ``<= t`` not returned before.

        Returns:
            ``(arrival times [s], closing speeds [m/s])``; at its arrival time a car is
            ``ahead_m`` metres ahead of the agent.
        """
        times, speeds = [], []
        while self._next_time <= t:
            times.append(self._next_time)
            speeds.append(self._draw_arrival_speed())
            self._next_time += self._draw_gap()
        return np.asarray(times, dtype=float), np.asarray(speeds, dtype=float)
