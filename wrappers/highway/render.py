"""Plain-ASCII top-down view of the paper's highway: :class:`RoadView` and :func:`render_road`.

:func:`render_road` is a pure function of a :class:`RoadView` snapshot (the env makes one
with ``env.unwrapped.road_view()``). It returns at most 13 lines of at most ``width``
characters (80 by default), so it fits an 80x24 terminal with room for a status panel:

- rows 0 and 10 are the road edges (``=``); rows 1 and 9 the shoulders (lanes 0 and 4),
  dotted; rows 2 and 8 the solid shoulder lines (``-``); rows 3, 5, 7 the traffic lanes
  1, 2, 3 with dashed dividers (``--  ``) on rows 4 and 6. Lane rows are labelled 0..4;
- other cars are ``[==]``, the agent is ``[@@>`` (``[**>`` while it touches a car); a car
  is 4 columns long, one column is 1.25 m (half a distance unit). Cars of one lane that
  overlap (they pass through each other) are drawn as one longer block ``[=====]``. During a
  lane change the agent is drawn on the divider it is crossing;
- the visible stretch runs from 6 units behind the agent to about 33 units ahead; a ruler
  under the road marks every 5 units (1 unit = 2.5 m, the observation's distance unit);
- dots and dashes scroll with the agent's position on the road, so motion shows.

:func:`sensed_view` is the road as the agent senses it: in each traffic lane only the car of its
observation, at the observed distance (noise included), and nothing where it reads +25. A sensed
car behind the view (at most one column of it in view) is drawn as ``<`` and its distance behind
at the row's left edge (``<9.5``: 9.5 units behind), to half a unit as the drawn cars are.

No colour codes: golden-text tests compare the lines exactly.

Example:
    >>> view = RoadView(ego_lateral=2.0, cars=((2, 12.5), (1, -2.5)), ego_x=0.0)
    >>> lines = render_road(view)
    >>> len(lines), max(len(line) for line in lines)
    (13, 80)
    >>> print(lines[5][:26])
    2           [@@>      [==]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from wrappers.highway.geometry import CAR_LENGTH_M, DISTANCE_UNIT_M, FEATURE_RANGE, N_LANES, TRAFFIC_LANES

__all__ = ["AGENT", "AGENT_IN_CONTACT", "CAR", "VIEW_BEHIND_UNITS", "RoadView", "render_road", "sensed_view"]

AGENT = "[@@>"
"""How the agent's car is drawn."""
AGENT_IN_CONTACT = "[**>"
"""How the agent's car is drawn while it touches another car."""
CAR = "[==]"
"""How every other car is drawn."""

_METRES_PER_COLUMN = DISTANCE_UNIT_M / 2.0
_CAR_COLUMNS = round(CAR_LENGTH_M / _METRES_PER_COLUMN)
_BEHIND_COLUMNS = 12  # 6 units behind the agent's centre
VIEW_BEHIND_UNITS = _BEHIND_COLUMNS * _METRES_PER_COLUMN / DISTANCE_UNIT_M
"""How far behind the agent's centre the view reaches [distance units]: a car further back is out of view."""
_TICK_COLUMNS = 10  # 5 units
_LABEL_COLUMNS = 2
_MIN_WIDTH = 40
_LEGEND = ("[@@> agent", "[==] car", ". . shoulder", "ruler: distance units of 2.5 m")


@dataclass(frozen=True)
class RoadView:
    """A snapshot of the road around the agent, everything the renderer needs.

    Example:
        >>> RoadView(ego_lateral=1.0, cars=((3, 20.0),)).ego_lane
        1
    """

    ego_lateral: float
    """The agent's lateral position in lane units (0.0 = centre of the left shoulder, 4.0 = right shoulder)."""
    cars: tuple[tuple[int, float], ...] = field(default_factory=tuple)
    """Other cars as ``(lane, dx)``: lane 1..3 and centre-to-centre distance ahead of the agent [m] (negative behind)."""
    collision: bool = False
    """Whether the agent touches another car in this timestep."""
    ego_x: float = 0.0
    """The agent's position along the road [m]; only scrolls the lane markings."""
    mark_behind: bool = False
    """Draw a car behind the view (at most one column in view) as ``<N``, N units behind, at its row's
    left edge (`sensed_view`)."""

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.ego_lateral) <= N_LANES - 1:
            raise ValueError(f"RoadView: ego_lateral must be in [0, {N_LANES - 1}], got {self.ego_lateral!r}")
        cars = tuple((int(lane), float(dx)) for lane, dx in self.cars)
        for lane, dx in cars:
            if lane not in TRAFFIC_LANES:
                raise ValueError(f"RoadView: car lane must be one of {TRAFFIC_LANES}, got {lane}")
            if not math.isfinite(dx):
                raise ValueError(f"RoadView: car distance must be finite, got {dx!r}")
        object.__setattr__(self, "cars", cars)
        object.__setattr__(self, "ego_lateral", float(self.ego_lateral))
        object.__setattr__(self, "collision", bool(self.collision))
        object.__setattr__(self, "ego_x", float(self.ego_x))
        object.__setattr__(self, "mark_behind", bool(self.mark_behind))

    @property
    def ego_lane(self) -> int:
        """The lane whose centre is nearest to the agent."""
        return int(math.floor(self.ego_lateral + 0.5))


def sensed_view(observation, *, ego_lateral: float, collision: bool = False, ego_x: float = 0.0) -> RoadView:
    """The road as the agent senses it, from its observation ``(lane, d_l, d_c, d_r)`` [units]: one
    car per traffic lane at the observed distance (none where it reads +25, the env's "no car in
    the window"), cars wholly behind the view marked at the left edge (``mark_behind``).
    ``ego_lateral``, ``collision`` and ``ego_x`` are the road's, as in `RoadView`.

    Example:
        >>> view = sensed_view([2.0, -9.5, 25.0, 6.0], ego_lateral=2.0)
        >>> view.cars
        ((1, -23.75), (3, 15.0))
        >>> lines = render_road(view)
        >>> print(lines[3][:8]); print(lines[7][:30])
        1 <9.5
        3                       [==]
    """
    obs = [float(x) for x in list(observation)]
    if len(obs) != 1 + len(TRAFFIC_LANES) or not all(math.isfinite(x) for x in obs):
        raise ValueError(f"sensed_view: observation must be (lane, d_l, d_c, d_r), finite, got {observation!r}")
    cars = tuple((lane, d * DISTANCE_UNIT_M) for lane, d in zip(TRAFFIC_LANES, obs[1:]) if d < FEATURE_RANGE)
    return RoadView(ego_lateral=ego_lateral, cars=cars, collision=collision, ego_x=ego_x, mark_behind=True)


def _agent_row(lateral: float) -> int:
    """Lane rows are 1, 3, 5, 7, 9; the agent is drawn on a divider once 1 m or more off a lane centre."""
    lane = math.floor(lateral + 0.5)
    off = lateral - lane
    if abs(off) < 0.25 - 1e-9:
        return 1 + 2 * lane
    return 1 + 2 * lane + (1 if off > 0 else -1)


def _put(row: list[str], start: int, text: str) -> None:
    for i, ch in enumerate(text):
        col = start + i
        if 0 <= col < len(row):
            row[col] = ch


def render_road(view: RoadView, *, width: int = 80) -> list[str]:
    """Draw ``view`` as at most 13 lines of plain ASCII, each at most ``width`` characters.

    Args:
        view: the road snapshot.
        width: the number of columns available (>= 40); the road fills ``width - 2`` of them.

    Returns:
        The lines, top (left shoulder) to bottom (ruler and legend), without newlines or
        trailing spaces.

    Example:
        >>> lines = render_road(RoadView(ego_lateral=0.0), width=40)
        >>> print(lines[1])
        0 . . . . . [@@>. . . . . . . . . . . .
    """
    if not isinstance(view, RoadView):
        raise TypeError(f"render_road requires a RoadView, got {type(view).__name__}")
    if int(width) != width or width < _MIN_WIDTH:
        raise ValueError(f"render_road: width must be an integer >= {_MIN_WIDTH}, got {width!r}")
    width = int(width)
    n = width - _LABEL_COLUMNS
    origin = _BEHIND_COLUMNS  # road column of the agent's centre
    # World column index of road column 0, so markings stay fixed to the road.
    world0 = math.floor(view.ego_x / _METRES_PER_COLUMN) - origin

    def pattern(period: int, marks: str) -> list[str]:
        return [marks[(world0 + c) % period] for c in range(n)]

    rows: list[list[str]] = []
    for r in range(2 * N_LANES + 1):
        if r in (0, 2 * N_LANES):
            rows.append(["="] * n)
        elif r in (2, 2 * N_LANES - 2):
            rows.append(["-"] * n)
        elif r % 2 == 0:
            rows.append(pattern(4, "--  "))
        elif r in (1, 2 * N_LANES - 1):
            rows.append(pattern(2, ". "))
        else:
            rows.append([" "] * n)

    # Cars of one lane may overlap (they do not collide with each other): draw each run of
    # covered columns as one block, "[==]" for a single car, "[======]" for overlapping ones.
    for lane in TRAFFIC_LANES:
        spans = sorted(
            (start, start + _CAR_COLUMNS)
            for start in (origin + round((dx - CAR_LENGTH_M / 2) / _METRES_PER_COLUMN) for car_lane, dx in view.cars if car_lane == lane)
            if start + _CAR_COLUMNS > 0 and start < n
        )
        runs: list[list[int]] = []
        for start, stop in spans:
            if runs and start < runs[-1][1]:
                runs[-1][1] = max(runs[-1][1], stop)
            else:
                runs.append([start, stop])
        for start, stop in runs:
            _put(rows[1 + 2 * lane], start, "[" + "=" * (stop - start - 2) + "]")
        if view.mark_behind:
            hidden = [dx for car_lane, dx in view.cars if car_lane == lane
                      and origin + round((dx - CAR_LENGTH_M / 2) / _METRES_PER_COLUMN) + _CAR_COLUMNS <= 1]
            if hidden:
                units = round(2 * -max(hidden) / DISTANCE_UNIT_M) / 2
                _put(rows[1 + 2 * lane], 0, f"<{units:g}")
    agent = AGENT_IN_CONTACT if view.collision else AGENT
    _put(rows[_agent_row(view.ego_lateral)], origin - _CAR_COLUMNS // 2, agent)

    lines = []
    for r, row in enumerate(rows):
        label = f"{r // 2} " if r % 2 == 1 else "  "
        lines.append((label + "".join(row)).rstrip())

    ruler = [" "] * n
    first = origin - _TICK_COLUMNS * (origin // _TICK_COLUMNS)
    for col in range(first, n, _TICK_COLUMNS):
        units = (col - origin) * _METRES_PER_COLUMN / DISTANCE_UNIT_M
        text = f"|{units:g}"
        if col + len(text) <= n:
            _put(ruler, col, text)
    lines.append(" " * _LABEL_COLUMNS + "".join(ruler).rstrip())
    legend = ""
    for part in _LEGEND:  # as many whole legend items as fit
        candidate = f"{legend}  {part}" if legend else part
        if _LABEL_COLUMNS + len(candidate) > width:
            break
        legend = candidate
    lines.append(" " * _LABEL_COLUMNS + legend)
    return lines
