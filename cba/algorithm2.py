"""Algorithm 2 of the paper as a state machine: the one place a time step of CBA is written.

The Gymnasium wrapper (`wrappers.ConfidenceBasedAutonomy`), and through it the terminal app and
the paper's experiment, call `Algorithm2.step` once per time step; none of them re-implements a
branch of it. The learner (`cba.CBALearner`) holds the training set T, the classifier C and the
thresholds; this machine holds what Algorithm 2 keeps between time steps.

Phases (`Phase`)::

    INITIAL ──(initial_demos reached)──> DECIDING ──(confident and familiar: a_p runs)──> EXECUTING
                                            │  ^                                           │
                  (asks, no answer yet)     v  │ (answer a_d: it runs)                     │
                                          WAITING ───────────────────────> EXECUTING <─────┘
                                                                          (action_complete: DECIDING)

Events: a new state s (every time step, line 5), a teacher key (or None), and whether the
running action completed (``action_complete``, line 6; an env whose actions take several steps,
such as a lane change, reports it).

Each transition in `Algorithm2.step`, by line of Algorithm 2:

- line 6 false (an action still runs): no decision; the running action is executed again; a key
  is `CBALearner.teacher_input` (lines 21-26: a correction of s_c under cd/cba; a teacher label
  under tg; else ignored);
- the non-interactive start (section 6.1): every decision point is a demonstration (the key, the
  teacher's answer, or ``idle_action``);
- lines 7-9: ``(a_p, c, db) <- C(s)``, ``d <- NearestNeighbor(s)``, the test ``c > tau_conf and
  d < tau_dist`` (`CBALearner.decide`). Before it, under cd/cba, a key that comes right after an
  autonomous step corrects that step (lines 21-26 for the action that just ran: the teacher saw
  it run); the retrain it makes due waits until after this decision, so every decision uses the
  model in force when its time step began;
- lines 10-11: the agent executes a_p; s_c <- s (kept by the learner);
- lines 12-19: it asks (line 13); the answer a_d (line 14: the key, or ``ask()``) is added to T
  and retrained on (lines 15-18, `CBALearner.demonstrate`), then executed (line 19); no answer
  (a_d = NULL, line 15) leaves the machine WAITING: nothing is executed, and the next step decides
  again;
- after the agent's action ran, `Algorithm2.after_action` takes the teacher's answer to "was that
  right?" (lines 21-26).

Example:
    >>> from cba import CBALearner
    >>> loop = Algorithm2(CBALearner(method="cba", autonomy=1.0), initial_demos=2)
    >>> [loop.step([0.0], key).source for key in (0, 1)]          # the non-interactive start
    ['initial', 'initial']
    >>> step = loop.step([0.1]); step.source, step.action, loop.phase.name
    ('agent', 0, 'EXECUTING')
    >>> loop.step([0.2], key=1).counted_as                        # corrects the decision of [0.1]
    'corrective'
"""

from __future__ import annotations

import enum
from typing import NamedTuple

from .records import Decision

__all__ = ["Algorithm2", "Phase", "Step", "Running", "STEP_SOURCES"]

#: What a time step was (`Step.source`): the agent acted on its own (``agent``), it asked and the
#: teacher answered (``demonstration``), the agent acted and the teacher's input corrected that
#: decision (``correction``), the teacher's own input under tg (``teacher``), the agent asked and
#: no answer came (``waiting``: nothing executed), or the non-interactive start (``initial``).
STEP_SOURCES = ("agent", "demonstration", "correction", "teacher", "waiting", "initial")

# the step's source when a demonstration of this source was made in it
_COUNTED_SOURCE = {"corrective": "correction", "teacher": "teacher", "requested": "demonstration",
                   "initial": "initial"}


class Phase(enum.Enum):
    """Where Algorithm 2 stands between two time steps."""

    INITIAL = "initial"
    """The non-interactive start: the teacher drives and every decision point is a demonstration."""
    DECIDING = "deciding"
    """actionComplete (line 6): the next state gets a decision (lines 7-9)."""
    WAITING = "waiting"
    """The agent asked (line 13) and no answer came (a_d = NULL): nothing runs until one does."""
    EXECUTING = "executing"
    """An action runs; if the agent chose it, s_c is its state and a key corrects it (line 21)."""


class Running(NamedTuple):
    """The action in progress."""

    action: int
    """The action executed."""
    source: str
    """Who chose it: ``"agent"``, ``"demonstration"``, ``"teacher"`` or ``"initial"``."""
    autonomous: bool
    """The agent chose it on its own (line 10): s_c is its state, a key corrects it (lines 21-26)."""


class Step(NamedTuple):
    """What one time step of Algorithm 2 decided (a named tuple: cheap to make at every step)."""

    action: int | None
    """The action to execute now; None while waiting (do not step the env)."""
    source: str
    """One of `STEP_SOURCES`."""
    decision: Decision | None
    """The decision made this step (lines 7-9), or None (an action still ran, or the initial phase)."""
    asked: bool
    """The agent requested a demonstration this step (line 13)."""
    counted_as: str | None
    """What the teacher's input became: a demonstration source (``initial``, ``requested``,
    ``corrective``, ``teacher``), ``ignored``, ``waiting``, or None without input."""
    key: int | None
    """The teacher's input used this step."""
    key_from: str | None
    """``"step"`` (given to `Algorithm2.step`), ``"teacher"`` (an answer of ``ask`` or of
    `Algorithm2.after_action`), or None."""
    teacher_call: str | None
    """Which question the step posed the teacher: ``"ask"`` (a request, or the initial phase),
    ``"correct"`` (the agent's action ran: `Algorithm2.after_action` may correct it), or None."""

    @property
    def waiting(self) -> bool:
        """True when nothing is executed this step (the agent waits for an answer)."""
        return self.action is None


_AGENT = {a: Running(a, "agent", True) for a in range(16)}  # the agent's actions in progress, made once


class Algorithm2:
    """Algorithm 2 (Confident Execution + Corrective Demonstration) as a state machine over a learner.

    Args:
        learner: a `cba.CBALearner` (or any `cba.CBAMixin`): T, C and the thresholds.
        initial_demos: the non-interactive start: this many demonstrations of source ``"initial"``
            first (0 starts interactively).
        idle_action: the demonstration of the initial phase when the teacher gives nothing (a
            person who presses no key keeps driving forward).

    Retraining follows the learner's ``auto_retrain``: inline when due, or, with False, whenever
    the caller runs ``learner.retrain()`` (a worker thread in the app; `retrain_due` says when).
    """

    def __init__(self, learner, *, initial_demos=0, idle_action=0):
        from .learner import CBAMixin
        from .records import is_integer

        if not isinstance(learner, CBAMixin):
            raise TypeError(f"Algorithm2 needs a cba.CBALearner (or any cba.CBAMixin), got {type(learner).__name__}")
        if not (is_integer(initial_demos) and initial_demos >= 0):
            raise ValueError(f"Algorithm2 initial_demos must be an integer >= 0, got {initial_demos!r}")
        self.learner = learner
        self.initial_demos = int(initial_demos)
        # the initial phase's demonstration when the teacher gives none: checked where there is one
        self.idle_action = learner._check_action(idle_action) if self.initial_demos > 0 else idle_action
        self.running: Running | None = None
        """The action in progress (None at the start of an episode)."""
        self._waiting = False
        self._initial_finished = self.initial_demos == 0
        self._finished_at = 0
        self._phase_end = None  # demonstrations when the initial phase ended
        method = learner.method
        self._corrections = bool(method.corrections)
        self._hook = bool(method.corrections or method.teacher_initiated)  # whether a correction can follow

    # -- state -------------------------------------------------------------------------------

    @property
    def in_initial_phase(self) -> bool:
        """True while fewer than ``initial_demos`` demonstrations of source ``"initial"`` exist
        (re-checked when the learner's demonstrations were replaced by fewer, e.g. a ``restore``)."""
        n = len(self.learner._demos)
        if self._initial_finished and n >= self._finished_at:
            return False
        done = sum(1 for d in self.learner._demos if d.source == "initial") >= self.initial_demos
        self._initial_finished = done
        if done:
            self._finished_at = n
            if self._phase_end is None and self.initial_demos > 0:
                self._phase_end = n  # the model must be trained on all of the start once it ends
        return not done

    @property
    def phase(self) -> Phase:
        """Where the machine stands (what the next `step` does with ``action_complete=True``)."""
        if self.in_initial_phase:
            return Phase.INITIAL
        if self._waiting:
            return Phase.WAITING
        if self.running is not None:
            return Phase.EXECUTING
        return Phase.DECIDING

    @property
    def retrain_due(self) -> bool:
        """False during the initial phase (the teacher drives: no model is used); then the learner's
        `retrain_due`, and True while the model has not been trained on all of the initial phase (so
        callers that retrain themselves, such as the app's worker thread, do it then too)."""
        learner = self.learner
        if self.in_initial_phase:
            return False
        if learner.retrain_due:
            return True
        return self._phase_end is not None and learner.trained_on < self._phase_end

    def reset(self):
        """A new episode: no action is in progress."""
        self.running = None
        self._waiting = False

    # -- one time step --------------------------------------------------------------------------

    def step(self, state, key=None, *, action_complete=True, ask=None, checked=False) -> Step:
        """One time step of Algorithm 2 for the new state ``state`` (line 5).

        Args:
            state: the learner's state vector s.
            key: the teacher's input this step (an action), or None.
            action_complete: whether the running action has completed (line 6).
            ask: ``ask() -> action | None``, the teacher's answer to a request (lines 13-14) and to
                the initial phase's question; None: no answer.
            checked: ``state`` is already a finite float vector of the learner's length.

        Returns:
            the `Step`: execute ``step.action`` (unless waiting), then, if ``step.teacher_call ==
            "correct"``, pass the teacher's verdict to `after_action`.
        """
        learner = self.learner
        if not checked:
            s = learner._check_state(state)
            if learner.options.n_features is None:
                learner._options = learner.options.replace(n_features=s.size)
        else:
            s = state
        if key is not None:
            key = learner._check_action(key)  # a bad key changes nothing: checked before the step begins
        hook = self._hook
        key_from = None if key is None else "step"
        given, given_from = key, key_from  # what the teacher gave this step (a replay gives it again)
        running = self.running

        if not action_complete and running is not None:
            # line 6 is false: the action still runs; no decision. A key: lines 21-26 (cd/cba), a
            # teacher label (tg), or ignored.
            source, counted = running.source, None
            if key is not None:
                # during the initial phase nothing retrains (no model is used): one retrain at its end
                demo = learner.teacher_input(s, key, retrain=not self.in_initial_phase)
                counted = "ignored" if demo is None else demo.source
                if demo is not None:
                    source = _COUNTED_SOURCE[demo.source]
            return Step(running.action, source, None, False, counted, key, key_from,
                        "correct" if running.autonomous and hook else None)

        if self.in_initial_phase:  # re-checked: a restore may have replaced the demonstrations by fewer
            # the non-interactive start (section 6.1): the teacher's action (or the idle action)
            # is both the demonstration and what runs
            if key is None and ask is not None:
                key = ask()
                key_from = None if key is None else "teacher"
            execute = self.idle_action if key is None else learner._check_action(key)
            learner.demonstrate(s, execute, source="initial", retrain=False)  # no model is needed yet
            self.running = Running(execute, "initial", False)
            if learner.options.auto_retrain and self.retrain_due:
                learner.retrain()  # the start ends with a model of all of it
            return Step(execute, "initial", None, False, "initial", key, key_from, "ask")

        corrected, counted = False, None
        if key is not None and self._corrections and running is not None and running.autonomous \
                and learner.last_decision is not None and learner.last_decision.autonomous:
            # lines 21-26 for the action that just ran: the key labels its state s_c. Its retrain
            # waits until after this step's decision (each decision uses the model in force when
            # its time step began, which is what a replay rebuilds).
            counted = learner.correct(key, retrain=False).source
            key, corrected = None, True
        decision = learner._decide_checked(s)  # lines 7-9
        if corrected and learner.options.auto_retrain and learner.retrain_due:
            learner.retrain()  # lines 25-26 of that correction

        if decision.autonomous:
            # lines 10-11: execute a_p; s_c <- s (the learner keeps it)
            self._waiting = False
            self.running = _AGENT.get(decision.action) or Running(decision.action, "agent", True)
            execute, source = decision.action, "correction" if corrected else "agent"
            teacher_call = "correct" if hook else None
            if key is not None:
                # a key while the agent acts on its own and nothing ran yet to correct: under
                # cd/cba it corrects this decision's s_c (a_p still runs); under tg it labels s
                # and the teacher's action runs; ce_s/ce_m ignore it
                demo = learner.teacher_input(s, key)
                counted = "ignored" if demo is None else demo.source
                if demo is not None:
                    source = _COUNTED_SOURCE[demo.source]
                    if demo.source == "teacher":
                        execute = int(key)
                        self.running = Running(execute, "teacher", False)
            return Step(execute, source, decision, False, counted, given, given_from, teacher_call)

        # lines 12-14: request a demonstration; the answer is the key, or ask(). A key used up as a
        # correction this step was the teacher's input for it: the request waits for the next step
        # (so each step holds one input, and a recording of it replays)
        if key is None and ask is not None and not corrected:
            key = ask()
            key_from = None if key is None else "teacher"
            if key is not None:
                try:
                    key = learner._check_action(key)
                except ValueError as e:  # no answer: the machine waits, and the next step decides again
                    self._waiting, self.running = True, None
                    raise ValueError(f"the teacher's answer: {e}") from None
        if key is None:
            # a_d = NULL (line 15): wait; the next step decides again
            self._waiting = True
            self.running = None
            return Step(None, "waiting", decision, True, counted if corrected else "waiting", given, given_from,
                        "ask")
        # lines 16-19: T <- T u {(s, a_d)}, retrain, execute a_d
        learner.demonstrate(s, key, source="requested")
        self._waiting = False
        self.running = Running(int(key), "demonstration", False)
        return Step(int(key), "demonstration", decision, True, "requested", key, key_from, "ask")

    def withdraw(self):
        """Take the last demonstration out of T (the teacher pressed a wrong key) and return it, or
        None when T is empty. A model trained on it is replaced at once by the one trained on the
        rest (``learner.sync_model``), so no later decision uses a withdrawn label; a withdrawn
        initial demonstration reopens the non-interactive start. Call it while no retrain runs in
        another thread.

        Example:
            >>> from cba import CBALearner
            >>> loop = Algorithm2(CBALearner(retrain_every=1), initial_demos=0)
            >>> loop.learner.fit([[0.0], [1.0], [2.0]], [0, 1, 1]).trained_on
            3
            >>> loop.withdraw().state, loop.learner.trained_on, len(loop.learner.demonstrations)
            ((2.0,), 2, 2)
        """
        learner = self.learner
        if not learner._demos:
            return None
        demo = learner._demos.pop()
        n = len(learner._demos)
        if learner.trained_on > n:
            learner.sync_model(n)
        self._initial_finished = not self.in_initial_phase  # a withdrawn initial demonstration reopens the start
        return demo

    def relabel(self, count, action) -> tuple:
        """Give the last ``count`` demonstrations of T the label ``action`` (their states, sources and
        steps stay) and return them as they are now; a model trained on any of them is replaced at
        once by the one trained on the demonstrations before them, as `withdraw` does. Call it
        while no retrain runs in another thread.

        Example:
            >>> from cba import CBALearner
            >>> loop = Algorithm2(CBALearner(), initial_demos=5)
            >>> for s in ([0.0], [1.0], [2.0]):
            ...     _ = loop.step(s)                     # the idle action, 0
            >>> [d.action for d in loop.relabel(2, 1)], [d.action for d in loop.learner.demonstrations]
            ([1, 1], [0, 1, 1])
        """
        import dataclasses

        from .records import is_integer

        learner = self.learner
        n = len(learner._demos)
        if not (is_integer(count) and 0 <= count <= n):
            raise ValueError(f"relabel count must be an integer in [0, {n}] (the demonstrations), got {count!r}")
        a = learner._check_action(action)
        first = n - int(count)
        for i in range(first, n):
            learner._demos[i] = dataclasses.replace(learner._demos[i], action=a)
        if learner.trained_on > first:
            learner.sync_model(first)
        return tuple(learner._demos[first:])

    def after_action(self, step, state, answer) -> Step:
        """The teacher's verdict after the agent's action ran (``step.teacher_call == "correct"``).

        ``answer`` None accepts the action; an action goes through `CBALearner.teacher_input`:
        a correction of s_c under cd/cba (lines 21-26), a teacher label of ``state`` under tg.

        Returns:
            ``step`` with the answer as its key and what it became.
        """
        if answer is None:
            return step
        demo = self.learner.teacher_input(state, answer)
        counted = "ignored" if demo is None else demo.source
        source = step.source if demo is None else _COUNTED_SOURCE[demo.source]
        return Step(step.action, source, step.decision, step.asked, counted, int(answer), "teacher",
                    step.teacher_call)

