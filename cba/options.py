"""`CBAOptions`: a learner's configuration, frozen and validated once.

Example:
    >>> CBAOptions(method="cd").distance_factor is None     # cd never asks: no distance test
    True
    >>> CBAOptions().policy, CBAOptions().distance_factor, CBAOptions("gmm").distance_factor
    ('extra-trees', 10.0, 3.0)
    >>> CBAOptions(holdout=1.5)
    Traceback (most recent call last):
    ...
    ValueError: holdout must be a number in (0, 1) or 'out-of-bag', got 1.5
"""

from __future__ import annotations

import dataclasses
import numbers
import reprlib
from dataclasses import dataclass

from .methods import METHODS, get_method
from .records import is_integer as _integer, is_real as _real

#: The built-in classifiers, by name (`cba.classifiers.make_classifier`).
CLASSIFIER_NAMES = ("gmm", "random-forest", "extra-trees", "extra-trees-balanced", "extra-trees-all", "extra-trees-hybrid",
                    "extra-trees-hybrid-balanced", "svm-quadratic", "svm-rbf")

#: The built-in classifiers whose confidence is a probability in [0, 1] (the others': a margin >= 0).
PROBABILITY_POLICIES = ("gmm", "random-forest", "extra-trees", "extra-trees-balanced", "extra-trees-all",
                        "extra-trees-hybrid", "extra-trees-hybrid-balanced")

#: The classifiers of the paper's Table 1 (section 4.3), which its reproduction compares.
PAPER_CLASSIFIERS = ("gmm", "random-forest", "svm-quadratic", "svm-rbf")

#: The policy of a learner made without one: extremely randomised trees, each split on the best
#: of all features at a random cut, with out-of-bag confidence. On `bench/tasks.py`'s tasks they
#: reach expert level with fewer labels than the paper's mixture and than the random forest, whose
#: axis-aligned steps a slanted boundary such as CartPole's needs many labels to follow
#: (``docs/tasks.md``, section 5); the paper's reproduction names ``"gmm"`` itself.
DEFAULT_POLICY = "extra-trees"

#: The paper's policy, the Gaussian mixtures: every learner's default until 2026-12-17, and still
#: the paper's reproduction's (`cbatui experiment`); a saved learner without a policy has it.
PAPER_POLICY = "gmm"

#: tau_dist's factor (x the mean nearest-neighbour distance) when none is given, by policy name;
#: 3 for any other policy. The forests' graded confidence already holds back their errors, so their
#: distance test only catches states far off the visited paths (``docs/tasks.md``, section 2).
DEFAULT_DISTANCE_FACTORS = {"random-forest": 10.0, "extra-trees": 10.0, "extra-trees-balanced": 10.0,
                            "extra-trees-all": 10.0, "extra-trees-hybrid": 10.0, "extra-trees-hybrid-balanced": 10.0}
DEFAULT_DISTANCE_FACTOR = 3.0

#: ``holdout`` that sets the multiple thresholds from the out-of-bag classification of every
#: demonstration (each judged by the trees that did not see it) instead of a second classifier
#: fitted on a share of them; for the forests with out-of-bag confidence.
OUT_OF_BAG = "out-of-bag"

#: The built-in policies that can classify their own demonstrations out of bag.
OUT_OF_BAG_POLICIES = ("random-forest", "extra-trees", "extra-trees-balanced", "extra-trees-hybrid",
                       "extra-trees-hybrid-balanced")

__all__ = ["CBAOptions", "CONFIDENCE_MODES", "OPTION_NAMES", "DEFAULT", "DEFAULT_POLICY", "DEFAULT_DISTANCE_FACTORS",
           "PAPER_POLICY", "PAPER_CLASSIFIERS", "PROBABILITY_POLICIES", "OUT_OF_BAG", "OUT_OF_BAG_POLICIES"]

#: The confidence settings that name a multiple-threshold rule.
CONFIDENCE_MODES = {"multiple": "mean", "multiple-mean": "mean", "multiple-max": "max", "multiple-std": "mean+std",
                    "multiple-median": "median", "multiple-net": "net"}


class _Default:
    def __repr__(self):
        return "DEFAULT"


#: "Take the method's default" for ``confidence`` and ``distance_factor``.
DEFAULT = _Default()


@dataclass(frozen=True)
class CBAOptions:
    """How a `cba.CBALearner` learns and decides; every field is checked when the options are made."""

    policy: object = DEFAULT_POLICY
    """``"extra-trees"`` (the default), ``"extra-trees-balanced"``, ``"extra-trees-all"``, ``"extra-trees-hybrid"``,
    ``"extra-trees-hybrid-balanced"``,
    ``"random-forest"``, ``"gmm"`` (the paper's), ``"svm-quadratic"``, ``"svm-rbf"``, or a scikit-learn classifier instance with
    ``predict_proba``/``decision_function`` (cloned, never changed)."""
    method: str = "cba"
    """``"cba"``, ``"ce_m"``, ``"ce_s"``, ``"cd"`` or ``"tg"``: the defaults of ``confidence`` and
    ``distance_factor`` and what a teacher's key means (`cba.METHODS`)."""
    confidence: object = DEFAULT
    """``"multiple"`` (mean of misclassified confidences per boundary), ``"multiple-max"``,
    ``"multiple-std"``, ``"multiple-median"``, ``"multiple-net"`` (per boundary, the cut with the
    most held-out mistakes net of right actions below it: `cba.boundary_thresholds`), a float (one
    fixed threshold, CE_S), or None (no confidence test)."""
    distance_factor: object = DEFAULT
    """tau_dist = factor x mean nearest-neighbour distance, or None (no distance test). By default
    10 for the forests (``"extra-trees"``, ``"extra-trees-balanced"``, ``"random-forest"``), 3 (the
    paper's) for every other policy
    (`DEFAULT_DISTANCE_FACTORS`); None for the methods without a distance test."""
    retrain_every: int = 10
    """Retrain after this many new demonstrations (section 6.1 uses 10), or sooner with
    ``retrain_on_repeat``."""
    auto_retrain: bool = True
    """Retrain inside `demonstrate`/`correct` when due; False: the caller runs `retrain` (a thread)."""
    autonomy: float = 0.5
    """The sliding control: 0 always ask, 0.5 the learned thresholds, 1 never ask."""
    holdout: float | str = 0.25
    """Share of demonstrations held out to set the multiple thresholds (a second classifier is
    fitted on the rest), or `OUT_OF_BAG` (``"out-of-bag"``): every demonstration is classified
    by the trees of the forest that did not see it, and no second classifier is fitted (for
    the built-in forests or a `SklearnConfidenceClassifier` of a bootstrap
    forest with ``out_of_bag=True``). The built-in forests have a fixed random state, so for
    them ``seed`` only draws the held-out share: out of bag, it changes nothing."""
    confidence_std: float = 1.0
    """k of ``"multiple-std"`` (mean + k standard deviations)."""
    confidence_weight: float = 1.0
    """For ``"multiple-net"``: what one held-out mistake below a threshold counts against one right
    action there (1: the same; 2: a question that catches a mistake is worth two needless ones)."""
    actions: object = None
    """The known actions (an int n means 0..n-1), as a sorted tuple; None: any integer."""
    n_features: int | None = None
    """The state's length; None: set by the first state."""
    discrete_features: object = None
    """Column indices of the state that are discrete (e.g. the highway's lane, column 0), or None.
    With ``policy="gmm"`` and some other columns they select a cell, and the policy is one mixture
    per (cell, action) on the other columns (`cba.CellGaussianMixtureClassifier`); the other named
    classifiers take them as ordinary columns. With ``familiar_cells`` the distance test uses the
    cells too."""
    seed: int = 0
    """Makes every retrain deterministic (with the number of demonstrations)."""
    warm_start: bool = True
    """A GMM's component search at a retrain starts from the previous model's counts (True) or
    afresh from the size-based guess (False)."""
    demonstrated_familiar: bool = True
    """A demonstrated state is familiar: tau_dist is at least the resolution of the distance
    computation (1e-6 x the largest demonstrated state's norm, at least 1e-6), so a state at
    distance 0 from a demonstration passes the distance test. In a discrete task (one-hot states)
    every demonstrated state can have a twin (the same few squares shown again and again), the
    mean nearest-neighbour distance is then 0, and so is the paper's tau_dist: without the floor
    the agent asks "nothing like this" about the very states it was shown. With
    ``distance_factor=0`` only demonstrated states are familiar. False: the paper's tau_dist
    unchanged, as before 2026-12-18 (a saved learner or recording that does not name this option
    gets False, so it replays as made)."""
    retrain_on_repeat: bool = True
    """A state demonstrated twice since the last retrain makes the retrain due at once, whatever
    ``retrain_every`` says: the agent asked again (or was corrected again) where the model in
    force does not know the answer yet. In a discrete task the same square comes back long before
    ten new demonstrations have arrived (on Taxi the agent asked six times at one square, and on
    CliffWalking it walked into the wall ten times after its correction). The states of continuous
    tasks rarely repeat exactly (MountainCar's can, at its wall: docs/tasks.md, section 5d), so
    little changes there; nothing in the initial phase, which ends with one retrain. False: after
    ``retrain_every`` only, as before 2026-12-21 (a saved learner or recording that does not name
    this option gets False)."""
    familiar_cells: bool = True
    """With ``discrete_features``, the distance test measures the distance to the demonstrations
    that share the state's discrete values (its cell), and a state whose cell no demonstration has
    is unfamiliar (distance inf). In a discrete task (one-hot states, `wrappers` passes their
    columns) every unseen square is sqrt(2) from every demonstration, so the paper's distance
    cannot tell it from a seen one; with this option the agent asks on each square it has not been
    shown. tau_dist is unchanged (the mean nearest-neighbour distance over all demonstrations).
    No effect without ``discrete_features``. False: the paper's distance, as before 2026-12-21 (a
    saved learner or recording that does not name this option gets False)."""

    def __post_init__(self):
        set_ = object.__setattr__
        if not isinstance(self.method, str) or self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; expected one of {tuple(METHODS)}")
        m = get_method(self.method)
        # which of the two were left to their default (replace() resolves those again)
        set_(self, "_defaulted", frozenset(name for name in ("confidence", "distance_factor")
                                           if getattr(self, name) is DEFAULT))
        if self.confidence is DEFAULT:
            set_(self, "confidence", m.confidence)
        if self.distance_factor is DEFAULT:
            factor = DEFAULT_DISTANCE_FACTORS.get(self.policy, DEFAULT_DISTANCE_FACTOR) \
                if isinstance(self.policy, str) else DEFAULT_DISTANCE_FACTOR
            set_(self, "distance_factor", factor if m.distance else None)
        policy = self.policy
        if isinstance(policy, str):
            if policy not in CLASSIFIER_NAMES:
                raise ValueError(f"unknown policy {policy!r}; expected one of {CLASSIFIER_NAMES} or a classifier "
                                 f"instance")
        elif isinstance(policy, type):
            raise TypeError(f"policy must be a classifier name or an instance, got the class {policy.__name__} "
                            f"(write {policy.__name__}())")
        elif _one_against_one(policy):
            raise ValueError(f"policy {type(policy).__name__}(decision_function_shape='ovo') gives a margin per pair of "
                             f"classes; the confidence needs one per class: decision_function_shape='ovr'")
        elif not (hasattr(policy, "predict_proba") or hasattr(policy, "decision_function")):
            raise TypeError(f"policy must be a classifier name or an instance with predict_proba or "
                            f"decision_function, got {type(policy).__name__}")
        conf = self.confidence
        hashable = isinstance(conf, (str, type(None))) or _real(conf)
        if isinstance(conf, bool) or not hashable or not (conf is None or conf in CONFIDENCE_MODES or _real(conf)):
            if isinstance(conf, numbers.Real) and not isinstance(conf, bool):
                raise ValueError(f"a fixed confidence threshold must be finite, got {conf}")
            raise ValueError(f"confidence must be one of {tuple(CONFIDENCE_MODES)}, a number or None, got {conf!r}")
        df = self.distance_factor
        if df is not None and not (_real(df) and df >= 0):
            raise ValueError(f"distance_factor must be a number >= 0 or None (finite), got {df!r}")
        if not (_integer(self.retrain_every) and self.retrain_every >= 1):
            raise ValueError(f"retrain_every must be an integer >= 1, got {self.retrain_every!r}")
        if not isinstance(self.auto_retrain, bool):
            raise ValueError(f"auto_retrain must be True or False, got {self.auto_retrain!r}")
        if not isinstance(self.warm_start, bool):
            raise ValueError(f"warm_start must be True or False, got {self.warm_start!r}")
        if not isinstance(self.demonstrated_familiar, bool):
            raise ValueError(f"demonstrated_familiar must be True or False, got {self.demonstrated_familiar!r}")
        if not isinstance(self.retrain_on_repeat, bool):
            raise ValueError(f"retrain_on_repeat must be True or False, got {self.retrain_on_repeat!r}")
        if not isinstance(self.familiar_cells, bool):
            raise ValueError(f"familiar_cells must be True or False, got {self.familiar_cells!r}")
        if not (_real(self.autonomy) and 0.0 <= self.autonomy <= 1.0):
            raise ValueError(f"autonomy must be a number in [0, 1], got {self.autonomy!r}")
        if isinstance(self.holdout, str) and self.holdout == OUT_OF_BAG:
            if isinstance(policy, str) and policy not in OUT_OF_BAG_POLICIES:
                raise ValueError(f"holdout={OUT_OF_BAG!r} needs a forest with out-of-bag confidence "
                                 f"{OUT_OF_BAG_POLICIES}, got policy {policy!r}")
            if not isinstance(policy, str):
                from .classifiers import SklearnConfidenceClassifier, _is_bootstrap_forest  # the instance needs scikit-learn

                if not (isinstance(policy, SklearnConfidenceClassifier) and policy.out_of_bag is True
                        and _is_bootstrap_forest(policy.estimator)):
                    raise ValueError(f"holdout={OUT_OF_BAG!r} needs a classifier that classifies its demonstrations "
                                     f"out of bag (a SklearnConfidenceClassifier of a bootstrap forest with "
                                     f"out_of_bag=True), got {policy!r}")
        elif not (_real(self.holdout) and 0.0 < self.holdout < 1.0):
            raise ValueError(f"holdout must be a number in (0, 1) or {OUT_OF_BAG!r}, got {self.holdout!r}")
        if not (_real(self.confidence_std) and self.confidence_std >= 0):
            raise ValueError(f"confidence_std must be a finite number >= 0, got {self.confidence_std!r}")
        if not (_real(self.confidence_weight) and self.confidence_weight > 0):
            raise ValueError(f"confidence_weight must be a finite number > 0, got {self.confidence_weight!r}")
        if self.confidence_weight != 1 and self.confidence != "multiple-net":
            raise ValueError(f"confidence_weight is the weight of confidence='multiple-net'; with confidence="
                             f"{self.confidence!r} it would change nothing (got {self.confidence_weight!r})")
        if not (_integer(self.seed) and self.seed >= 0):
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if self.n_features is not None and not (_integer(self.n_features) and self.n_features >= 1):
            raise ValueError(f"n_features must be an integer >= 1 or None, got {self.n_features!r}")
        set_(self, "actions", _actions(self.actions))
        set_(self, "discrete_features", _discrete(self.discrete_features, self.n_features))
        for name in ("retrain_every", "seed"):
            set_(self, name, int(getattr(self, name)))
        for name in ("autonomy", "confidence_std", "confidence_weight"):
            set_(self, name, float(getattr(self, name)))
        set_(self, "holdout", str(self.holdout) if isinstance(self.holdout, str) else float(self.holdout))
        if self.n_features is not None:
            set_(self, "n_features", int(self.n_features))

    def replace(self, **changes) -> "CBAOptions":
        """A copy with ``changes`` (validated again). ``confidence`` and ``distance_factor``, when
        they were left to their default, take the default of the new policy and method.

        Example:
            >>> CBAOptions().replace(policy="gmm").distance_factor
            3.0
            >>> CBAOptions(distance_factor=10).replace(policy="gmm").distance_factor
            10
        """
        for name in self._defaulted:
            changes.setdefault(name, DEFAULT)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The options as a plain dict (the policy as it is; `cba.saved.policy_to_json` makes it JSON)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["actions"] = None if self.actions is None else list(self.actions)
        out["discrete_features"] = None if self.discrete_features is None else list(self.discrete_features)
        return out


#: The most actions a learner takes (a discrete task with more is not what CBA's teacher can label).
MAX_ACTIONS = 2**16


def _one_against_one(policy):
    from .classifiers import _one_against_one as check  # scikit-learn's parameters, on first use

    return check(policy)


def _actions(actions):
    if actions is None:
        return None
    if _integer(actions):
        if not 1 <= actions <= MAX_ACTIONS:
            raise ValueError(f"actions must be a number of actions in [1, {MAX_ACTIONS}] or a list of actions, "
                             f"got {actions!r}")
        return tuple(range(int(actions)))
    if isinstance(actions, (str, bytes, dict)) or not hasattr(actions, "__iter__"):
        raise ValueError(f"actions must be a number of actions or a list of integers, got {actions!r}")
    actions = list(actions)
    if not actions or len(actions) > MAX_ACTIONS or not all(_integer(a) for a in actions):
        raise ValueError(f"actions must be a non-empty list of integers, got {actions!r}")
    ints = [int(a) for a in actions]
    if len(set(ints)) != len(ints):
        raise ValueError(f"actions must not repeat an action, got {actions!r}")
    return tuple(sorted(ints))


def _discrete(columns, n_features):
    if columns is None:
        return None
    if isinstance(columns, (str, bytes, dict)) or not hasattr(columns, "__iter__"):
        raise ValueError(f"discrete_features must be a list of column indices or None, got {columns!r}")
    columns = list(columns)
    if (not columns or not all(_integer(j) and j >= 0 for j in columns)
            or len(set(int(j) for j in columns)) != len(columns)):
        raise ValueError(f"discrete_features must be a non-empty list of distinct column indices >= 0, got "
                         f"{reprlib.repr(columns)}")
    columns = tuple(sorted(int(j) for j in columns))
    if n_features is not None and _integer(n_features) and columns[-1] >= n_features:
        raise ValueError(f"discrete_features names column {columns[-1]}, but the state has {n_features} columns "
                         f"(0..{n_features - 1})")
    return columns


#: The option names (what a saved ``config`` may set; other keys are dropped).
OPTION_NAMES = tuple(f.name for f in dataclasses.fields(CBAOptions))
