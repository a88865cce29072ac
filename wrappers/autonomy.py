"""`ConfidenceBasedAutonomy`: Algorithm 2 of the paper for any discrete-action Gymnasium task.

The wrapper is a `gymnasium.Wrapper` and a `cba.CBAMixin` at once: the learner's whole API
(`decide`, `demonstrate`, `correct`, `teacher_input`, `act`, `fit`, `retrain`, `sync_model`,
`demonstrations`, `autonomy`, `to_dict`, `save`, `restore`) is on the wrapper itself, and every
`step` is one time step of Algorithm 2: the agent acts when it is confident and the state is
familiar, and otherwise asks its teacher.

Inside:

- `ConfidenceBasedAutonomy`: the wrapper (with an optional JSON Lines recording, see
  `wrappers.recording`);
- `STEP_SOURCES`: the values of ``info["cba"]["source"]``;
- `observation_flattener`: the function that turns an observation into the learner's flat vector.

Example:
    >>> import gymnasium as gym
    >>> from wrappers.teachers import ScriptedTeacher, cartpole_expert
    >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), seed=0)
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step()
    >>> info["cba"]["source"], info["cba"]["asked"]     # nothing learned yet: it asks
    ('demonstration', True)
"""

from __future__ import annotations

import copy
import math
import numbers
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.spaces.utils import flatdim, flatten

from cba import CBAMixin
from cba.records import MAX_ABS_STATE
from wrappers.recording import RecordingWriter, check_writable

__all__ = ["ConfidenceBasedAutonomy", "STEP_SOURCES", "observation_flattener"]

#: What happened in a step, as ``info["cba"]["source"]``: the agent acted on its own (``agent``),
#: it asked and the teacher answered (``demonstration``), the agent acted and the teacher's input
#: corrected that decision (``correction``), the teacher's own input under the teacher-guided
#: method (``teacher``), the agent asked and no answer came (``waiting``: the env was not
#: stepped), or the non-interactive start (``initial``).
STEP_SOURCES = ("agent", "demonstration", "correction", "teacher", "waiting", "initial")

_COUNTED_SOURCE = {"corrective": "correction", "teacher": "teacher", "requested": "demonstration",
                   "initial": "initial"}
_SCALARS = (bool, int, float, str, np.bool_, np.integer, np.floating)


def observation_flattener(space, *, owner="ConfidenceBasedAutonomy"):
    """The function ``obs -> 1-D float array`` the learner sees, for a supported observation space.

    ``Box`` (any shape) is flattened, ``Discrete`` becomes one-hot, ``Tuple``/``Dict`` of those are
    flattened with `gymnasium.spaces.utils.flatten`.

    Raises:
        TypeError: any other space (or a Tuple/Dict holding one); the message names ``owner``.

    Example:
        >>> from gymnasium import spaces
        >>> observation_flattener(spaces.Discrete(3))(1).tolist()
        [0.0, 1.0, 0.0]
    """
    _check_observation_space(space, space, owner)
    if isinstance(space, spaces.Box):
        return lambda obs: np.asarray(obs, dtype=np.float64).reshape(-1)
    if isinstance(space, spaces.Discrete):
        n, start = int(space.n), int(space.start)

        def one_hot(obs):
            v = np.zeros(n)
            i = int(obs) - start
            if not 0 <= i < n:
                raise ValueError(f"{owner}: observation {obs!r} is not in {space}")
            v[i] = 1.0
            return v

        return one_hot
    return lambda obs: np.asarray(flatten(space, obs), dtype=np.float64).reshape(-1)


def _check_observation_space(space, top, owner):
    if isinstance(space, (spaces.Box, spaces.Discrete)):
        return
    if isinstance(space, spaces.Tuple):
        for sub in space.spaces:
            _check_observation_space(sub, top, owner)
        return
    if isinstance(space, spaces.Dict):
        for sub in space.spaces.values():
            _check_observation_space(sub, top, owner)
        return
    where = "" if space is top else f" (inside {top})"
    raise TypeError(f"{owner} requires a Box, Discrete, or Tuple/Dict of those as observation space, "
                    f"got {space}{where}")


class ConfidenceBasedAutonomy(gym.Wrapper, gym.utils.RecordConstructorArgs, CBAMixin):
    """Confidence-Based Autonomy around a discrete-action env: each `step` is one time step of Algorithm 2.

    **What ``step(action=None)`` does.** ``action`` is the teacher's own input for this step (a key
    pressed, an action of the wrapped env) or None (no input):

    1. If the env's last step reported ``info["action_complete"] == False`` (an env whose actions
       take several steps, such as a lane change; envs without the key are always complete), no
       decision is made: the running action is passed to the env again, and a given ``action`` (or
       the answer of ``teacher.correct`` when the running action is the agent's) goes through
       `teacher_input`: a correction of that autonomous decision's state when the method takes
       corrections (``cd``, ``cba``), a teacher-initiated demonstration under ``tg``, else ignored.
    2. During the initial phase (fewer than ``initial_demos`` demonstrations of source
       ``"initial"`` so far) every step is a demonstration: ``action`` if given, else the
       ``teacher(obs, info)`` answer; an answer of None means ``idle_action`` (action 0 unless
       set: "forward" for a person who presses nothing), recorded as the demonstration.
    3. Otherwise, first: under ``cd``/``cba``, an ``action`` given right after a step in which the
       agent acted on its own is a **correction of that previous decision** (its state s_c): the
       teacher saw the agent's action run and says what it should have done. The key is then
       used up, and the agent decides for the current state as if no key had been given. Then
       the agent decides (`decide`):

       - it acts on its own and no ``action`` is given: the agent's action runs; afterwards the
         teacher object's optional ``correct(obs, action_taken, next_obs, info) -> action | None``
         is called and a non-None answer goes through `teacher_input` (a correction of this
         decision's state under ``cd``/``cba``, a teacher-initiated label of ``obs`` under
         ``tg``; methods that take neither never call it);
       - it acts on its own and ``action`` is given (and was not used up as a correction above,
         e.g. the previous step was the teacher's): `teacher_input`. Under ``cd``/``cba`` it
         corrects this decision's state (s_c) and the agent's action still runs (Algorithm 2
         executes a_p; a correction only labels s_c). Under ``tg`` it labels the current state and
         the teacher's action runs. Under ``ce_s``/``ce_m`` it is ignored (``counted_as ==
         "ignored"``) and the agent's action runs;
       - it asks and ``action`` is given: the requested demonstration; it runs;
       - it asks and no ``action`` is given: ``teacher(obs, info)`` is called (no teacher counts
         as the answer None). An action is the demonstration and runs. None means "no answer
         yet": the env is **not** stepped and ``step`` returns the same observation (a copy), reward 0,
         ``terminated = truncated = False`` and ``info["cba"]["source"] == "waiting"``; the next
         call decides again (the model may have been retrained meanwhile, e.g. in a thread).

    ``info["cba"]`` on every step: ``source`` (one of `STEP_SOURCES`), ``action`` (executed, None
    while waiting), ``confidence``, ``distance``, ``confidence_threshold``, ``distance_threshold``
    (None when no decision was made), ``asked`` (the agent requested a demonstration this step),
    (``confidence`` is also None before the first model: the Decision's NaN),
    ``counted_as`` (the demonstration source written: ``initial``, ``requested``, ``corrective``,
    ``teacher``; ``ignored`` for an input the method ignores; ``waiting``; None without input) and
    ``decision`` (the `cba.Decision`, or None).

    **Observations.** ``Box`` of any shape (flattened), ``Discrete`` (one-hot), ``Tuple``/``Dict`` of
    those (gymnasium's flatten). `step` and `reset` return the env's own observation; the learner
    sees the flat vector. NaN or inf in an observation is a ValueError.

    **Recording.** With ``record=path`` a JSON Lines recording (`wrappers.recording`) is written: the
    header at the first `reset` (``made_by``, ``seed`` of that reset, ``mode`` = the method,
    ``learner`` = the learner's configuration as JSON, ``env`` = ``{"id", "kwargs",
    "max_episode_steps"}`` of ``env.spec`` without ``render_mode``, ``initial_demos``,
    ``idle_action``, ``learner_state`` (`to_dict` output, only when the learner already had
    demonstrations, e.g. from `fit` or `restore`), then the ``record_header`` fields such as
    ``fps``), a ``reset`` record per
    reset and a flushed ``frame`` record per step with the keys of `wrappers.recording` plus
    ``source``, ``teacher_call`` (``"ask"``/``"correct"``: which teacher question the step posed,
    else null), ``key_from`` (``"step"``: the key was given to `step`; ``"teacher"``: the teacher
    object answered), ``reward``, ``terminated``, ``truncated``. ``model`` is written on the first
    frame and whenever the model in force changed (it is the model the frame's decision used);
    ``autonomy`` likewise. ``info`` holds the env info's scalar values. The file is closed by
    `close`. A frame whose step fails (bad teacher answer, env error, NaN in the new observation)
    is written before the error is raised when the env was stepped, so nothing is lost.
    Demonstrations given outside `step` after the first `reset` (calling `fit`, `demonstrate` or
    `correct` directly) are not recorded, so a replay cannot reproduce them; retrains and autonomy
    changes from outside are (through the ``model`` and ``autonomy`` records).

    Args:
        env: the env; its action space must be ``Discrete``.
        teacher: ``teacher(obs, info) -> action | None``, called when the agent asks and during
            the initial phase; may also have ``correct(obs, action_taken, next_obs, info)``.
            None: only the actions given to `step` teach.
        record: a path for a new recording (must not exist yet), or None.
        record_header: extra header fields (e.g. ``{"fps": 5}``, ``{"made_by": "my-script"}``).
        initial_demos: how many non-interactive demonstrations to take first (the paper's
            non-interactive start); 0 starts interactively.
        idle_action: the demonstration when the teacher answers None during the initial phase
            (default: the space's first action, 0).
        **learner_options: everything `cba.CBAMixin._cba_setup` takes: ``policy``, ``method``
            (``tg``, ``ce_s``, ``ce_m``, ``cd``, ``cba``), ``confidence``, ``distance_factor``,
            ``retrain_every``, ``auto_retrain``, ``autonomy``, ``holdout``, ``seed``, ...
            ``actions`` defaults to the action space's actions, ``n_features`` to the flat size.

    Raises:
        TypeError: a non-Discrete action space, an observation space that cannot be flattened,
            or a teacher that is not callable.
        ValueError: a bad learner option or ``initial_demos``.
        FileExistsError: ``record`` exists already (use `wrappers.replay.resume` to continue it).

    Example:
        The key rule, with the method ``cba`` and an agent that already acts on its own:

        >>> import gymnasium as gym
        >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), method="cba", autonomy=1.0)
        >>> _ = env.fit([[0, 0, -0.1, 0], [0, 0, 0.1, 0]], [0, 1])
        >>> obs, _ = env.reset(seed=0)
        >>> obs, r, term, trunc, info = env.step()       # no key: the agent acts
        >>> info["cba"]["source"], info["cba"]["asked"]
        ('agent', False)
        >>> obs, r, term, trunc, info = env.step(1)      # a key after it acted: corrects that decision
        >>> info["cba"]["source"], info["cba"]["counted_as"], env.demonstrations[-1].source
        ('correction', 'corrective', 'corrective')
        >>> env.demonstrations[-1].step == env.timestep - 1  # labels the previous decision's state
        True
    """

    def __init__(self, env, teacher=None, *, record=None, record_header=None, initial_demos=0, idle_action=None,
                 **learner_options):
        space = env.action_space
        if not isinstance(space, spaces.Discrete):
            raise TypeError(f"ConfidenceBasedAutonomy requires a Discrete action space, got {space}")
        flat = observation_flattener(env.observation_space)
        if teacher is not None and not callable(teacher):
            raise TypeError(f"ConfidenceBasedAutonomy teacher must be callable as teacher(obs, info) or None, "
                            f"got {type(teacher).__name__}")
        if isinstance(initial_demos, bool) or not isinstance(initial_demos, numbers.Integral) or initial_demos < 0:
            raise ValueError(f"initial_demos must be an integer >= 0, got {initial_demos!r}")
        if record_header is not None and not isinstance(record_header, dict):
            raise TypeError(f"record_header must be a dict, got {type(record_header).__name__}")
        if record is not None:
            path = Path(record)
            if path.exists() and path.stat().st_size > 0:
                raise FileExistsError(f"{path} already exists; choose another path or resume it "
                                      f"(wrappers.replay.resume)")
            check_writable(path)  # a read-only folder or a full disk is found now, not at the first frame
        # env.spec.make() rebuilds the wrapper (check_env does): with the same teacher and options,
        # but never writing to the same recording
        gym.utils.RecordConstructorArgs.__init__(self, _disable_deepcopy=True, teacher=teacher, record=None,
                                                 record_header=record_header, initial_demos=initial_demos,
                                                 idle_action=idle_action, **learner_options)
        gym.Wrapper.__init__(self, env)
        self._actions = range(int(space.start), int(space.start) + int(space.n))
        if idle_action is None:
            idle_action = int(space.start)
        self.idle_action = self._valid_action(idle_action, "idle_action")
        options = dict(learner_options)
        options.setdefault("actions", list(self._actions))
        options.setdefault("n_features", flatdim(env.observation_space))
        self._cba_setup(**options)
        self.teacher = teacher
        self.initial_demos = int(initial_demos)
        self._flat = flat
        self._n_features = self._cba_config["n_features"]
        self._initial_finished = self.initial_demos == 0
        # recording
        self._record_path = None if record is None else Path(record)
        self._record_header = dict(record_header or {})
        self._writer = None
        self._frame = 0
        self._rec_model = None      # the model object last written (identity)
        self._rec_autonomy = None
        self._rec_force = True      # write model and autonomy on the next frame
        # per-episode state
        self._obs = None
        self._state = None
        self._info = {}
        self._running = None        # (action, source, autonomous) of an action still in progress
        self._action_complete = True
        self._broken = None
        self._ended = None          # "terminated"/"truncated" once the episode ended, until reset()

    # -- validation ---------------------------------------------------------------------------

    def _valid_action(self, action, who):
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, numbers.Integral) \
                or int(action) not in self._actions:
            raise ValueError(f"ConfidenceBasedAutonomy: {who} {action!r} is not an action of {self.env.action_space}")
        return int(action)

    def _flatten_checked(self, obs, where):
        try:
            s = self._flat(obs)
        except (TypeError, ValueError) as e:
            raise ValueError(f"ConfidenceBasedAutonomy: the observation from {where} does not fit "
                             f"{self.env.observation_space}: {e}") from None
        if s.size != self._n_features:
            raise ValueError(f"ConfidenceBasedAutonomy: the observation from {where} has {s.size} values, "
                             f"expected {self._n_features} for {self.env.observation_space}")
        m = MAX_ABS_STATE
        if not (all(-m <= v <= m for v in s.tolist()) if s.size <= 64 else bool((np.abs(s) <= m).all())):  # small: faster
            bad = [i for i, v in enumerate(s.tolist()) if not -m <= v <= m]
            what = "NaN or inf" if not np.isfinite(s).all() else f"values beyond +-{m:g}, which overflow distances"
            raise ValueError(f"ConfidenceBasedAutonomy: the observation from {where} contains {what} "
                             f"(flat positions {bad}): {s.tolist()}")
        return s

    # -- the initial phase ----------------------------------------------------------------------

    @property
    def in_initial_phase(self) -> bool:
        """True while fewer than ``initial_demos`` demonstrations of source ``"initial"`` exist."""
        if self._initial_finished:
            return False
        done = sum(1 for d in self._demos if d.source == "initial") >= self.initial_demos
        self._initial_finished = done
        return not done

    @property
    def retrain_due(self) -> bool:
        """`cba.CBAMixin.retrain_due`, and also True once the initial phase is over while the model
        has not been trained on all of it (so ``auto_retrain=False`` callers retrain then too)."""
        if super().retrain_due:
            return True
        return (self.initial_demos > 0 and not self.in_initial_phase
                and self.trained_on < self.demonstration_counts()["initial"])

    def restore(self, data, *, where=None):
        """`cba.CBAMixin.restore`, then re-check whether the initial phase is over."""
        super().restore(data, where=where)
        self._initial_finished = self.initial_demos == 0
        return self

    # -- gymnasium API --------------------------------------------------------------------------

    def reset(self, *, seed=None, options=None):
        """Reset the env, clear the per-episode state and write a ``reset`` record (and, the first
        time, the recording's header with this ``seed``)."""
        obs, info = self.env.reset(seed=seed, options=options)
        s = self._flatten_checked(obs, "reset()")
        self._obs, self._state, self._info = obs, s, info
        self._running = None
        self._action_complete = True
        self._broken = None
        self._ended = None
        if self._record_path is not None and self._writer is None:
            self._writer = RecordingWriter(self._record_path, self._header(seed))
        if self._writer is not None:
            self._writer.write({"type": "reset", "seed": seed, "options": options, "state": s.tolist()})
        return obs, info

    def step(self, action=None):
        """One time step of Algorithm 2; see the class docstring for who acts and what ``action`` means.

        Returns:
            ``(obs, reward, terminated, truncated, info)`` of the env, with ``info["cba"]``.

        Raises:
            ValueError: ``action`` or the teacher's answer is not an action of the space, or the
                new observation contains NaN/inf (the frame is recorded first).
            gymnasium.error.ResetNeeded: before the first `reset`, and after a step that returned
                ``terminated`` or ``truncated`` until the next `reset`.
            OSError: the recording could not be written (the env stepped; the frame is lost and the
                recording holds every frame before it).
        """
        if self._state is None:
            raise ResetNeeded("ConfidenceBasedAutonomy: call reset() before step()")
        if self._ended is not None:
            raise ResetNeeded(f"ConfidenceBasedAutonomy: the episode is over (the last step returned "
                              f"{self._ended}=True); call reset() before step()")
        if self._broken is not None:
            raise ValueError(self._broken)
        if action is not None:
            action = self._valid_action(action, "step() action")
        s, obs, last_info = self._state, self._obs, self._info
        recording = self._writer is not None
        model_before = self._model if recording else None
        decision = None
        asked = False
        key, key_from = action, (None if action is None else "step")
        counted = None
        teacher_call = None
        autonomous = False
        method = self.method
        hook_ok = method.corrections or method.teacher_initiated

        if not self._action_complete and self._running is not None:
            # 1. an action still in progress: no decision, pass it again
            running = self._running
            execute, source, autonomous = running
            teacher_call = "correct" if autonomous and hook_ok else None
            if action is not None:
                demo = self.teacher_input(s, action)
                counted = "ignored" if demo is None else demo.source
                if demo is not None:
                    source = _COUNTED_SOURCE[demo.source]
        elif self.in_initial_phase:
            # 2. the non-interactive start
            teacher_call = "ask"
            if action is None:
                action = self._ask(obs, last_info)
                if action is not None:
                    key, key_from = action, "teacher"
            execute = self.idle_action if action is None else action
            self.demonstrate(s, execute, source="initial")
            counted = source = "initial"
            running = (execute, "initial", False)
            if self._cba_config["auto_retrain"] and self.retrain_due:
                self.retrain()  # the non-interactive start ends with a model of all of it
        else:
            # 3. Algorithm 2
            corrected = False
            if (action is not None and method.corrections and self._running is not None and self._running[2]
                    and self.last_decision is not None and self.last_decision.autonomous):
                # the key came while the previous, autonomous action ran: it corrects that decision's s_c.
                # A retrain it makes due waits until after this step's decision, so that the model of
                # every decision is the one recorded at the start of its frame (replays rebuild it).
                auto = self._cba_config["auto_retrain"]
                self._cba_config["auto_retrain"] = False
                try:
                    counted = self.correct(action).source
                finally:
                    self._cba_config["auto_retrain"] = auto
                action, corrected = None, True
            decision = self._decide_checked(s)  # s was checked when the env returned it
            if corrected and self._cba_config["auto_retrain"] and self.retrain_due:
                self.retrain()
            if decision.autonomous:
                autonomous = True
                teacher_call = "correct" if hook_ok else None
                execute, source = decision.action, "correction" if corrected else "agent"
                running = (execute, "agent", True)
                if action is not None:
                    demo = self.teacher_input(s, action)
                    counted = "ignored" if demo is None else demo.source
                    if demo is not None:
                        source = _COUNTED_SOURCE[demo.source]
                        if demo.source == "teacher":
                            execute, autonomous = action, False
                            running = (execute, "teacher", False)
            else:
                asked = True
                teacher_call = "ask"
                if action is None:
                    action = self._ask(obs, last_info)
                    if action is not None:
                        key, key_from = action, "teacher"
                if action is None:
                    return self._wait(s, obs, last_info, decision, model_before, key, key_from,
                                      counted if corrected else "waiting")
                self.demonstrate(s, action, source="requested")
                execute, source, counted = action, "demonstration", "requested"
                running = (execute, "demonstration", False)

        try:
            obs2, reward, terminated, truncated, info2 = self.env.step(execute)
        except Exception as e:
            self._write_frame(s, decision, key, key_from, counted, execute, source, teacher_call, model_before,
                              {"error": f"{type(e).__name__}: {e}"}, None, None, None)
            raise
        ended = "terminated" if terminated else ("truncated" if truncated else None)
        if key is None and autonomous and hook_ok and self.teacher is not None:
            correct = getattr(self.teacher, "correct", None)
            if correct is not None:
                try:
                    answer = correct(obs, execute, obs2, info2)
                    if answer is not None:
                        answer = self._valid_action(answer, "teacher.correct() returned")
                except BaseException:
                    # the env has stepped: record the frame as it happened (no correction), then raise
                    try:
                        self._write_frame(s, decision, None, None, counted, execute, source, teacher_call,
                                          model_before, info2, reward, terminated, truncated)
                    finally:
                        self._advance(obs2, info2, running, ended)
                    raise
                if answer is not None:
                    key, key_from = answer, "teacher"
                    demo = self.teacher_input(s, answer)
                    counted = "ignored" if demo is None else demo.source
                    if demo is not None:
                        source = _COUNTED_SOURCE[demo.source]
        if recording:
            try:
                self._write_frame(s, decision, key, key_from, counted, execute, source, teacher_call,
                                  model_before, info2, reward, terminated, truncated)
            except OSError:
                self._advance(obs2, info2, running, ended)
                raise
        self._advance(obs2, info2, running, ended)
        info = dict(info2)
        info["cba"] = self._cba_info(source, execute, decision, asked, counted)
        return obs2, reward, terminated, truncated, info

    def _advance(self, obs2, info2, running, ended=None):
        self._obs, self._info = obs2, info2
        self._action_complete = bool(info2.get("action_complete", True))
        self._running = running
        self._ended = ended
        try:
            self._state = self._flatten_checked(obs2, "step()")
        except ValueError as e:
            self._broken = f"{e}; reset() the env"
            raise

    def _ask(self, obs, info):
        if self.teacher is None:
            return None
        answer = self.teacher(obs, info)
        if answer is None:
            return None
        return self._valid_action(answer, "the teacher returned")

    def _wait(self, s, obs, info, decision, model_before, key=None, key_from=None, counted="waiting"):
        if self._writer is not None:
            self._write_frame(s, decision, key, key_from, counted, None, "waiting", "ask", model_before, info,
                              0.0, False, False)
        out = dict(info)
        out["cba"] = self._cba_info("waiting", None, decision, True, counted)
        return copy.deepcopy(obs), 0.0, False, False, out

    @staticmethod
    def _cba_info(source, action, d, asked, counted):
        if d is None:
            return {"source": source, "action": action, "confidence": None, "distance": None,
                    "confidence_threshold": None, "distance_threshold": None, "asked": asked,
                    "counted_as": counted, "decision": None}
        conf = None if math.isnan(d.confidence) else d.confidence  # NaN: no model yet
        return {"source": source, "action": action, "confidence": conf, "distance": d.distance,
                "confidence_threshold": d.confidence_threshold, "distance_threshold": d.distance_threshold,
                "asked": asked, "counted_as": counted, "decision": d}

    # -- recording ------------------------------------------------------------------------------

    def _header(self, seed):
        spec = self.env.spec
        env = {"id": None, "kwargs": {}, "max_episode_steps": None}
        if spec is not None:
            env = {"id": spec.id, "kwargs": {k: v for k, v in (spec.kwargs or {}).items() if k != "render_mode"},
                   "max_episode_steps": spec.max_episode_steps}
        header = {"made_by": "wrappers.ConfidenceBasedAutonomy"}
        header.update(self._record_header)
        state = self.to_dict()
        header.update(seed=seed, mode=self.method.name, learner=state["config"], env=env,
                      initial_demos=self.initial_demos, idle_action=self.idle_action)
        if state["demonstrations"]:  # a learner fitted or restored before the recording began
            header["learner_state"] = state
        header.setdefault("fps", self.method.default_fps)
        return header

    def _write_frame(self, s, decision, key, key_from, counted, action, source, teacher_call, model_before, info,
                     reward, terminated, truncated):
        if self._writer is None:
            return
        rec = {"type": "frame", "frame": self._frame, "state": s.tolist(),
               "decision": None if decision is None else decision.to_dict(),
               "key": key, "counted_as": counted, "action": action, "source": source,
               "teacher_call": teacher_call, "key_from": key_from,
               "reward": None if reward is None else float(reward),
               "terminated": None if terminated is None else bool(terminated),
               "truncated": None if truncated is None else bool(truncated),
               "info": {k: v for k, v in (info or {}).items() if k != "cba" and (v is None or isinstance(v, _SCALARS))}}
        # the model this frame's decision used: the one in force when the step began, unless a
        # retrain in another thread swapped it in between (then the decision's own model)
        model = model_before
        if decision is not None and (0 if model is None else model.trained_on) != decision.trained_on:
            model = self._model
        if self._rec_force or model is not self._rec_model:
            info_m = {"trained_on": 0, "components": None} if model is None else {
                "trained_on": model.trained_on,
                "components": None if model.components is None else {str(k): v for k, v in model.components.items()}}
            rec["model"] = info_m
            self._rec_model = model
        if self._rec_force or self._autonomy != self._rec_autonomy:
            rec["autonomy"] = self._autonomy
            self._rec_autonomy = self._autonomy
        self._rec_force = False
        self._frame += 1
        self._writer.write(rec)

    def record_event(self, kind, **fields):
        """Append an event record ``{"type": kind, "frame": <next frame>, **fields}`` to the recording
        (e.g. ``record_event("fps", fps=2.0)`` from an app); nothing happens when not recording.
        Replays skip events; they are there for the person reading the file."""
        if kind in ("header", "frame", "reset"):
            raise ValueError(f"record_event: {kind!r} is a record type of its own, not an event")
        if self._writer is not None:
            self._writer.write({"type": str(kind), "frame": self._frame, **fields})

    def _continue_recording(self, writer, frames_so_far):
        """Append to ``writer`` from frame number ``frames_so_far`` on (used by `wrappers.replay.resume`)."""
        self._writer = writer
        self._record_path = writer.path
        self._frame = int(frames_so_far)
        self._rec_force = True

    @property
    def last_obs(self):
        """The env's current observation (what the next `step` decides on), None before `reset`."""
        return self._obs

    @property
    def last_state(self):
        """The flat vector the learner sees for `last_obs` (a float array), None before `reset`."""
        return self._state

    @property
    def last_info(self) -> dict:
        """The info of the last `reset`/env step (without ``"cba"``)."""
        return self._info

    @property
    def record_header(self) -> dict:
        """The recording's header once written (or read back by a resume); before that, the
        ``record_header`` fields given."""
        if self._writer is not None:
            return dict(self._writer.header)
        return dict(self._record_header)

    @property
    def recording_path(self):
        """The recording's path, or None when nothing is recorded."""
        return self._record_path

    def close(self):
        """Close the recording (flushed and synced) and the env."""
        if self._writer is not None:
            self._writer.close()
        super().close()

    def __repr__(self):
        c = self._cba_config
        return (f"<ConfidenceBasedAutonomy{self.env} method={c['method']!r} policy={c['policy']!r} "
                f"demonstrations={len(self._demos)}>")
