"""Confidence-Based Autonomy (Chernova & Veloso, JAIR 2009): the algorithm, with numpy and scikit-learn only.

- `CBALearner` / `CBAMixin`: T, the classifier and the thresholds; `decide`, `demonstrate`, `correct`.
- `Algorithm2`: the algorithm's time step as a state machine over a learner (the one copy of it).
- `CBAOptions`: a learner's configuration, frozen and validated.
- `Decision`, `Demonstration`: frozen records of a policy query and a training point.
- `make_classifier`, `GaussianMixtureClassifier`, `CellGaussianMixtureClassifier`, `SklearnConfidenceClassifier`:
  C : s -> (a, c, db).
- `distance_threshold`, `boundary_thresholds`, `apply_autonomy`: the thresholds of section 4.
- `METHODS`: the presets tg, ce_s, ce_m, cd, cba of section 6.2.
- `saved`: what a saved learner may name and hold (checked; a file never names code).

Example:
    >>> from cba import CBALearner
    >>> learner = CBALearner("gmm", method="cba", seed=0).fit([[0.0], [0.5], [5.0], [5.5]], [0, 0, 1, 1])
    >>> d = learner.decide([5.2])
    >>> d.action, d.autonomous
    (1, True)
"""

from .algorithm2 import Algorithm2, Phase, Step
from .learner import CONFIDENCE_MODES, CBALearner, CBAMixin
from .options import (CLASSIFIER_NAMES, DEFAULT_DISTANCE_FACTORS, DEFAULT_POLICY, OUT_OF_BAG, PAPER_CLASSIFIERS,
                      PAPER_POLICY, CBAOptions)
from .methods import METHODS, Method, get_method
from . import saved
from .records import SOURCES, Decision, Demonstration
from .thresholds import apply_autonomy, boundary_thresholds, distance_threshold, mean_nearest_neighbour_distance

__all__ = [
    "Algorithm2",
    "Phase",
    "Step",
    "CBAOptions",
    "CBALearner",
    "CBAMixin",
    "CONFIDENCE_MODES",
    "Decision",
    "Demonstration",
    "SOURCES",
    "METHODS",
    "Method",
    "get_method",
    "CLASSIFIER_NAMES",
    "DEFAULT_POLICY",
    "DEFAULT_DISTANCE_FACTORS",
    "PAPER_POLICY",
    "PAPER_CLASSIFIERS",
    "OUT_OF_BAG",
    "GaussianMixtureClassifier",
    "CellGaussianMixtureClassifier",
    "SklearnConfidenceClassifier",
    "make_classifier",
    "apply_autonomy",
    "boundary_thresholds",
    "distance_threshold",
    "mean_nearest_neighbour_distance",
    "saved",
]


def __getattr__(name):
    # the classifiers are scikit-learn estimators: imported on first use, so `import cba` stays light
    if name in ("GaussianMixtureClassifier", "CellGaussianMixtureClassifier", "SklearnConfidenceClassifier",
                "make_classifier", "classifiers"):
        import importlib

        classifiers = importlib.import_module("cba.classifiers")
        return classifiers if name == "classifiers" else getattr(classifiers, name)
    raise AttributeError(f"module 'cba' has no attribute {name!r}")
