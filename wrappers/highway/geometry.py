"""Units, sizes and the contact rule of the paper's highway, shared by the env and the driver.

Everything that decides *where* a car is and *whether two cars touch* lives here, so the
environment, the ASCII renderer and the :class:`~wrappers.highway.driver.ScriptedDriver`
cannot disagree about it.

Conventions
-----------
- Lanes are numbered 0..4 from the left shoulder (0) to the right shoulder (4);
  1, 2 and 3 are the traffic lanes. "Left" means towards lane 0.
- Lateral positions are in *lane units*: 2.0 is the centre of lane 2, 2.5 the line
  between lanes 2 and 3. One lane is :data:`LANE_WIDTH_M` metres wide.
- Longitudinal distances are in metres in the code and in :data:`DISTANCE_UNIT_M`
  units in the observation (``25`` units = 62.5 m, see ``docs/highway.md``).
- Time advances by :data:`DT` seconds per decision (5 decisions per simulated second).

Example:
    >>> from wrappers.highway.geometry import in_contact, lane_change_offsets
    >>> bool(in_contact(4.9, 2.0, 2)), bool(in_contact(5.0, 2.0, 2)), bool(in_contact(0.0, 2.5, 2))
    (True, False, False)
    >>> [round(float(x), 3) for x in lane_change_offsets(3)]
    [0.25, 0.75, 1.0]
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "ACTION_NAMES",
    "CAR_LENGTH_M",
    "CAR_WIDTH_M",
    "DECISIONS_PER_SECOND",
    "DISTANCE_UNIT_M",
    "DT",
    "FEATURE_RANGE",
    "FORWARD",
    "LANE_WIDTH_M",
    "LEFT",
    "MPH",
    "N_LANES",
    "RIGHT",
    "SHOULDER_LANES",
    "TRAFFIC_LANES",
    "in_contact",
    "lane_change_offsets",
    "lateral_overlap",
    "longitudinal_overlap",
]

ACTION_NAMES: tuple[str, str, str] = ("forward", "left", "right")
"""Names of the three actions, indexed by action number."""
FORWARD, LEFT, RIGHT = 0, 1, 2

N_LANES = 5
"""Lanes 0..4: shoulder, three traffic lanes, shoulder."""
TRAFFIC_LANES: tuple[int, int, int] = (1, 2, 3)
"""The lanes other cars drive in (left, centre, right traffic lane)."""
SHOULDER_LANES: tuple[int, int] = (0, 4)

DECISIONS_PER_SECOND = 5
"""The paper's 5 fps: one decision (one ``step()``) every :data:`DT` seconds."""
DT = 1.0 / DECISIONS_PER_SECOND
"""Simulated seconds per step [s]."""

MPH = 0.44704
"""One mile per hour in metres per second [m/s]."""

LANE_WIDTH_M = 4.0
"""Lane width [m] (highway-env's ``StraightLane.DEFAULT_WIDTH``)."""
CAR_LENGTH_M = 5.0
"""Length of every car, the agent's included [m] (highway-env's ``Vehicle.LENGTH``)."""
CAR_WIDTH_M = 2.0
"""Width of every car [m] (highway-env's ``Vehicle.WIDTH``)."""

DISTANCE_UNIT_M = 2.5
"""One observation distance unit in metres: half a car length.

The features are clipped to +-:data:`FEATURE_RANGE` units = +-62.5 m, so a car closing at
the largest closing speed (60 - 20 mph = 17.9 m/s) enters the range 3.2 s before contact.
"""
FEATURE_RANGE = 25.0
"""Distance features are clipped to [-25, 25] units."""


def lane_change_offsets(steps: int) -> np.ndarray:
    """Fraction of a lane covered after each step of a lane change that takes ``steps`` steps.

    The lateral motion follows a half cosine (smooth start and stop); the last value is 1.

    Args:
        steps: how many decisions a lane change takes (>= 1).

    Returns:
        Array of shape ``(steps,)``, increasing, ending in exactly 1.0.

    Example:
        >>> [round(float(x), 3) for x in lane_change_offsets(4)]
        [0.146, 0.5, 0.854, 1.0]
    """
    if int(steps) != steps or steps < 1:
        raise ValueError(f"lane_change_offsets: steps must be an integer >= 1, got {steps!r}")
    p = np.arange(1, int(steps) + 1) / int(steps)
    out = (1.0 - np.cos(np.pi * p)) / 2.0
    out[-1] = 1.0
    return out


def longitudinal_overlap(dx_m):
    """Whether two cars whose centres are ``dx_m`` metres apart along the road overlap.

    Args:
        dx_m: centre-to-centre longitudinal distance [m], scalar or array.

    Returns:
        ``|dx_m| < CAR_LENGTH_M`` (touching bumpers do not count).

    Example:
        >>> bool(longitudinal_overlap(-4.99)), bool(longitudinal_overlap(5.0))
        (True, False)
    """
    return np.abs(dx_m) < CAR_LENGTH_M


def lateral_overlap(ego_lateral, car_lane):
    """Whether a car at lateral position ``ego_lateral`` overlaps sideways a car centred in ``car_lane``.

    Args:
        ego_lateral: lateral position in lane units (scalar or array).
        car_lane: lane of the other car (scalar or array).

    Returns:
        ``|ego_lateral - car_lane| * LANE_WIDTH_M < CAR_WIDTH_M``.

    Example:
        >>> bool(lateral_overlap(2.25, 2)), bool(lateral_overlap(2.5, 2)), bool(lateral_overlap(2.75, 3))
        (True, False, True)
    """
    return np.abs(np.asarray(ego_lateral, dtype=float) - car_lane) * LANE_WIDTH_M < CAR_WIDTH_M


def in_contact(dx_m, ego_lateral, car_lane):
    """The paper's collision rule: the agent's rectangle overlaps another car's.

    Args:
        dx_m: other car's centre minus the agent's centre, along the road [m].
        ego_lateral: the agent's lateral position in lane units.
        car_lane: the other car's lane.

    Returns:
        True where both the longitudinal and the lateral extents overlap.

    Example:
        >>> bool(in_contact(3.0, 1.25, 1)), bool(in_contact(3.0, 1.75, 1))
        (True, False)
    """
    return longitudinal_overlap(dx_m) & lateral_overlap(ego_lateral, car_lane)
