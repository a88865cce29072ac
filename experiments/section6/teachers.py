"""Simulated teachers: the person of section 6, played by the scripted driver.

- `Judge`: the scripted driver's judgement of an agent's action, the *same* for every method:
  a collision course, an oscillation, or a lane choice the teacher would not make.
- One small class per demonstration-selection method decides, at each decision point, who acts
  and which demonstrations the learner receives:

  ========= ==================================================================================
  tg        `TeacherGuided`: the agent acts; when the teacher sees a mistake happen it takes
            over from the next decision for ``takeover_decisions`` decisions ("teacher").
  ce_s/ce_m `ConfidentExecutionTeacher`: answers every request with its action ("requested").
  cd        `CorrectiveTeacher`: corrects a mistaken autonomous action by labelling s_c
            ("corrective"); the mistaken action still runs.
  cba       `CBATeacher`: both of the above.
  dagger    `DAggerTeacher`: labels every visited state ("teacher"); its own action runs with
            probability beta, which `BetaSchedule` decays.
  hg-dagger `HGDAggerTeacher`: takes over *before* an unsafe action runs and drives until the
            agent's own action is safe and acceptable again ("teacher").
  ========= ==================================================================================

TG, CE_S, CE_M, CD and CBA run through `wrappers.ConfidenceBasedAutonomy`, the wrapper that
people use (and so through `cba.Algorithm2`): their teachers are `WrapperTeacher` objects, the
wrapper's teacher (``teacher(obs, info)`` answers a request, ``correct(...)`` judges the agent's
action after it ran), and the run shows them each decision point first (`WrapperTeacher.see`,
which returns TG's take-over key). DAgger and HG-DAgger are not CBA: their `BaselineTeacher`
decides in the run's own small loop, through a context (``ctx.learner``,
``ctx.demonstrate(state, action, source)``).

Example:
    >>> from experiments.section6.toy import ToyDriver
    >>> judge = Judge(ToyDriver(seed=0))
    >>> info = {"true_features": [2.0, 25.0, 1.0, 25.0], "lane": 2, "action_complete": True}
    >>> judge.assess(info, agent_action=0, teacher_action=1)   # driving into the car ahead
    'collision'
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wrappers.teachers import Driver, is_mistake

__all__ = [
    "Judge",
    "MISTAKES",
    "BetaSchedule",
    "SimulatedTeacher",
    "WrapperTeacher",
    "BaselineTeacher",
    "TeacherGuided",
    "ConfidentExecutionTeacher",
    "CorrectiveTeacher",
    "CBATeacher",
    "DAggerTeacher",
    "HGDAggerTeacher",
    "make_teacher",
]

FORWARD, LEFT, RIGHT = 0, 1, 2

#: The kinds of mistake the judge recognises (the paper's section 6.2.4 lists these three).
MISTAKES = ("collision", "oscillation", "lane")


class Judge:
    """The scripted teacher's judgement of the agent's actions, shared by every method.

    At a decision point the teacher knows its own action ``a_t`` for the true state. An agent
    action ``a`` is acceptable unless `wrappers.teachers.is_mistake` says otherwise (``a == a_t``,
    or ``a`` in ``driver.acceptable_actions(info)``: as good as its best choice within its
    tolerance, and safe). Otherwise it is a mistake of one of three kinds (section 6.2.4):

    - ``"collision"``: ``a`` is on a collision course (``driver.would_collide(info, a)``);
    - ``"oscillation"``: ``a`` reverses the agent's previous lane change within
      ``oscillation_window`` decisions;
    - ``"lane"``: any other lane choice the teacher would not make. With ``lane_patience`` k > 0
      the teacher also tolerates keeping the lane k decisions longer than it would, while that is
      safe (the highway's driver already has its own tolerance, so the default is 0).

    The counts of each kind are in `counts`.

    Args:
        driver: a `wrappers.teachers.Driver`.
        lane_patience: decisions of a late lane change the teacher tolerates on top.
        oscillation_window: decisions within which a reversed lane change is an oscillation.

    Example:
        >>> from experiments.section6.toy import ToyDriver
        >>> judge = Judge(ToyDriver(seed=0), lane_patience=1)
        >>> info = {"true_features": [2.0, 25.0, 25.0, 25.0], "lane": 2, "action_complete": True}
        >>> [judge.assess(info, 0, 1) for _ in range(3)]      # kept the lane: tolerated once
        [None, 'lane', 'lane']
        >>> judge.assess(info, 2, 0), judge.counts["lane"]
        ('lane', 3)
    """

    def __init__(self, driver, *, lane_patience=0, oscillation_window=5):
        if not callable(driver):
            raise TypeError(f"Judge requires a callable driver (obs, info) -> action, got {type(driver).__name__}")
        if not isinstance(driver, Driver):
            raise TypeError(f"Judge requires a wrappers.teachers.Driver (with acceptable_actions(info) and "
                            f"would_collide(info, action)), got {type(driver).__name__}")
        if isinstance(lane_patience, bool) or int(lane_patience) != lane_patience or lane_patience < 0:
            raise ValueError(f"Judge: lane_patience must be an integer >= 0, got {lane_patience!r}")
        self.driver = driver
        self.lane_patience = int(lane_patience)
        self.oscillation_window = int(oscillation_window)
        self.counts = {k: 0 for k in MISTAKES}
        self._late = 0
        self._decision = 0
        self._last_change = None  # (decision index, action) of the agent's last executed lane change

    def teacher_action(self, obs, info) -> int:
        """The teacher's action at this decision point (call once per decision: it counts them)."""
        self._decision += 1
        return int(self.driver(obs, info))

    def unsafe(self, info, action) -> bool:
        """Whether ``action`` puts the agent on a collision course (the driver's own prediction)."""
        return bool(self.driver.would_collide(info, int(action)))

    def acceptable(self, info, action, teacher_action) -> bool:
        """Whether the driver accepts ``action`` here: not `wrappers.teachers.is_mistake` (the
        judgement every scripted teacher uses; the teacher's own action always is accepted)."""
        return not is_mistake(self.driver, info, action, teacher_action)

    def assess(self, info, agent_action, teacher_action) -> str | None:
        """The kind of mistake ``agent_action`` is (one of `MISTAKES`), or None when it is acceptable."""
        a, t = int(agent_action), int(teacher_action)
        if self.acceptable(info, a, t):
            self._late = 0
            return None
        kind = None
        if self.unsafe(info, a):
            kind = "collision"
        elif a != FORWARD and self._last_change is not None and self._last_change[1] != a \
                and self._decision - self._last_change[0] <= self.oscillation_window:
            kind = "oscillation"
        elif a == FORWARD and self._late < self.lane_patience:
            self._late += 1
        else:
            kind = "lane"
        if a != FORWARD:
            self._late = 0
        if kind is not None:
            self.counts[kind] += 1
        return kind

    def executed(self, action):
        """Tell the judge which action ran at this decision (it remembers lane changes)."""
        if int(action) != FORWARD:
            self._last_change = (self._decision, int(action))


@dataclass(frozen=True)
class BetaSchedule:
    """DAgger's mixing: beta = ``decay`` ** round, the chance the teacher's action is executed.

    Example:
        >>> [BetaSchedule(0.5)(k) for k in range(4)]
        [1.0, 0.5, 0.25, 0.125]
    """

    decay: float = 0.5
    """Factor per round (a round is one evaluation interval of demonstrations)."""

    def __call__(self, round_index: int) -> float:
        return float(self.decay) ** int(round_index)


class SimulatedTeacher:
    """Base class: the person of section 6 at the decision points of a run.

    ``stop_rules`` names the stopping rules of the method: ``"quiet"`` (no new demonstration for
    ``quiet_decisions`` decisions) and/or ``"plateau"`` (evaluations stopped improving).
    """

    stop_rules: tuple = ("quiet",)

    def __init__(self, judge: Judge, config, rng: np.random.Generator):
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"{type(self).__name__} requires a numpy Generator, got {type(rng).__name__}")
        self.judge = judge
        self.config = config
        self.rng = rng


class WrapperTeacher(SimulatedTeacher):
    """A simulated teacher as the teacher of a `wrappers.ConfidenceBasedAutonomy` (TG, CE_S, CE_M,
    CD, CBA): the run shows it each decision point (`see`); the wrapper asks it (``__call__``) and,
    after the agent's own action ran, asks whether it was right (`correct`).

    It judges with what it saw at the decision point (the true state, through the judge), as a
    person watching the road would; it never sees the learner's confidence.
    """

    def __init__(self, judge, config, rng):
        super().__init__(judge, config, rng)
        self.teacher_action = None
        self._info = None
        self._judged = True

    def see(self, obs, info):
        """A decision point: the teacher works out its own action. Returns its input for this step
        (an action it gives on its own initiative, or None)."""
        self.teacher_action = self.judge.teacher_action(obs, info)
        self._info = info
        self._judged = False
        return None

    def __call__(self, obs, info):
        """The agent asks (or the non-interactive start): the teacher's action for the true state."""
        return self.teacher_action

    def correct(self, obs, action_taken, next_obs, info):
        """After the agent's own action ran: a correction (an action), or None. Judged once per decision."""
        if self._judged:
            return None
        self._judged = True
        return self.verdict(action_taken)

    def verdict(self, action_taken):
        """What the teacher does about the agent's action at this decision point (None: nothing)."""
        return None


class TeacherGuided(WrapperTeacher):
    """TG: the teacher sees no confidence and cannot correct; it takes over after it sees a mistake:
    from the next decision on it gives its own action as the key for ``takeover_decisions`` decisions."""

    stop_rules = ("quiet", "plateau")

    def __init__(self, judge, config, rng):
        super().__init__(judge, config, rng)
        self.left = 0
        self.takeovers = 0

    def see(self, obs, info):
        super().see(obs, info)
        if self.left > 0:
            self.left -= 1
            self._judged = True  # its own action runs: nothing to judge
            return self.teacher_action
        return None

    def verdict(self, action_taken):
        if self.judge.assess(self._info, action_taken, self.teacher_action) is not None:
            self.left = self.config.takeover_decisions  # from the next decision: the mistake has happened
            self.takeovers += 1
        return None


class ConfidentExecutionTeacher(WrapperTeacher):
    """CE_S / CE_M: the agent asks when unsure; the teacher answers with its action for the true state."""


class CorrectiveTeacher(WrapperTeacher):
    """CD: the agent acts; a mistaken action runs, then the teacher labels s_c with its action."""

    def verdict(self, action_taken):
        if self.judge.assess(self._info, action_taken, self.teacher_action) is not None:
            return self.teacher_action
        return None


class CBATeacher(CorrectiveTeacher):
    """CBA: answers requests (CE_M) and corrects mistaken autonomous actions (CD)."""


class BaselineTeacher(SimulatedTeacher):
    """DAgger and HG-DAgger: each decides, in the run's own small loop, what runs and what is labelled."""

    def decide(self, ctx, obs, info, teacher_action) -> int:  # pragma: no cover - abstract
        """Return the action to execute at this decision point."""
        raise NotImplementedError


class DAggerTeacher(BaselineTeacher):
    """DAgger: the teacher labels every visited state; its own action runs with probability beta."""

    stop_rules = ("plateau",)

    def __init__(self, judge, config, rng):
        super().__init__(judge, config, rng)
        self.beta = BetaSchedule(config.dagger_beta_decay)

    def decide(self, ctx, obs, info, teacher_action):
        agent = ctx.learner.decide(obs).action
        rounds = (len(ctx.learner.demonstrations) - self.config.initial_demos) // self.config.eval_every
        ctx.demonstrate(obs, teacher_action, "teacher")
        return teacher_action if self.rng.random() < self.beta(rounds) else agent


class HGDAggerTeacher(BaselineTeacher):
    """HG-DAgger: the teacher takes over before an unsafe action runs; hands back once it agrees.

    ``takeover="collision"`` (the experiment's) takes over before an action on a collision course;
    ``takeover="mistake"`` before any mistake (`Judge.assess`), for tasks whose driver cannot tell
    collisions (`wrappers.teachers.PolicyDriver`). Either way it drives, labelling each state,
    until the agent's own action is acceptable and safe, for at most ``config.hg_max_takeover``
    decisions.
    """

    TAKEOVERS = ("collision", "mistake")
    """What makes the teacher take over."""

    def __init__(self, judge, config, rng, *, takeover="collision"):
        super().__init__(judge, config, rng)
        if takeover not in self.TAKEOVERS:
            raise ValueError(f"HGDAggerTeacher: takeover must be one of {self.TAKEOVERS}, got {takeover!r}")
        self.takeover = takeover
        self.in_control = 0
        self.takeovers = 0

    def decide(self, ctx, obs, info, teacher_action):
        agent = ctx.learner.decide(obs).action
        if self.in_control:
            if (self.judge.acceptable(info, agent, teacher_action) and not self.judge.unsafe(info, agent)) \
                    or self.in_control >= self.config.hg_max_takeover:
                self.in_control = 0
                return agent
            self.in_control += 1
        elif self._takes_over(info, agent, teacher_action):
            self.in_control = 1
            self.takeovers += 1
        else:
            return agent
        ctx.demonstrate(obs, teacher_action, "teacher")
        return teacher_action

    def _takes_over(self, info, agent, teacher_action) -> bool:
        if self.takeover == "mistake":
            return self.judge.assess(info, agent, teacher_action) is not None
        if not self.judge.acceptable(info, agent, teacher_action) and self.judge.unsafe(info, agent):
            self.judge.counts["collision"] += 1
            return True
        return False


_TEACHERS = {
    "tg": TeacherGuided,
    "ce_s": ConfidentExecutionTeacher,
    "ce_m": ConfidentExecutionTeacher,
    "cd": CorrectiveTeacher,
    "cba": CBATeacher,
    "dagger": DAggerTeacher,
    "hg-dagger": HGDAggerTeacher,
}


def make_teacher(method, judge, config, rng) -> SimulatedTeacher:
    """The simulated teacher of ``method`` (one of ``METHOD_NAMES``).

    Example:
        >>> from experiments.section6.protocol import ExperimentConfig
        >>> from experiments.section6.toy import ToyDriver
        >>> t = make_teacher("cba", Judge(ToyDriver(seed=0)), ExperimentConfig(), np.random.default_rng(0))
        >>> type(t).__name__, t.stop_rules
        ('CBATeacher', ('quiet',))
    """
    try:
        cls = _TEACHERS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; expected one of {tuple(_TEACHERS)}") from None
    return cls(judge, config, rng)
