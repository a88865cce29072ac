"""The learner of Algorithm 2: the training set T, the classifier C and the two thresholds.

`CBAMixin` holds the learner so that any class can inherit it; `CBALearner` is the plain class
(the Gymnasium wrapper holds one). Its primitives are the lines of Algorithm 2 that touch T, C and
the thresholds; `cba.Algorithm2` strings them into the algorithm's time step (initial phase,
action completion, waiting, "a key right after an autonomous step corrects it"). Used alone, one
time step is::

    d = learner.decide(s)            # lines 7-9: (a_p, c, db), nearest-neighbour distance, the test
    if d.autonomous:
        execute(d.action)            # line 10; s_c <- s (line 11) is kept by the learner
        ...                          # while it runs, a teacher's key is a correction:
        learner.correct(a_c)         # lines 22-26: T <- T u {(s_c, a_c)}
    else:
        a_d = ask_teacher()          # lines 13-14; None means "no answer yet": decide again next step
        if a_d is not None:
            learner.demonstrate(s, a_d)   # lines 16-18
            execute(a_d)                  # line 19

The classifier and both thresholds are retrained after every ``retrain_every`` new
demonstrations (section 6.1 uses 10), or on demand with `retrain`.

How the multiple thresholds are computed (section 4.2.2): the demonstrations are split at random
(``holdout`` of them held out); a classifier is fitted on the rest and classifies the held-out
part; each misclassified held-out point is attributed to the boundary that claimed it, and each
boundary's threshold is the mean (or max, or mean + k std) of those confidences, 0 where there
were none. The policy then in force is a classifier fitted on *all* demonstrations (so a
correction always reaches the policy), with the same numbers of components; a misclassified
held-out point is attributed to that classifier's boundary of the wrongly chosen action.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .methods import Method, get_method
from .options import CONFIDENCE_MODES, DEFAULT_POLICY, OPTION_NAMES, OUT_OF_BAG, PAPER_POLICY, CBAOptions
from .records import MAX_ABS_STATE, SOURCES, Decision, Demonstration
from .records import is_integer as _integer
from .saved import (check_demonstrations, check_model_info, check_saved_learner, policy_from_json, policy_to_json,
                    read_json_file, software_versions)
from .thresholds import apply_autonomy, boundary_thresholds, mean_nearest_neighbour_distance

__all__ = ["CBAMixin", "CBALearner", "CBAOptions", "FittedModel", "CONFIDENCE_MODES", "OPTION_NAMES", "MAX_ABS_STATE"]


_FORMAT = "cba-learner"
_VERSION = 1


@dataclass(frozen=True)
class _Model:
    """Everything `decide` needs, swapped in as one reference (safe to build in another thread)."""

    classifier: object
    thresholds: np.ndarray | None  # per boundary (multiple), or None
    single: float | None  # fixed threshold (single), or None
    nearest: "_Nearest"
    cells: "_Cells | None"  # with familiar_cells and discrete_features: the nearest per cell
    distance_threshold: float
    confidence_bounds: tuple[float, float]
    trained_on: int
    components: dict | None


@dataclass(frozen=True, eq=False)
class FittedModel:
    """A model fitted by `CBALearner.fit_model` and not yet in force, with what it was fitted from."""

    model: _Model
    demonstrations: tuple  # the Demonstration objects it was trained on
    options: CBAOptions
    start: dict | None  # the GMM counts the fit started from
    fixed: bool  # the counts were given (a replay's model record), not searched

    def fits(self, learner, trained_on, components) -> bool:
        """Whether this is the model ``learner.retrain(trained_on, components=components)`` would fit now
        (the fit is deterministic given these; the demonstrations are compared as the very objects)."""
        demos = learner._demos
        return (self.options == learner._options and len(self.demonstrations) == trained_on <= len(demos)
                and self.fixed == (components is not None) and self.start == learner._start(components)
                and all(a is b for a, b in zip(self.demonstrations, demos)))


#: The relative resolution of the query distance (computed as |x|^2 - 2 x.s + |s|^2, whose rounding
#: leaves about 1e-8 x |x|): tau_dist's floor with ``demonstrated_familiar``, times the largest norm
#: (measured from the first state when the states lie far from 0 for their spread, `OFFSET_RATIO`).
DISTANCE_RESOLUTION = 1e-6


class CBAMixin:
    """Confidence-Based Autonomy as a mixin: call `_cba_setup` from your ``__init__``.

    The options are those of `cba.CBAOptions` (``policy``, ``method``, ``confidence``,
    ``distance_factor``, ``retrain_every``, ``auto_retrain``, ``autonomy``, ``holdout``,
    ``confidence_std``, ``confidence_weight``, ``actions``, ``n_features``, ``seed``, ``warm_start``,
    ``demonstrated_familiar``, ``familiar_cells``, ``retrain_on_repeat``). The mixin gives any
    class the learner's API: `decide`, `demonstrate`, `correct`, `teacher_input`, `act`, `fit`,
    `retrain`, `save`/`restore`; a time step of Algorithm 2 around it is `cba.Algorithm2`'s.

    Example:
        >>> class Agent(CBAMixin):
        ...     def __init__(self, name):
        ...         self.name = name
        ...         self._cba_setup("gmm", method="cd", seed=1)
        >>> agent = Agent("r2").fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1])
        >>> agent.act([5.5]), agent.options.method
        (1, 'cd')
    """

    def __getattr__(self, name):
        # only reached when normal lookup fails: a subclass that never called _cba_setup
        if name in ("_options", "_demos", "_model", "method", "_autonomy"):
            raise AttributeError(f"{type(self).__name__} has no CBA state: call self._cba_setup(policy, **options) "
                                 f"in its __init__ (cba.CBAMixin)")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def _cba_setup(self, policy=DEFAULT_POLICY, **options):
        """Set the learner up with `cba.CBAOptions` (``policy`` and ``**options``, or a `CBAOptions`
        as ``policy``), validated once."""
        if isinstance(policy, CBAOptions):
            self._options = policy.replace(**options) if options else policy
        else:
            self._options = CBAOptions(policy, **options)
        m = get_method(self._options.method)
        self.method: Method = m
        self._autonomy = self._options.autonomy
        self._demos: list[Demonstration] = []
        self._model: _Model | None = None
        self._t = 0
        self._forget_step()
        self._lock = threading.Lock()

    def _forget_step(self):
        """No decision in progress: no s_c to correct, no request awaiting its answer."""
        self._s_c = None
        self._s_c_step = None
        self._executing_autonomous = False
        self._awaiting = False
        self.last_decision: Decision | None = None

    # -- configuration ----------------------------------------------------------------------

    @property
    def options(self) -> CBAOptions:
        """The learner's configuration (frozen; ``n_features`` is filled in by the first state)."""
        return self._options

    @property
    def cba_config(self) -> dict:
        """`options` as a dict (what `save` writes and `CBALearner(**config)` takes)."""
        return self._options.to_dict()

    @property
    def autonomy(self) -> float:
        """The sliding control: 0 always ask, 0.5 the learned thresholds, 1 never ask."""
        return self._autonomy

    @autonomy.setter
    def autonomy(self, value):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 <= value <= 1.0:
            raise ValueError(f"autonomy must be a number in [0, 1], got {value!r}")
        self._autonomy = float(value)

    @property
    def auto_retrain(self) -> bool:
        """Whether `demonstrate`/`correct` retrain inline when due (else the caller runs `retrain`)."""
        return self._options.auto_retrain

    @auto_retrain.setter
    def auto_retrain(self, value):
        self._options = self._options.replace(auto_retrain=value)

    @property
    def demonstrations(self) -> tuple[Demonstration, ...]:
        """The training set T, oldest first."""
        return tuple(self._demos)

    def demonstration_counts(self) -> dict:
        """How many demonstrations came from each source."""
        out = {s: 0 for s in ("initial", "requested", "corrective", "teacher")}
        for d in self._demos:
            out[d.source] += 1
        return out

    @property
    def timestep(self) -> int:
        """How many times `decide` has been called."""
        return self._t

    @property
    def retrain_due(self) -> bool:
        """True when ``retrain_every`` demonstrations have arrived since the model was trained, or
        (``retrain_on_repeat``) two of them have the same state."""
        trained_on = self.trained_on
        new = len(self._demos) - trained_on
        if new >= self._options.retrain_every:
            return True
        if not (self._options.retrain_on_repeat and new >= 2):
            return False
        pending = self._demos[trained_on:]
        return len({d.state for d in pending}) < len(pending)

    @property
    def trained_on(self) -> int:
        """How many demonstrations the model in force was trained on (0: none yet)."""
        m = self._model
        return 0 if m is None else m.trained_on

    @property
    def model(self):
        """The model in force: an immutable object with ``trained_on`` and ``components`` that is
        replaced (a new identity) by every retrain; None before the first."""
        return self._model

    @property
    def model_info(self) -> dict:
        """What pins the current model down for a replay: ``trained_on`` and GMM ``components``."""
        m = self._model
        if m is None:
            return {"trained_on": 0, "components": None}
        return {"trained_on": m.trained_on,
                "components": None if m.components is None else {str(k): v for k, v in m.components.items()}}

    @property
    def thresholds(self) -> dict:
        """The learned thresholds (before the autonomy knob): per boundary, single, and distance."""
        m = self._model
        if m is None:
            return {"confidence": math.inf, "distance": 0.0}
        conf = m.thresholds.tolist() if m.thresholds is not None else (m.single if m.single is not None else None)
        return {"confidence": conf, "distance": m.distance_threshold}

    # -- validation -------------------------------------------------------------------------

    def _check_state(self, state) -> np.ndarray:
        try:
            s = _real_array(state)
        except (TypeError, ValueError):
            raise ValueError(f"state must be a sequence of real numbers, got {state!r}") from None
        if s.ndim != 1 or s.size == 0:
            raise ValueError(f"state must be a flat vector, got shape {s.shape}")
        n = self._options.n_features
        if n is not None and s.size != n:
            raise ValueError(f"state has length {s.size}, expected {n}")
        values = s.tolist()
        if not (all(map(math.isfinite, values)) and -MAX_ABS_STATE <= min(values) and max(values) <= MAX_ABS_STATE
                if s.size <= 64
                else bool((np.abs(s) <= MAX_ABS_STATE).all())):  # small: a list is faster
            if not np.isfinite(s).all():
                raise ValueError(f"state contains NaN or inf: {s.tolist()}")
            raise ValueError(f"state values must lie within +-{MAX_ABS_STATE:g} (larger ones overflow the "
                             f"forests' float32 copies), got {s.tolist()}")
        return s

    def _check_action(self, action) -> int:
        if isinstance(action, bool) or not isinstance(action, numbers.Integral):
            raise ValueError(f"action must be an integer, got {action!r}")
        if not -2**63 <= int(action) < 2**63:  # the classifiers take 64-bit labels
            raise ValueError(f"action must fit in a 64-bit integer, got {action!r}")
        known = self._options.actions
        if known is not None and int(action) not in known:
            raise ValueError(f"action {action!r} is not one of the known actions {list(known)}")
        return int(action)

    # -- Algorithm 2 --------------------------------------------------------------------------

    def decide(self, state) -> Decision:
        """Lines 7-9 of Algorithm 2: query the policy and choose between acting and asking.

        An autonomous decision remembers its state as s_c (line 11) for `correct`.

        Example:
            >>> learner = CBALearner()
            >>> learner.decide([0.0, 1.0]).autonomous   # no data yet: tau_conf = inf, tau_dist = 0
            False
        """
        s = self._check_state(state)
        if self._options.n_features is None:
            self._options = self._options.replace(n_features=s.size)
        return self._decide_checked(s)

    def query(self, state) -> Decision:
        """The `Decision` `decide` would make for ``state`` now, without making it: no timestep
        passes and nothing is remembered for `correct` (for judging where the agent would ask).

        Example:
            >>> learner = CBALearner().fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1])
            >>> d = learner.query([5.5])
            >>> d.action, d.autonomous == learner.decide([5.5]).autonomous, learner.timestep
            (1, True, 1)
        """
        return self._query(self._check_state(state), self._model)

    def _decide_checked(self, s) -> Decision:
        """`decide` for a state already checked (a flat finite float array of the right length)."""
        self._t += 1
        d = self._query(s, self._model)
        self.last_decision = d
        if d.autonomous:
            self._s_c, self._s_c_step = s, self._t
            self._executing_autonomous = True
            self._awaiting = False
        else:
            self._executing_autonomous = False
            self._awaiting = True
        return d

    def _query(self, s, model) -> Decision:
        if model is None:
            return Decision(None, math.nan, None, math.inf, math.inf, 0.0, False, 0)
        a, c, b = model.classifier.classify(s[None, :])
        a, c, b = int(a[0]), float(c[0]), int(b[0])
        if model.thresholds is not None:
            tc = float(model.thresholds[b])
        elif model.single is not None:
            tc = float(model.single)
        else:
            tc = -math.inf
        tc, td = apply_autonomy(self._autonomy, tc, model.distance_threshold, model.confidence_bounds)
        # the nearest of the state's cell (none: an unseen cell, distance inf) where the distance test is on
        nearest = model.nearest if model.cells is None or td == math.inf else model.cells.nearest(s)
        dist = math.inf if nearest is None else nearest.distance(s)
        if not (c == c and (dist < math.inf or nearest is None)):  # NaN confidence, or a distance that overflowed
            raise ValueError(f"the policy's confidence ({c}) or distance ({dist}) for this state is not a finite "
                             f"number; state values must lie within +-{MAX_ABS_STATE:g}")
        return Decision(a, c, b, dist, tc, td, bool(c > tc and dist < td), model.trained_on)

    def demonstrate(self, state, action, *, source=None, retrain=True) -> Demonstration:
        """Label ``state`` with the teacher's ``action`` (lines 15-18).

        With ``auto_retrain`` the classifier and thresholds are retrained when due (lines 17-18);
        ``retrain=False`` leaves that to the caller (`cba.Algorithm2` defers a retrain so that each
        decision uses the model that was in force when its time step began).

        ``source`` defaults to ``"requested"`` when the agent's last decision asked and has not
        been answered yet, else ``"teacher"`` (a teacher-initiated demonstration). Use
        ``source="initial"`` for the non-interactive start.

        Example:
            >>> learner = CBALearner(retrain_every=1)
            >>> _ = learner.decide([0.0, 0.0])
            >>> learner.demonstrate([0.0, 0.0], 1).source
            'requested'
        """
        s = self._check_state(state)
        a = self._check_action(action)
        if self._options.n_features is None:
            self._options = self._options.replace(n_features=s.size)
        if source is None:
            source = "requested" if self._awaiting else "teacher"
        demo = Demonstration(tuple(s.tolist()), a, source, self._t)
        self._awaiting = False
        self._executing_autonomous = False
        self._add(demo, retrain)
        return demo

    def correct(self, action, *, retrain=True) -> Demonstration:
        """A corrective demonstration: label s_c, the state of the last autonomous decision (lines 22-26).

        ``retrain`` as for `demonstrate`.

        Raises:
            ValueError: when the action being executed is not an autonomous one (nothing to correct).

        Example:
            >>> learner = CBALearner(method="cd").fit([[0.0], [1.0]], [0, 0])
            >>> d = learner.decide([0.1])
            >>> learner.correct(1).state
            (0.1,)
        """
        a = self._check_action(action)
        if self._s_c is None:
            raise ValueError("correct() needs an autonomous decision to correct; the agent has not acted on its own yet")
        if not self._executing_autonomous:
            raise ValueError("correct() applies while an autonomous action runs; the last action was the teacher's")
        demo = Demonstration(tuple(self._s_c.tolist()), a, "corrective", self._s_c_step)
        self._add(demo, retrain)
        return demo

    def teacher_input(self, state, action, *, retrain=True) -> Demonstration | None:
        """What a teacher's key means under the method, as the terminal app and the wrapper use it.

        - The agent asked and waits: a demonstration for ``state`` (``"requested"``).
        - The agent acts on its own and the method takes corrections (cd, cba): a correction of s_c.
        - The method is teacher-guided (tg): a demonstration for ``state`` (``"teacher"``).
        - Otherwise the key is ignored and None is returned.

        Example:
            >>> learner = CBALearner(method="tg").fit([[0.0], [1.0]], [0, 1])
            >>> _ = learner.decide([0.2]); learner.teacher_input([0.2], 1).source
            'teacher'
        """
        if self._awaiting:
            return self.demonstrate(state, action, source="requested", retrain=retrain)
        if self._executing_autonomous and self.method.corrections:
            return self.correct(action, retrain=retrain)
        if self.method.teacher_initiated:
            return self.demonstrate(state, action, source="teacher", retrain=retrain)
        self._check_action(action)
        return None

    def act(self, state) -> int:
        """The learned policy's action, never asking (for use after learning).

        Example:
            >>> CBALearner().fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1]).act([5.5])
            1
        """
        s = self._check_state(state)
        if self._model is None:
            raise ValueError("act() needs a trained policy; give demonstrations first (fit or demonstrate)")
        return int(self._model.classifier.classify(s[None, :])[0][0])

    def act_batch(self, states) -> np.ndarray:
        """`act` for many states at once (rows of a 2-D array): one classifier call, the same actions.

        For evaluating a policy on several episodes run in step (``wrappers.highway.evaluate_segments``
        with ``batched=True``); a row gets exactly the action `act` gives it.

        Example:
            >>> CBALearner().fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1]).act_batch([[5.5], [0.5]]).tolist()
            [1, 0]
        """
        X = _state_rows(states, "act_batch:")
        if X.ndim != 2 or X.shape[0] == 0:
            raise ValueError(f"act_batch: states must be a non-empty 2-D array (one state per row), got shape {X.shape}")
        for row in X:
            self._check_state(row)
        if self._model is None:
            raise ValueError("act_batch() needs a trained policy; give demonstrations first (fit or demonstrate)")
        return np.asarray(self._model.classifier.classify(X)[0]).astype(int)

    def fit(self, states, actions, *, source="initial"):
        """Add a batch of demonstrations (e.g. the 300-point non-interactive start) and retrain now.

        ``source`` is one of `cba.SOURCES` for all of them, or a sequence with one per state (the
        demonstrations of a recording, `wrappers.export.recording_demonstrations`). Nothing is
        added when any state, action or source is bad, or when the classifier cannot be fitted
        on them.

        Returns:
            self.

        Example:
            >>> CBALearner().fit([[0.0], [1.0]], [0, 1]).trained_on
            2
        """
        X = _state_rows(states, "fit()")
        if isinstance(actions, (str, bytes)) or not hasattr(actions, "__iter__"):
            raise ValueError(f"fit() actions must be a sequence with one action per state, got {actions!r}")
        y = list(actions)
        if X.ndim == 2 and len(X) == 0 and not y:
            raise ValueError("fit() needs at least one demonstration, got none")
        if X.ndim != 2 or len(X) != len(y):
            raise ValueError(f"fit() needs a 2-D array of states and one action per state, got shape {X.shape} "
                             f"and {len(y)} actions")
        if not isinstance(source, str) and not hasattr(source, "__iter__"):
            raise ValueError(f"fit() source must be one of {SOURCES} or a sequence of them, got {source!r}")
        sources = [source] * len(y) if isinstance(source, str) else list(source)
        if len(sources) != len(y):
            raise ValueError(f"fit() needs one source per state, got {len(sources)} for {len(y)} states")
        new, n_features = [], self._options.n_features
        for i, (row, a, src) in enumerate(zip(X, y, sources)):
            try:
                s = self._check_state(row)
                if n_features is not None and s.size != n_features:
                    raise ValueError(f"state has length {s.size}, expected {n_features}")
                n_features = s.size
                new.append(Demonstration(tuple(s.tolist()), self._check_action(a), src, self._t))
            except ValueError as e:
                raise ValueError(f"fit() row {i}: {e}") from None
        options, before = self._options, len(self._demos)
        if options.n_features is None:
            self._options = options.replace(n_features=n_features)
        self._demos.extend(new)
        try:
            self.retrain()
        except BaseException:  # the classifier refused them: the learner is as it was
            del self._demos[before:]
            self._options = options
            raise
        return self

    def _add(self, demo, retrain=True):
        self._demos.append(demo)
        if retrain and self._options.auto_retrain and self.retrain_due:
            self.retrain()

    # -- training ---------------------------------------------------------------------------

    def retrain(self, upto=None, *, components=None):
        """Retrain the classifier and both thresholds on the first ``upto`` demonstrations (all by default).

        Safe to call from a worker thread: the new model replaces the old one in a single step.
        ``components`` (``{action: k}``) fixes the GMM's component counts, as a replay does.
        """
        if upto is not None and not (_integer(upto) and 0 <= upto <= len(self._demos)):
            raise ValueError(f"retrain(upto) must be an integer in [0, {len(self._demos)}] (the number of "
                             f"demonstrations), got {upto!r}")
        if components is not None:
            components = _checked_components(components)
        with self._lock:
            demos = self._demos[: len(self._demos) if upto is None else int(upto)]
            if not demos:
                return self
            start = self._start(components)
            model = self._build(demos, start, fixed=components is not None)
            self._model = model
        return self

    def _start(self, components):
        """The GMM component counts a retrain starts from now: ``components`` as given, else the model
        in force's (``warm_start``), else None (a search from scratch)."""
        if components is not None:
            return {int(k): int(v) for k, v in components.items()}
        prev = self._model
        if prev is not None and prev.components is not None and self._options.warm_start:
            return prev.components
        return None

    def fit_model(self, upto, *, components=None) -> "FittedModel":
        """Fit, without putting it in force, the model that ``retrain(upto, components=...)`` would put in
        force now; ``sync_model(upto, components, fitted=it)`` puts it in force later if it is still the same
        model then (the same first ``upto`` demonstrations, options and start), and fits again otherwise.

        Safe to call from a worker thread while the learner goes on deciding: a replay fits the next
        model as soon as its demonstrations are in, so the frame that needs it finds it fitted (or waits
        only for what is left of the fit).

        Example:
            >>> learner = CBALearner(retrain_every=100)
            >>> _ = learner.fit([[0.0], [0.1], [1.0], [1.1]], [0, 0, 1, 1])
            >>> ahead = learner.fit_model(2)          # the model a replay needs a few frames later
            >>> learner.trained_on
            4
            >>> learner.sync_model(2, fitted=ahead).model is ahead.model
            True
        """
        if not (_integer(upto) and 1 <= upto <= len(self._demos)):
            raise ValueError(f"fit_model(upto) must be an integer in [1, {len(self._demos)}] (the number of "
                             f"demonstrations), got {upto!r}")
        if components is not None:
            components = _checked_components(components)
        options, demos, start = self._options, tuple(self._demos[: int(upto)]), self._start(components)
        model = self._build(list(demos), start, fixed=components is not None, cfg=options)
        return FittedModel(model, demos, options, start, components is not None)

    def sync_model(self, trained_on, components=None, *, fitted=None):
        """Make the model in force the one trained on the first ``trained_on`` demonstrations (for
        replays); ``fitted`` (from `fit_model`) is used instead of a fit when it is that model."""
        if not (_integer(trained_on) and 0 <= trained_on <= len(self._demos)):
            raise ValueError(f"sync_model(trained_on) must be an integer in [0, {len(self._demos)}] (the number of "
                             f"demonstrations), got {trained_on!r}")
        if components is not None:  # as {"action": count}, whatever the keys' type
            components = _checked_components(components)
        m = self._model
        if trained_on == 0:
            self._model = None
        elif m is None or m.trained_on != trained_on or (components is not None and m.components is not None
                                                          and {str(k): v for k, v in m.components.items()} != components):
            if isinstance(fitted, FittedModel) and fitted.fits(self, trained_on, components):
                with self._lock:
                    self._model = fitted.model
            else:
                self.retrain(trained_on, components=components)
        return self

    def _classifier(self, start, fixed, cfg=None):
        cfg = self._options if cfg is None else cfg
        from .classifiers import make_classifier  # scikit-learn, on first use

        cells = cfg.discrete_features
        if cells and cfg.n_features is not None and len(cells) >= cfg.n_features:
            cells = None  # every column discrete: nothing for the cell mixture's Gaussians
        clf = make_classifier(cfg.policy, seed=0, start_components=start, discrete_features=cells)
        if fixed and hasattr(clf, "search") and hasattr(clf, "start_components"):  # a GMM: the counts as given
            clf.search = False
        return clf

    def _build(self, demos, start, fixed, cfg=None) -> _Model:
        cfg = self._options if cfg is None else cfg  # fit_model passes the options it read
        n = len(demos)
        X = np.array([d.state for d in demos])
        y = np.array([d.action for d in demos])
        rng = np.random.default_rng([cfg.seed, n])
        seed = int(rng.integers(2**31 - 1))
        clf = self._classifier(start, fixed, cfg)
        _set_seed(clf, seed)
        clf.fit(X, y)
        components = getattr(clf, "components_", None)
        thresholds = single = None
        conf = cfg.confidence
        if isinstance(conf, str):
            thresholds = np.zeros(clf.n_boundaries_)
            if cfg.holdout == OUT_OF_BAG:  # no second fit (CBAOptions checked that the policy can do this)
                if n >= 4:
                    a_m, c, b, used = clf.classify_out_of_bag(X, y)
                    thresholds = boundary_thresholds(clf.n_boundaries_, b, c, a_m != y[used], CONFIDENCE_MODES[conf],
                                                     cfg.confidence_std, weight=cfg.confidence_weight)
            elif n >= 4 and 1 <= (h := int(round(cfg.holdout * n))) < n:
                idx = rng.permutation(n)
                test, train = idx[:h], idx[h:]
                probe = self._classifier(components, fixed=True, cfg=cfg)
                _set_seed(probe, seed)
                probe.fit(X[train], y[train])
                a_m, c, _ = probe.classify(X[test])
                wrong = a_m != y[test]
                b = clf.boundaries_for(X[test], a_m)
                thresholds = boundary_thresholds(clf.n_boundaries_, b, c, wrong, CONFIDENCE_MODES[conf],
                                                 cfg.confidence_std, weight=cfg.confidence_weight)
        elif conf is not None:
            single = float(conf)
        from sklearn.neighbors import KDTree

        tree = KDTree(X)
        nearest = _Nearest(X)
        factor = cfg.distance_factor
        dist = math.inf if factor is None else factor * mean_nearest_neighbour_distance(X, tree)
        if cfg.demonstrated_familiar and factor is not None:  # a demonstrated state (d = 0) is familiar
            dist = max(dist, DISTANCE_RESOLUTION * max(1.0, math.sqrt(float(nearest.sq.max()))))
        cells = _Cells(X, cfg.discrete_features) if cfg.familiar_cells and cfg.discrete_features else None
        train_conf = clf.classify(X)[1]
        bounds = (float(train_conf.min()), float(train_conf.max()))
        return _Model(clf, thresholds, single, nearest, cells, dist, bounds, n, components)

    # -- persistence ------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """Configuration, demonstrations and what pins the model down, as JSON-ready data (no pickle)."""
        cfg = self._options.to_dict()
        cfg["policy"] = policy_to_json(cfg["policy"])
        cfg["autonomy"] = self._autonomy
        return {"format": _FORMAT, "version": _VERSION, "versions": software_versions(), "config": cfg,
                "timestep": self._t, "demonstrations": [d.to_dict() for d in self._demos], "model": self.model_info}

    @staticmethod
    def options_from_config(config, where="", field="config") -> dict:
        """Constructor options from a saved ``config`` (`to_dict`, a recording's ``learner`` header):
        the policy decoded from the table of `cba.saved` (a file never names code; one that names
        none gets ``"gmm"``, every learner's default until 2026-12-17), ``demonstrated_familiar``,
        ``familiar_cells`` and ``retrain_on_repeat`` False when the file does not name them (they
        came on 2026-12-18 and 2026-12-21), keys this version does not know dropped, and every
        value checked as the constructor checks it.

        Raises:
            ValueError: a value the constructor would refuse; the message starts with ``where``
                (the file) and names the ``field`` (``config`` in a saved learner, ``learner`` in
                a recording's header).

        Example:
            >>> CBAMixin.options_from_config({"policy": "random-forest", "method": "cd", "future_option": 1})
            ... # doctest: +NORMALIZE_WHITESPACE
            {'policy': 'random-forest', 'method': 'cd', 'demonstrated_familiar': False, 'familiar_cells': False,
             'retrain_on_repeat': False}
            >>> CBAMixin.options_from_config({"method": "cd"})["policy"]
            'gmm'
        """
        prefix = f"{where}: " if where else ""
        if not isinstance(config, dict):
            raise ValueError(f"{prefix}{field}: the learner configuration must be an object, "
                             f"got {type(config).__name__}")
        out = {k: v for k, v in config.items() if k in OPTION_NAMES}
        # a file written before the option existed decided without it
        out.setdefault("demonstrated_familiar", False)
        out.setdefault("familiar_cells", False)
        out.setdefault("retrain_on_repeat", False)
        # a file that names no policy was written when the mixture was every learner's default
        out["policy"] = policy_from_json(out["policy"], where, f"{field}.policy") if "policy" in out else PAPER_POLICY
        try:
            CBAOptions(**out)  # the constructor's own checks
        except (ValueError, TypeError) as e:
            raise ValueError(f"{prefix}{field}: learner configuration: {e}") from None
        return out

    def save(self, path):
        """Write `to_dict` as JSON to ``path``, whole or not at all: the text goes to a temporary
        file beside it, which then replaces ``path``, so a failed write (a full disk) leaves a file
        that was there as it was."""
        text = json.dumps(self.to_dict(), indent=1)
        target = Path(path)
        tmp = target.with_name(f".{target.name}.{os.getpid()}.{threading.get_ident()}.tmp")  # one per writer
        try:
            with open(tmp, "w") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())  # on disk before it replaces the old file
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)
        return path

    def restore(self, data, *, where=None):
        """Replace demonstrations and model with those of `to_dict` output (or a saved file's path).

        Everything is checked before anything changes: a bad ``data`` raises ValueError naming
        ``where`` (the file) and the field, and leaves the learner as it was. A restore also ends
        the decision in progress: the old session's s_c can no longer be corrected, and no request
        awaits an answer.
        """
        if isinstance(data, (str, Path)):
            where, data = str(data), _read_learner_file(data)
        where = "learner data" if where is None else where
        check_saved_learner(data, where)
        cfg = self._options
        try:
            demos = check_demonstrations(data.get("demonstrations", []), cfg.n_features, cfg.actions)
            t = data.get("timestep", max((d[3] for d in demos), default=0))
            n, components = check_model_info(data.get("model") or {}, len(demos))
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        before = (self._demos, self._t, self._model, self._options)
        try:
            self._demos = [Demonstration(*d) for d in demos]
            if demos and cfg.n_features is None:
                self._options = cfg.replace(n_features=len(demos[0][0]))
            self._t = int(t)
            self._model = None
            if n:
                self.retrain(n, components=components)
        except (ValueError, TypeError, ArithmeticError, MemoryError) as e:  # the data could not be learned
            self._demos, self._t, self._model, self._options = before
            raise ValueError(f"{where}: the saved demonstrations cannot be learned: {e}") from None
        self._forget_step()
        return self


def _checked_components(components) -> dict:
    """GMM component counts ``{action: k}`` as given to `retrain`, `fit_model` or `sync_model`, checked
    (a ValueError names what is wrong) and as ``{"action": k}``."""
    return check_model_info({"trained_on": 0, "components": components}, 0)[1]


def _real_array(values) -> np.ndarray:
    """``values`` as a float array; TypeError for what is not real numbers (None, "1", complex), which
    ``np.asarray(..., dtype=float)`` would turn into numbers or NaN."""
    x = np.asarray(values)
    if x.dtype.kind not in "biuf" and not (x.dtype.kind == "O" and all(
            isinstance(v, numbers.Real) for v in x.reshape(-1).tolist())):
        raise TypeError
    return x.astype(float, copy=False)


def _state_rows(states, where) -> np.ndarray:
    """``states`` as a float array, refusing what `CBAMixin._check_state` refuses in one state."""
    try:
        return _real_array(states)
    except (TypeError, ValueError, OverflowError):
        text = repr(states)
        text = text if len(text) <= 80 else text[:77] + "..."
        raise ValueError(f"{where} states must be rows of real numbers, got {text}") from None


#: States whose largest norm is more than this many times their spread (e.g. raw coordinates far
#: from 0) are measured from the first of them: |x|^2 - 2 x.s + |s|^2 rounds off about 1e-8 x |x|.
OFFSET_RATIO = 1e3


class _Nearest:
    """Exact nearest-neighbour distance for one query: |x|^2 - 2 x.s + |s|^2 over all states.

    For a single query this costs a matrix-vector product, a few times less than a KDTree query's
    call overhead at the sizes of interactive teaching. States far from 0 for their spread
    (`OFFSET_RATIO`) are first shifted by the first state, so the rounding stays small next to
    their distances; ``sq`` holds the squared norms as measured (the floor of ``tau_dist``).
    """

    def __init__(self, X):
        X = np.ascontiguousarray(X, dtype=float)
        sq = np.einsum("ij,ij->i", X, X)
        spread = float(np.sqrt(np.max(np.sum((X - X.mean(axis=0)) ** 2, axis=1))))
        self.origin = None
        if 0.0 < spread and math.sqrt(float(sq.max())) > OFFSET_RATIO * spread:  # one state: nothing to resolve
            self.origin = X[0].copy()
            X = X - self.origin
            sq = np.einsum("ij,ij->i", X, X)
        self.X, self.sq = X, sq

    def distance(self, s) -> float:
        if self.origin is not None:
            s = s - self.origin
        d2 = self.sq - 2.0 * (self.X @ s) + float(s @ s)
        return math.sqrt(max(float(d2.min()), 0.0))


class _Cells:
    """The demonstrations grouped by the state's discrete values (``familiar_cells``): one
    `_Nearest` per cell."""

    def __init__(self, X, columns):
        self.columns = np.array(columns, dtype=np.intp)
        rows = {}
        for i, x in enumerate(X):
            rows.setdefault(self.key_of(x), []).append(i)
        self.table = {key: _Nearest(X[idx]) for key, idx in rows.items()}

    def key_of(self, s) -> bytes:
        return np.ascontiguousarray(s[self.columns] + 0.0).tobytes()  # + 0.0: -0.0 is the cell of 0.0

    def nearest(self, s) -> "_Nearest | None":
        """The table of the state's cell; None for a cell no demonstration has."""
        return self.table.get(self.key_of(s))


def _set_seed(clf, seed):
    if hasattr(clf, "search") and hasattr(clf, "random_state"):  # a GaussianMixtureClassifier
        clf.random_state = seed


def _read_learner_file(path):
    return read_json_file(path, "saved learner")


class CBALearner(CBAMixin):
    """Confidence-Based Autonomy as a plain object. Options are those of `CBAMixin`.

    Example:
        >>> learner = CBALearner("gmm", method="cba", seed=0)
        >>> learner.fit([[0, 0.0], [0, 1.0], [1, 5.0], [1, 6.0]], [0, 0, 1, 1]).trained_on
        4
        >>> learner.decide([1, 5.5]).action
        1
    """

    def __init__(self, policy=DEFAULT_POLICY, **options):
        self._cba_setup(policy, **options)

    def __repr__(self):
        c = self._options
        return (f"CBALearner({c.policy!r}, method={c.method!r}, confidence={c.confidence!r}, "
                f"demonstrations={len(self._demos)})")

    @classmethod
    def load(cls, source):
        """A learner from `save` output (path) or `to_dict` output; retrains and decides the same.

        The file is data only: its policy comes from the table of `cba.saved`, every field is
        checked, and anything wrong is a ValueError naming the file and the field.

        Example:
            >>> import tempfile, os
            >>> a = CBALearner().fit([[0.0], [1.0], [5.0], [6.0]], [0, 0, 1, 1])
            >>> path = os.path.join(tempfile.mkdtemp(), "learner.json")
            >>> b = CBALearner.load(a.save(path))
            >>> a.decide([5.2]) == b.decide([5.2])
            True
        """
        where = str(source) if isinstance(source, (str, Path)) else "learner data"
        data = _read_learner_file(source) if isinstance(source, (str, Path)) else source
        check_saved_learner(data, where)
        return cls(**cls.options_from_config(data["config"], where)).restore(data, where=where)
