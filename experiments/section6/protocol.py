"""The protocol of the paper's section 6 as data: `ExperimentConfig`, the method names, seed parsing.

Every number the protocol fixes lives in `ExperimentConfig` with the paper's value as its default
(300 initial demonstrations, retrain every 10, evaluate every 100 for 1000 timesteps); the numbers
the paper leaves to a person (when a teacher stops, how long a takeover lasts, what a teacher
tolerates) are the other fields, documented where they are defined so that a results page can
quote them.

Example:
    >>> cfg = ExperimentConfig(max_demos=400, eval_steps=200)
    >>> cfg.initial_demos, cfg.eval_every, cfg.max_demos
    (300, 100, 400)
    >>> parse_seeds("0-2,5")
    [0, 1, 2, 5]
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, field

__all__ = [
    "ExperimentConfig",
    "METHOD_NAMES",
    "PAPER_METHODS",
    "BASELINES",
    "PAPER_RESULTS",
    "parse_seeds",
    "parse_methods",
]

#: The paper's five methods (section 6.2), in the order of Figure 8.
PAPER_METHODS = ("tg", "ce_s", "ce_m", "cd", "cba")
#: Baselines the paper did not run, on the same harness and classifier.
BASELINES = ("dagger", "hg-dagger")
#: Every method ``cbatui experiment --method`` accepts (besides ``all``).
METHOD_NAMES = PAPER_METHODS + BASELINES

#: What the paper reports (section 6.2): demonstrations to completion, final collision percentage,
#: and collisions during training where it gives them.
PAPER_RESULTS = {
    "tg": {"demonstrations": 1300, "collision_percent": 2.7},
    "ce_s": {"demonstrations": 1008, "collision_percent": 3.8},
    "ce_m": {"demonstrations": 504, "collision_percent": 1.9},
    "cd": {"demonstrations": 547, "collision_percent": 0.0, "training_collisions": 278},
    "cba": {"demonstrations": 703, "collision_percent": 0.0, "training_collisions": 188},
}


def _positive_int(name, value, minimum=1):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"ExperimentConfig.{name} must be an integer >= {minimum}, got {value!r}")


@dataclass(frozen=True)
class ExperimentConfig:
    """One configuration of the experiment, shared by every method and seed of a run.

    Example:
        >>> ExperimentConfig(quiet_decisions=0)
        Traceback (most recent call last):
        ...
        ValueError: ExperimentConfig.quiet_decisions must be an integer >= 1, got 0
    """

    policy: str = "gmm"
    """The classifier every method learns (section 6.2: multiple Gaussian mixture models)."""
    class_prior: str = "empirical"
    """The GMM's class priors (`cba.GaussianMixtureClassifier`'s ``class_prior``): the classes'
    shares of the demonstrations (the paper's posterior), or ``"uniform"``: equal (``policy="gmm"``
    without ``discrete_features`` only)."""
    discrete_features: tuple = ()
    """Columns of the state the learner treats as discrete (``(0,)``: the lane; with the GMM, one
    mixture per lane and action, `cba.CellGaussianMixtureClassifier`); empty: none (the paper's)."""
    initial_demos: int = 300
    """Non-interactive demonstrations the scripted teacher drives before any method starts (section 6.1)."""
    retrain_every: int = 10
    """The policy is relearned every this many new demonstrations (section 6.1)."""
    eval_every: int = 100
    """Evaluate each time this many new demonstrations have arrived (section 6.1)."""
    eval_steps: int = 1000
    """Timesteps of each evaluation on the fixed evaluation segment (section 6.1)."""
    eval_segments: int = 10
    """The final policy (and the teacher) is also evaluated on this many further fixed segments
    (`wrappers.highway.evaluate_segments`), reported as a mean with its 95% interval; 0: not."""
    max_demos: int = 2000
    """Hard cap: a method stops when it holds this many demonstrations (initial ones included)."""
    max_steps: int = 30000
    """Hard cap: a method stops after this many interactive training timesteps (100 min at 5 fps)."""
    quiet_decisions: int = 500
    """The "long stretch" of the stopping rules: CE_S/CE_M stop after this many consecutive decisions
    without a request, CD without a correction, CBA without either, TG and HG-DAgger without a
    takeover (500 decisions is at least 100 s of simulated driving at 5 fps)."""
    patience: int = 3
    """TG and DAgger stop when this many evaluations in a row did not improve on the best so far
    (the score is collision percentage + 100 x the lane-preference total-variation distance)."""
    takeover_decisions: int = 10
    """TG: how many decisions the teacher drives once it takes over (10 decisions >= 2 s)."""
    hg_max_takeover: int = 25
    """HG-DAgger: the longest takeover; it ends earlier once the agent's own action agrees and is safe."""
    lane_patience: int = 0
    """On top of the driver's own tolerance (`ScriptedDriver.acceptable_actions`), the teacher
    tolerates the agent keeping its lane this many decisions longer than it would while that is safe."""
    oscillation_window: int = 5
    """A lane change that reverses the previous one within this many decisions is an oscillation."""
    ce_s_thresholds: tuple = (0.8, 0.9, 0.95, 0.99)
    """CE_S: the fixed confidence thresholds swept; the best is reported (section 6.2.2)."""
    distance_factor: float = 3.0
    """CE's distance threshold: this factor x the mean nearest-neighbour distance (section 4.1)."""
    holdout: float | str = 0.25
    """How CE_M's and CBA's multiple thresholds are set (`cba.CBAOptions.holdout`): the share of
    demonstrations held out from a second classifier (section 4.2.2), or ``"out-of-bag"`` (the
    forests only: each demonstration judged by the trees that did not see it)."""
    confidence: str = "multiple"
    """CE_M's and CBA's confidence rule (`cba.CBAOptions.confidence`): ``"multiple"``, the paper's mean per
    boundary, or another multiple-threshold rule (``"multiple-net"``, ...)."""
    confidence_weight: float = 1.0
    """With ``confidence="multiple-net"``: what a held-out mistake caught counts against a needless request."""
    dagger_beta_decay: float = 0.5
    """DAgger: beta (the chance the teacher's action is executed) is this to the power of the
    number of evaluations so far, so it halves every 100 demonstrations."""
    env_kwargs: dict = field(default_factory=dict)
    """Extra configuration for the environment (``gymnasium.make(..., **env_kwargs)``)."""
    teacher_kwargs: dict = field(default_factory=dict)
    """Extra options for the scripted driver (e.g. ``inconsistency``)."""
    driver: str = "feature"
    """The highway's teacher: ``"feature"`` (`wrappers.highway.FeatureDriver`, whose action is a
    function of the noise-free state) or ``"planner"`` (`wrappers.highway.ScriptedDriver`, which
    plans over every car and their speeds, so no policy of the state can copy it exactly)."""

    def __post_init__(self):
        if self.driver not in ("planner", "feature"):
            raise ValueError(f"ExperimentConfig.driver must be 'planner' or 'feature', got {self.driver!r}")
        for name in ("initial_demos", "retrain_every", "eval_every", "eval_steps", "max_demos", "max_steps",
                     "quiet_decisions", "patience", "takeover_decisions", "hg_max_takeover", "oscillation_window"):
            _positive_int(name, getattr(self, name))
        _positive_int("lane_patience", self.lane_patience, minimum=0)
        _positive_int("eval_segments", self.eval_segments, minimum=0)
        if self.max_demos < self.initial_demos:
            raise ValueError(f"ExperimentConfig.max_demos ({self.max_demos}) must be >= initial_demos "
                             f"({self.initial_demos})")
        if not isinstance(self.policy, str):
            raise TypeError(f"ExperimentConfig.policy must be a classifier name, got {type(self.policy).__name__}")
        th = tuple(float(t) for t in self.ce_s_thresholds)
        if not th or not all(math.isfinite(t) for t in th):
            raise ValueError(f"ExperimentConfig.ce_s_thresholds must be one or more finite numbers, got "
                             f"{self.ce_s_thresholds!r}")
        object.__setattr__(self, "ce_s_thresholds", th)
        cols = self.discrete_features
        if (isinstance(cols, (str, bytes)) or not hasattr(cols, "__iter__")
                or not all(isinstance(j, int) and not isinstance(j, bool) and 0 <= j < 4 for j in cols)
                or len(set(cols)) != len(tuple(cols)) or len(tuple(cols)) >= 4):
            raise ValueError(f"ExperimentConfig.discrete_features must be distinct state columns 0..3 (not all "
                             f"four), got {cols!r}")
        object.__setattr__(self, "discrete_features", tuple(sorted(cols)))
        from cba.classifiers import CLASS_PRIORS

        if not (isinstance(self.class_prior, str) and self.class_prior in CLASS_PRIORS):
            raise ValueError(f"ExperimentConfig.class_prior must be one of {CLASS_PRIORS}, got {self.class_prior!r}")
        if self.class_prior != "empirical" and (self.policy != "gmm" or self.discrete_features):
            raise ValueError(f"ExperimentConfig.class_prior {self.class_prior!r} is the pooled GMM's option "
                             f"(policy 'gmm' without discrete_features)")
        if not (isinstance(self.distance_factor, numbers.Real) and self.distance_factor >= 0):
            raise ValueError(f"ExperimentConfig.distance_factor must be a number >= 0, got {self.distance_factor!r}")
        from cba import CONFIDENCE_MODES, CBAOptions  # the learner's own check of holdout and its policy

        try:
            CBAOptions(policy=self.policy, holdout=self.holdout)
        except ValueError as e:
            raise ValueError(f"ExperimentConfig: {e}") from None
        if not (isinstance(self.confidence, str) and self.confidence in CONFIDENCE_MODES):
            raise ValueError(f"ExperimentConfig.confidence must be one of {tuple(CONFIDENCE_MODES)} (CE_S sweeps "
                             f"its fixed thresholds: ce_s_thresholds), got {self.confidence!r}")
        w = self.confidence_weight
        if not (isinstance(w, numbers.Real) and not isinstance(w, bool) and math.isfinite(w) and w > 0):
            raise ValueError(f"ExperimentConfig.confidence_weight must be a finite number > 0, got {w!r}")
        if w != 1 and self.confidence != "multiple-net":
            raise ValueError(f"ExperimentConfig.confidence_weight is the weight of confidence 'multiple-net'; with "
                             f"{self.confidence!r} it would change nothing (got {w!r})")
        if not 0.0 <= self.dagger_beta_decay <= 1.0:
            raise ValueError(f"ExperimentConfig.dagger_beta_decay must be in [0, 1], got {self.dagger_beta_decay!r}")
        for name in ("env_kwargs", "teacher_kwargs"):
            if not isinstance(getattr(self, name), dict):
                raise TypeError(f"ExperimentConfig.{name} must be a dict, got {type(getattr(self, name)).__name__}")

    def to_dict(self) -> dict:
        """A JSON-ready dict of every field."""
        d = asdict(self)
        d["ce_s_thresholds"] = list(self.ce_s_thresholds)
        d["discrete_features"] = list(self.discrete_features)
        return d


def parse_seeds(text) -> list[int]:
    """Seeds from ``"3"``, ``"0-4"`` or ``"0,2,5-7"`` (sorted, without repeats).

    Example:
        >>> parse_seeds("0-4")
        [0, 1, 2, 3, 4]
        >>> parse_seeds("x")
        Traceback (most recent call last):
        ...
        ValueError: seeds must look like '0', '0-4' or '0,2,5-7', got 'x'
    """
    out = set()
    try:
        for part in str(text).split(","):
            part = part.strip()
            lo, hi = (int(p) for p in part.split("-", 1)) if "-" in part else (int(part), int(part))
            if lo < 0 or hi < lo:
                raise ValueError
            if hi > MAX_SEED or hi - lo + 1 + len(out) > MAX_SEEDS:
                raise OverflowError
            out.update(range(lo, hi + 1))
    except ValueError:
        raise ValueError(f"seeds must look like '0', '0-4' or '0,2,5-7', got {text!r}") from None
    except OverflowError:
        raise ValueError(f"seeds: at most {MAX_SEEDS} seeds, each at most {MAX_SEED}, got {text!r}") from None
    return sorted(out)


#: Bounds of `parse_seeds`: every seed is a run of minutes, and numpy seeds are 32-bit here.
MAX_SEEDS = 1000
MAX_SEED = 2**32 - 1


def parse_methods(text) -> list[str]:
    """Method names from ``"all"``, ``"cba"`` or ``"cd,cba"``, in the order of `METHOD_NAMES`.

    Example:
        >>> parse_methods("cba,tg")
        ['tg', 'cba']
        >>> len(parse_methods("all"))
        7
    """
    names = [p.strip().lower().replace("_", "-") for p in str(text).split(",") if p.strip()]
    if "all" in names:
        return list(METHOD_NAMES)
    canon = {m.replace("_", "-"): m for m in METHOD_NAMES}
    bad = [n for n in names if n not in canon]
    if bad or not names:
        raise ValueError(f"unknown method {', '.join(bad) or repr(text)}; expected one of "
                         f"{', '.join(METHOD_NAMES)} or all")
    chosen = {canon[n] for n in names}
    return [m for m in METHOD_NAMES if m in chosen]
