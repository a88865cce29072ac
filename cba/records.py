"""Frozen records of the algorithm: one policy query (`Decision`) and one training point (`Demonstration`)."""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass

__all__ = ["Decision", "Demonstration", "SOURCES", "MAX_ABS_STATE"]

#: Where a demonstration came from: the non-interactive start, an answer to the agent's
#: request (Confident Execution), a correction of an autonomous action (Corrective
#: Demonstration, labels s_c), or the teacher's own initiative (teacher-guided).
SOURCES = ("initial", "requested", "corrective", "teacher")

#: States are refused beyond this magnitude: the forests fit and predict on float32 copies
#: (largest 3.4e38), and squared distances of much larger values overflow to inf.
MAX_ABS_STATE = 1e30


@dataclass(frozen=True)
class Decision:
    """One query of the policy, C(s) -> (a, c, db), with the test of Algorithm 2, line 9.

    Example:
        >>> d = Decision(action=1, confidence=0.9, boundary=3, distance=0.5,
        ...              confidence_threshold=0.6, distance_threshold=2.0, autonomous=True)
        >>> d.asks, d.confident, d.familiar
        (False, True, True)
    """

    action: int | None
    """The policy's action a_p; None before any model exists."""
    confidence: float
    """The classifier's confidence c for `action` (NaN before any model exists)."""
    boundary: int | None
    """The decision boundary db with the highest confidence for the query (e.g. a Gaussian component)."""
    distance: float
    """Euclidean distance from the state to the nearest demonstrated state (inf with no data); with
    ``familiar_cells``, to the nearest of those with the state's discrete values (inf if none)."""
    confidence_threshold: float
    """tau_conf of `boundary` as applied (after the autonomy knob); -inf when the test is off."""
    distance_threshold: float
    """tau_dist as applied (after the autonomy knob); inf when the test is off."""
    autonomous: bool
    """True when c > tau_conf and d < tau_dist: the agent acts; False: it asks for a demonstration."""
    trained_on: int = 0
    """How many demonstrations the model in force was trained on (0: no model yet)."""

    @property
    def asks(self) -> bool:
        """True when the agent requests a demonstration."""
        return not self.autonomous

    @property
    def confident(self) -> bool:
        """The confidence test alone: c > tau_conf."""
        return bool(self.confidence > self.confidence_threshold)

    @property
    def familiar(self) -> bool:
        """The distance test alone: d < tau_dist."""
        return bool(self.distance < self.distance_threshold)

    def to_dict(self) -> dict:
        """A JSON-ready dict (infinities and NaN become strings "inf", "-inf", "nan")."""
        return {k: _jsonable(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> "Decision":
        """Inverse of `to_dict`; unknown keys are ignored."""
        names = {f for f in cls.__dataclass_fields__}
        kw = {k: _from_jsonable(v) for k, v in data.items() if k in names}
        return cls(**kw)


@dataclass(frozen=True)
class Demonstration:
    """One training point (s, a) of the set T, with where and when it came from.

    Example:
        >>> Demonstration(state=(2.0, 5.0, -3.0, 25.0), action=0, source="requested", step=12).source
        'requested'
    """

    state: tuple[float, ...]
    """The state that was labelled (for a correction, s_c: the state of the autonomous decision)."""
    action: int
    """The teacher's action for that state."""
    source: str
    """One of `SOURCES`."""
    step: int
    """The learner's time step (count of `decide` calls) at which `state` was observed."""

    def __post_init__(self):
        if self.source not in SOURCES:
            raise ValueError(f"Demonstration source must be one of {SOURCES}, got {self.source!r}")
        object.__setattr__(self, "state", tuple(float(x) for x in self.state))
        if not all(math.isfinite(x) for x in self.state):
            raise ValueError(f"Demonstration state must be finite, got {self.state}")
        for name in ("action", "step"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Integral):
                raise ValueError(f"Demonstration {name} must be an integer, got {v!r}")
            object.__setattr__(self, name, int(v))

    def to_dict(self) -> dict:
        """A JSON-ready dict."""
        return {"state": list(self.state), "action": self.action, "source": self.source, "step": self.step}


def is_integer(v) -> bool:
    """An integer, not a bool (what a count or an action in a file must be)."""
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def is_real(v) -> bool:
    """A finite real number, not a bool; an integer too large for a float is not one."""
    if not isinstance(v, numbers.Real) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _jsonable(v):
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


#: The non-finite floats a JSON file spells as text. ``math.nan`` itself, so that a decision read
#: back equals the one written (a dataclass compares fields by identity first, and NaN != NaN).
_NON_FINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


def _from_jsonable(v):
    if isinstance(v, str) and v in _NON_FINITE:
        return _NON_FINITE[v]
    return v
