"""The five demonstration-selection methods of section 6.2 as presets.

A `Method` says which tests the learner applies and what a teacher's input means when the agent
did not ask for it. The learner's own options (``confidence``, ``distance_factor``) still win
when given explicitly.

Example:
    >>> METHODS["cd"].asks, METHODS["cd"].corrections
    (False, True)
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Method", "METHODS", "get_method"]

_UNSET = object()


@dataclass(frozen=True)
class Method:
    """A demonstration-selection method."""

    name: str
    """Short name: tg, ce_s, ce_m, cd or cba."""
    title: str
    """What the paper calls it."""
    confidence: object
    """Default confidence setting: "multiple", a float (single fixed threshold) or None (off)."""
    distance: bool
    """Whether the distance test is on by default."""
    corrections: bool
    """Teacher input during an autonomous action labels s_c (Corrective Demonstration)."""
    teacher_initiated: bool
    """Teacher input while the agent acts labels the current state (teacher-guided)."""
    default_fps: float
    """The frame rate the paper used for it."""

    @property
    def asks(self) -> bool:
        """Whether the agent requests demonstrations (Confident Execution is on)."""
        return self.confidence is not None or self.distance


METHODS = {
    m.name: m
    for m in (
        Method("tg", "Teacher-guided", None, False, False, True, 5.0),
        Method("ce_s", "Confident Execution, single fixed threshold", 0.9, True, False, False, 5.0),
        Method("ce_m", "Confident Execution, multiple adjustable thresholds", "multiple", True, False, False, 5.0),
        Method("cd", "Corrective Demonstration", None, False, True, False, 2.0),
        Method("cba", "Confidence-Based Autonomy (CE_M + CD)", "multiple", True, True, False, 5.0),
    )
}


def get_method(name) -> Method:
    """The `Method` for a name (a `Method` passes through).

    Example:
        >>> get_method("cba").title
        'Confidence-Based Autonomy (CE_M + CD)'
    """
    if isinstance(name, Method):
        return name
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown method {name!r}; expected one of {tuple(METHODS)}") from None
