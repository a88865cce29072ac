"""`ConfidenceBasedAutonomy`: Algorithm 2 of the paper for any discrete-action Gymnasium task.

The wrapper is a `gymnasium.Wrapper` that holds a `cba.CBALearner` (``env.learner``: ``act``,
``fit``, ``demonstrations``, ``autonomy``, ``save``, ...) and drives `cba.Algorithm2`, the one
implementation of the algorithm's time step: every `step` is one time step of Algorithm 2, in
which the agent acts when it is confident and the state is familiar, and otherwise asks its teacher.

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
import inspect
import json
import math
import numbers
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.spaces.utils import flatdim, flatten

from cba import Algorithm2, CBALearner, CBAMixin
from cba.algorithm2 import STEP_SOURCES, Phase
from cba.records import MAX_ABS_STATE
from cba.saved import policy_to_json
from wrappers.recording import RECORD_TYPES, RecordingWriter, check_writable, jsonable

__all__ = ["ConfidenceBasedAutonomy", "ObservationRefused", "STEP_SOURCES", "discrete_columns",
           "observation_flattener", "RESERVED_HEADER_FIELDS"]

_SCALARS = (bool, int, float, str, np.bool_, np.integer, np.floating)


class ObservationRefused(ValueError):
    """The env's new observation cannot be a state (NaN, inf, out of range, wrong size): the step
    happened and was recorded, and the episode can only be `reset`. ``result`` is what `step`
    would have returned, ``(obs, reward, terminated, truncated, info)`` with ``info["cba"]``.
    """

    def __init__(self, message, result):
        super().__init__(message)
        self.result = result


def _check_learner(learner, options, actions, n_features):
    if not isinstance(learner, CBAMixin):
        raise TypeError(f"ConfidenceBasedAutonomy learner must be a cba.CBALearner, got {type(learner).__name__}")
    if options:
        raise ValueError(f"ConfidenceBasedAutonomy: give a learner or learner options, not both "
                         f"(got learner= and {', '.join(sorted(options))})")
    known = learner.options.actions
    if known is not None and not set(known) <= set(actions):
        raise ValueError(f"ConfidenceBasedAutonomy: the learner's actions {list(known)} are not all actions of the "
                         f"env ({actions})")
    if known is not None and set(actions) - set(known):  # the teacher's answers would be refused mid-session
        raise ValueError(f"ConfidenceBasedAutonomy: the env's actions {sorted(set(actions) - set(known))} are not "
                         f"among the learner's actions {list(known)}; give the learner actions={actions}")
    taught = sorted({d.action for d in learner.demonstrations} - set(actions))
    if taught:
        raise ValueError(f"ConfidenceBasedAutonomy: the learner was taught actions {taught}, which are not actions of "
                         f"the env ({actions})")
    n = learner.options.n_features
    if n is not None and n != n_features:
        raise ValueError(f"ConfidenceBasedAutonomy: the learner takes states of length {n}, the env's flat "
                         f"observation has {n_features}")


#: Header fields the wrapper or the recording writer writes, which ``record_header`` may not set.
RESERVED_HEADER_FIELDS = ("type", "schema", "created", "versions", "seed", "mode", "learner", "env",
                          "initial_demos", "idle_action", "learner_state")


def _check_record_header(header) -> None:
    if not isinstance(header, dict):
        raise TypeError(f"record_header must be a dict, got {type(header).__name__}")
    for k, v in header.items():
        if not isinstance(k, str):
            raise TypeError(f"record_header keys must be strings, got {k!r}")
        if k in RESERVED_HEADER_FIELDS:
            raise ValueError(f"record_header[{k!r}]: the wrapper writes this field itself (reserved: "
                             f"{', '.join(RESERVED_HEADER_FIELDS)})")
        try:
            json.dumps(jsonable(v))
        except (TypeError, ValueError) as e:
            raise TypeError(f"record_header[{k!r}] must be a JSON value (numbers, strings, lists, dicts): "
                            f"{e}") from None


def _check_teacher(teacher):
    """A teacher is None or callable as ``teacher(obs, info)``; a policy ``obs -> action`` is a
    common slip, with its own hint."""
    if teacher is None:
        return
    if not callable(teacher):
        raise TypeError(f"ConfidenceBasedAutonomy teacher must be callable as teacher(obs, info) or None, "
                        f"got {type(teacher).__name__}")
    try:
        signature = inspect.signature(teacher)
    except (TypeError, ValueError):  # a builtin without one: taken as it is
        return
    try:
        signature.bind(None, None)
    except TypeError:
        name = getattr(teacher, "__name__", type(teacher).__name__)
        raise TypeError(f"ConfidenceBasedAutonomy teacher must be callable as teacher(obs, info), but {name} takes "
                        f"{signature}; a policy obs -> action can be passed as wrappers.teachers.ScriptedTeacher"
                        f"({name})") from None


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
        def box(obs):
            a = np.asarray(obs)
            if a.dtype.kind not in "biuf":  # None, strings, complex numbers: not what the space holds
                raise ValueError(f"{owner}: observation {obs!r} is not an array of real numbers for {space}")
            return a.astype(np.float64).reshape(-1)

        return box
    if isinstance(space, spaces.Discrete):
        n, start = int(space.n), int(space.start)

        def one_hot(obs):
            v = np.zeros(n)
            if isinstance(obs, (bool, np.bool_)):  # True is not square 1
                raise ValueError(f"{owner}: observation {obs!r} is not in {space}")
            try:
                i = int(obs) - start
            except (TypeError, ValueError, OverflowError):  # None, "1", inf
                raise ValueError(f"{owner}: observation {obs!r} is not in {space}") from None
            if not 0 <= i < n or i + start != obs:  # 1.7 is not state 1
                raise ValueError(f"{owner}: observation {obs!r} is not in {space}")
            v[i] = 1.0
            return v

        return one_hot
    def flat(obs):
        _check_parts(space, obs, owner)
        return np.asarray(flatten(space, obs), dtype=np.float64).reshape(-1)

    return flat


def _check_parts(space, obs, owner):
    """A Tuple/Dict observation has the space's parts (gymnasium's flatten would zip them silently
    or fail with "zip() argument 2 is longer")."""
    if isinstance(space, spaces.Tuple):
        if not isinstance(obs, (tuple, list)) or len(obs) != len(space.spaces):
            n = len(obs) if isinstance(obs, (tuple, list)) else "no"
            raise ValueError(f"{owner}: observation {obs!r} does not fit {space}: it has {n} parts, the space "
                             f"{len(space.spaces)}")
        for sub, part in zip(space.spaces, obs):
            _check_parts(sub, part, owner)
    elif isinstance(space, spaces.Dict):
        if not isinstance(obs, dict) or set(obs) != set(space.spaces):
            keys = sorted(obs) if isinstance(obs, dict) else "none"
            raise ValueError(f"{owner}: observation {obs!r} does not fit {space}: its keys are {keys}, the space's "
                             f"{sorted(space.spaces)}")
        for key, sub in space.spaces.items():
            _check_parts(sub, obs[key], owner)


def discrete_columns(space) -> tuple[int, ...]:
    """The columns of the flat observation that come from ``Discrete`` spaces (their one-hot
    columns): all of a ``Discrete`` observation, those of the ``Discrete`` parts of a
    ``Tuple``/``Dict``, in `observation_flattener`'s order; empty for a ``Box``. The wrapper passes
    them to its learner as ``discrete_features``: a state of a cell (a combination of their values)
    that no demonstration has is unfamiliar (`cba.CBAOptions.familiar_cells`), and with
    ``policy="gmm"`` and some continuous columns they select the cell mixture.

    Example:
        >>> from gymnasium import spaces
        >>> discrete_columns(spaces.Tuple((spaces.Discrete(3), spaces.Box(0, 1, (2,)))))
        (0, 1, 2)
        >>> discrete_columns(spaces.Discrete(4)), discrete_columns(spaces.Box(0, 1, (4,)))
        ((0, 1, 2, 3), ())
    """
    if isinstance(space, spaces.Discrete):
        return tuple(range(flatdim(space)))
    if not isinstance(space, (spaces.Tuple, spaces.Dict)):
        return ()
    out, offset = [], 0

    def walk(s):
        nonlocal offset
        if isinstance(s, spaces.Tuple):
            for sub in s.spaces:
                walk(sub)
        elif isinstance(s, spaces.Dict):
            for sub in s.spaces.values():
                walk(sub)
        else:
            n = flatdim(s)
            if isinstance(s, spaces.Discrete):
                out.extend(range(offset, offset + n))
            offset += n

    walk(space)
    return tuple(out)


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


class ConfidenceBasedAutonomy(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Confidence-Based Autonomy around a discrete-action env: each `step` is one time step of Algorithm 2.

    The wrapper holds a `cba.CBALearner` as `learner` (the training set, the classifier, the
    thresholds: ``env.learner.act(obs)``, ``env.learner.demonstrations``, ``env.learner.fit``,
    ``env.learner.save``) and drives `cba.Algorithm2` (`loop`), the one implementation of the
    algorithm's time step, with the env's states, the teacher's input and the env's
    ``info["action_complete"]``.

    **What ``step(action=None)`` does.** ``action`` is the teacher's own input for this step (a key
    pressed, an action of the wrapped env) or None (no input). `cba.Algorithm2.step` says who acts:

    1. If the env's last step reported ``info["action_complete"] == False`` (an env whose actions
       take several steps, such as a lane change; envs without the key are always complete), no
       decision is made: the running action is passed to the env again, and a given ``action`` (or
       the answer of ``teacher.correct`` when the running action is the agent's) goes through
       ``learner.teacher_input``: a correction of that autonomous decision's state when the method
       takes corrections (``cd``, ``cba``), a teacher-initiated demonstration under ``tg``, else ignored.
    2. During the initial phase (fewer than ``initial_demos`` demonstrations of source
       ``"initial"`` so far) every step is a demonstration: ``action`` if given, else the
       ``teacher(obs, info)`` answer; an answer of None means ``idle_action`` (action 0 unless
       set: "forward" for a person who presses nothing), recorded as the demonstration. With
       `reaction_frames` n > 0, a given ``action`` other than the idle one first takes back
       (``withdraw`` records marked ``reaction``) up to n idle demonstrations made just before it
       without input, or with `reaction_relabel` gives them its label (a ``relabel`` record): a
       person's key comes a reaction time after what it answers, so the frames in between were
       labelled "idle" by the wait, not by the person.
    3. Otherwise, first: under ``cd``/``cba``, an ``action`` given right after a step in which the
       agent acted on its own is a **correction of that previous decision** (its state s_c): the
       teacher saw the agent's action run and says what it should have done. The key is then
       used up, and the agent decides for the current state as if no key had been given. Then
       the agent decides:

       - it acts on its own and no ``action`` is given: the agent's action runs; afterwards the
         teacher object's optional ``correct(obs, action_taken, next_obs, info) -> action | None``
         is called and a non-None answer goes through ``teacher_input`` (a correction of this
         decision's state under ``cd``/``cba``, a teacher-initiated label of ``obs`` under
         ``tg``; methods that take neither never call it);
       - it acts on its own and ``action`` is given (and was not used up as a correction above,
         e.g. the previous step was the teacher's): ``teacher_input``. Under ``cd``/``cba`` it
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
         When the step's ``action`` was used up as a correction, the teacher is not asked in the
         same step: the agent waits, and asks at the next one (one input per step, so that a
         recording holds every input and replays).

    ``info["cba"]`` on every step: ``source`` (one of `STEP_SOURCES`), ``action`` (executed, None
    while waiting), ``confidence``, ``distance``, ``confidence_threshold``, ``distance_threshold``
    (None when no decision was made), ``asked`` (the agent requested a demonstration this step),
    (``confidence`` is also None before the first model: the Decision's NaN),
    ``counted_as`` (the demonstration source written: ``initial``, ``requested``, ``corrective``,
    ``teacher``; ``ignored`` for an input the method ignores; ``waiting``; None without input) and
    ``decision`` (the `cba.Decision`, or None).

    **Observations.** ``Box`` of any shape (flattened), ``Discrete`` (one-hot), ``Tuple``/``Dict`` of
    those (gymnasium's flatten). `step` and `reset` return the env's own observation; the learner
    sees the flat vector (`last_state`). NaN, inf or values beyond +-1e30 in an observation are a
    ValueError.

    **Recording.** With ``record=path`` a JSON Lines recording (`wrappers.recording`) is written: the
    header at the first `reset` (``made_by``, ``seed`` of that reset, ``mode`` = the method,
    ``learner`` = the learner's configuration as JSON, ``env`` = ``{"id", "kwargs",
    "max_episode_steps"}`` of ``env.spec`` without ``render_mode``, ``initial_demos``,
    ``idle_action``, ``learner_state`` (``learner.to_dict()``, only when the learner already had
    demonstrations, e.g. from ``fit`` or ``restore``), then the ``record_header`` fields such as
    ``fps``), a ``reset`` record per
    reset and a flushed ``frame`` record per step with the keys of `wrappers.recording` plus
    ``source``, ``teacher_call`` (``"ask"``/``"correct"``: which teacher question the step posed,
    else null), ``key_from`` (``"step"``: the key was given to `step`; ``"teacher"``: the teacher
    object answered), ``reward``, ``terminated``, ``truncated``. ``model`` is written on the first
    frame and whenever the model in force changed (it is the model the frame's decision used);
    ``autonomy`` likewise. ``info`` holds the env info's scalar values. The file is closed by
    `close`. A frame whose step fails (bad teacher answer, a teacher whose ``correct`` raises, env
    error, NaN in the new observation) is written before the error is raised when the env was
    stepped, so nothing is lost.
    Demonstrations given to the learner directly after the first `reset` (calling
    ``learner.fit``, ``demonstrate`` or ``correct``) are not recorded, so a replay cannot
    reproduce them; retrains and autonomy changes from outside are (through the ``model`` and
    ``autonomy`` records).

    Args:
        env: the env; its action space must be ``Discrete``.
        teacher: ``teacher(obs, info) -> action | None``, called when the agent asks and during
            the initial phase; may also have ``correct(obs, action_taken, next_obs, info)``.
            None: only the actions given to `step` teach.
        learner: a `cba.CBALearner` to use (its ``actions`` must be the space's, its
            ``n_features`` the flat observation's or None); None: one is made from ``**learner_options``.
        record: a path for a new recording (must not exist yet), or None.
        record_header: extra header fields (e.g. ``{"fps": 5}``, ``{"made_by": "my-script"}``): string
            keys, JSON values, none of `RESERVED_HEADER_FIELDS` (the wrapper and the writer write
            those, and a replay relies on them).
        initial_demos: how many non-interactive demonstrations to take first (the paper's
            non-interactive start); 0 starts interactively.
        idle_action: the demonstration when the teacher answers None during the initial phase
            (default: the space's first action, 0).
        **learner_options: `cba.CBAOptions` for a new learner: ``policy``, ``method`` (``tg``,
            ``ce_s``, ``ce_m``, ``cd``, ``cba``), ``confidence``, ``distance_factor``,
            ``retrain_every``, ``auto_retrain``, ``autonomy``, ``holdout``, ``seed``, ...
            ``actions`` defaults to the action space's actions, ``n_features`` to the flat size.

    Raises:
        TypeError: a non-Discrete action space, an observation space that cannot be flattened,
            a teacher that is not callable, or a ``learner`` that is not a `cba.CBAMixin`.
        ValueError: a bad learner option, ``learner`` together with options, or ``initial_demos``.
        FileExistsError: ``record`` exists already (use `wrappers.replay.resume` to continue it).

    Example:
        The key rule, with the method ``cba`` and an agent that already acts on its own:

        >>> import gymnasium as gym
        >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), method="cba", autonomy=1.0)
        >>> _ = env.learner.fit([[0, 0, -0.1, 0], [0, 0, 0.1, 0]], [0, 1])
        >>> obs, _ = env.reset(seed=0)
        >>> obs, r, term, trunc, info = env.step()       # no key: the agent acts
        >>> info["cba"]["source"], info["cba"]["asked"]
        ('agent', False)
        >>> obs, r, term, trunc, info = env.step(1)      # a key after it acted: corrects that decision
        >>> info["cba"]["source"], info["cba"]["counted_as"], env.learner.demonstrations[-1].source
        ('correction', 'corrective', 'corrective')
        >>> env.learner.demonstrations[-1].step == env.learner.timestep - 1  # the previous decision's state
        True
    """

    def __init__(self, env, teacher=None, *, learner=None, record=None, record_header=None, initial_demos=0,
                 idle_action=None, **learner_options):
        if not isinstance(env, gym.Env):
            raise TypeError(f"ConfidenceBasedAutonomy wraps a gymnasium.Env (e.g. gym.make({env!r}) for an id), "
                            f"got {type(env).__name__}" if isinstance(env, str) else
                            f"ConfidenceBasedAutonomy wraps a gymnasium.Env, got {type(env).__name__}")
        space = env.action_space
        if not isinstance(space, spaces.Discrete):
            raise TypeError(f"ConfidenceBasedAutonomy requires a Discrete action space, got {space}")
        flat = observation_flattener(env.observation_space)
        _check_teacher(teacher)
        if isinstance(initial_demos, bool) or not isinstance(initial_demos, numbers.Integral) or initial_demos < 0:
            raise ValueError(f"initial_demos must be an integer >= 0, got {initial_demos!r}")
        if record_header is not None:
            _check_record_header(record_header)
        actions = list(range(int(space.start), int(space.start) + int(space.n)))
        n_features = flatdim(env.observation_space)
        if n_features == 0:
            raise ValueError(f"ConfidenceBasedAutonomy: the observation space {env.observation_space} holds no values "
                             f"to learn from")
        if learner is None:
            options = dict(learner_options)
            options.setdefault("actions", actions)
            options.setdefault("n_features", n_features)
            discrete = discrete_columns(env.observation_space)
            if "discrete_features" not in options and discrete:
                options["discrete_features"] = discrete
            learner = CBALearner(**options)
        else:
            _check_learner(learner, learner_options, actions, n_features)
        if record is not None:
            try:  # a recording's header names the policy: one a file cannot name is refused now, not at reset
                policy_to_json(learner.options.policy)
            except ValueError as e:
                raise ValueError(f"ConfidenceBasedAutonomy: cannot record this session: {e}") from None
            path = Path(record)
            if path.is_file() and path.stat().st_size > 0:  # a folder: check_writable says so
                raise FileExistsError(f"{path} already exists; choose another path or resume it "
                                      f"(wrappers.replay.resume)")
            check_writable(path)  # a read-only folder or a full disk is found now, not at the first frame
            outer = getattr(env.spec, "additional_wrappers", ()) if env.spec is not None else ()
            if outer:
                import warnings

                warnings.warn(f"ConfidenceBasedAutonomy: the recording names the env {env.spec.id!r} but not the "
                              f"wrappers around it ({', '.join(w.name for w in outer)}): a replay makes the bare env "
                              f"unless it is given make_env=", UserWarning, stacklevel=2)
        # env.spec.make() rebuilds the wrapper (check_env does): with the same teacher and options,
        # but never writing to the same recording
        gym.utils.RecordConstructorArgs.__init__(self, _disable_deepcopy=True, teacher=teacher, record=None,
                                                 record_header=record_header, initial_demos=initial_demos,
                                                 idle_action=idle_action, **learner_options)
        gym.Wrapper.__init__(self, env)
        self._actions = range(actions[0], actions[-1] + 1)
        if idle_action is None:
            idle_action = int(space.start)
        self.idle_action = self._valid_action(idle_action, "idle_action")
        self.learner = learner
        """The `cba.CBALearner`: T, the classifier and the thresholds."""
        if learner.options.n_features is None:
            learner._options = learner.options.replace(n_features=n_features)
        self.loop = Algorithm2(learner, initial_demos=int(initial_demos), idle_action=self.idle_action)
        """The `cba.Algorithm2` state machine each `step` drives."""
        self.teacher = teacher
        self.initial_demos = int(initial_demos)
        self._flat = flat
        self._n_features = n_features
        # recording
        self._record_path = None if record is None else Path(record)
        self._record_header = dict(record_header or {})
        self._writer = None
        self._frame = 0
        self._rec_model = None      # the model last written (identity of learner.model_info's source)
        self._rec_autonomy = None
        self._rec_force = True      # write model and autonomy on the next frame
        # per-episode state
        self._obs = None
        self._state = None
        self._info = {}
        self._action_complete = True
        self._broken = None
        self._error_step = None     # the Algorithm 2 step whose env.step raised (for a replay)
        self._ended = None          # "terminated"/"truncated" once the episode ended, until reset()
        self._reaction_frames = 0
        self._reaction_relabel = False
        self._idle_run = 0          # idle initial demonstrations without input since the last other one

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
        values = s.tolist()
        if not (all(map(math.isfinite, values)) and -m <= min(values) and max(values) <= m if s.size <= 64  # small
                else bool((np.abs(s) <= m).all())):
            bad = [i for i, v in enumerate(values) if not -m <= v <= m]
            what = "NaN or inf" if not np.isfinite(s).all() else f"values beyond +-{m:g}, which overflow distances"
            raise ValueError(f"ConfidenceBasedAutonomy: the observation from {where} contains {what} "
                             f"(flat positions {bad}): {s.tolist()}")
        return s

    # -- the algorithm's state ------------------------------------------------------------------

    @property
    def reaction_frames(self) -> int:
        """How many idle initial demonstrations without input a key other than the idle action takes
        back (step 2 of the class docstring): a person's reaction time in frames (the terminal app
        can set it from its frame rate); 0, the default, takes none back (a scripted teacher answers
        at once). Not recorded: the ``withdraw`` records are, and a replay applies them.

        Example:
            >>> import gymnasium as gym
            >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), initial_demos=5)
            >>> env.reaction_frames = 2
            >>> _ = env.reset(seed=0)
            >>> for key in (None, None, None, 1):
            ...     _ = env.step(key)
            >>> [d.action for d in env.learner.demonstrations]     # the two idle frames before the key went
            [0, 1]
        """
        return self._reaction_frames

    @reaction_frames.setter
    def reaction_frames(self, value):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
            raise ValueError(f"reaction_frames must be an integer >= 0, got {value!r}")
        self._reaction_frames = int(value)

    @property
    def reaction_relabel(self) -> bool:
        """False (the default): `reaction_frames` takes the idle demonstrations back. True: it gives
        them the key's label instead (a ``relabel`` record), as if the person had pressed it there.

        Example:
            >>> import gymnasium as gym
            >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), initial_demos=5)
            >>> env.reaction_frames, env.reaction_relabel = 2, True
            >>> _ = env.reset(seed=0)
            >>> for key in (None, None, None, 1):
            ...     _ = env.step(key)
            >>> [d.action for d in env.learner.demonstrations]
            [0, 1, 1, 1]
        """
        return self._reaction_relabel

    @reaction_relabel.setter
    def reaction_relabel(self, value):
        if not isinstance(value, bool):
            raise ValueError(f"reaction_relabel must be True or False, got {value!r}")
        self._reaction_relabel = value

    @property
    def teacher(self):
        """The teacher (`wrappers.teachers.Teacher`), or None; settable (a resumed session gets one)."""
        return self._teacher

    @teacher.setter
    def teacher(self, teacher):
        _check_teacher(teacher)
        self._teacher = teacher
        # the protocol's optional part, resolved once: correct(obs, action_taken, next_obs, info)
        correct = getattr(teacher, "correct", None)
        self._correct = correct if callable(correct) else None

    @property
    def method(self):
        """The learner's method (`cba.Method`)."""
        return self.learner.method

    @property
    def in_initial_phase(self) -> bool:
        """True while fewer than ``initial_demos`` demonstrations of source ``"initial"`` exist."""
        return self.loop.in_initial_phase

    @property
    def retrain_due(self) -> bool:
        """``learner.retrain_due``, and also True once the initial phase is over while the model
        has not been trained on all of it (so ``auto_retrain=False`` callers retrain then too)."""
        return self.loop.retrain_due

    # -- gymnasium API --------------------------------------------------------------------------

    def reset(self, *, seed=None, options=None):
        """Reset the env, clear the per-episode state and write a ``reset`` record (and, the first
        time, the recording's header with this ``seed``).

        Raises:
            ValueError: ``seed`` is not None or an integer >= 0 (what gymnasium and a replay accept),
                or the observation is refused.
        """
        if seed is not None and (isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral)
                                 or seed < 0):
            raise ValueError(f"reset() seed must be None or an integer >= 0, got {seed!r}")
        obs, info = self.env.reset(seed=seed, options=options)
        s = self._flatten_checked(obs, "reset()")
        self._obs, self._state, self._info = obs, s, info
        self.loop.reset()
        self._idle_run = 0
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
            ValueError: ``action`` or the teacher's answer is not an action of the space.
            ObservationRefused: (a ValueError) the new observation contains NaN/inf or values
                out of range; the frame is recorded first, and a replay expects the same.
            gymnasium.error.ResetNeeded: before the first `reset`, and after a step that returned
                ``terminated`` or ``truncated`` until the next `reset`.
            OSError: the recording could not be written (the env stepped; the frame is lost and the
                recording holds every frame before it).
            Exception: what the env's own ``step`` raised, after the frame is recorded with it
                (``info["error"]``); the wrapper then refuses to step until `reset`.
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
        if action is not None and self._idle_run and action != self.idle_action and self._action_complete \
                and self.reaction_frames > 0 and self.loop.phase is Phase.INITIAL:
            n = min(self.reaction_frames, self._idle_run)  # the frames the person's reaction took
            if self.reaction_relabel:
                self._relabel(n, action)  # ... were the key's
            else:
                for _ in range(n):
                    self._withdraw(reaction=True)  # ... were not the person's label
        model_before = self.learner.model if self._writer is not None else None
        step = self.loop.step(s, action, action_complete=self._action_complete, ask=self._ask_now, checked=True)
        if step.counted_as == "initial" and step.key is None:
            self._idle_run += 1
        elif step.counted_as not in (None, "waiting", "ignored"):
            self._idle_run = 0
        if step.action is None:  # waiting for an answer: the env is not stepped
            return self._wait(s, obs, last_info, step, model_before)
        self._error_step = None
        try:
            obs2, reward, terminated, truncated, info2 = self.env.step(step.action)
        except Exception as e:
            # the env's state is unknown now: no step on the old observation until a reset (a replay
            # expects the same error at this frame)
            self._broken = f"the env raised {type(e).__name__} in step(); reset() the env"
            self._error_step = step
            self._write_frame(s, step, model_before, {"error": f"{type(e).__name__}: {e}"}, None, None, None)
            raise
        ended = "terminated" if terminated else ("truncated" if truncated else None)
        if step.teacher_call == "correct" and step.key is None:
            correct = self._correct
            if correct is not None:
                try:
                    answer = correct(obs, step.action, obs2, info2)
                    if answer is not None:
                        answer = self._valid_action(answer, "teacher.correct() returned")
                except BaseException:
                    # the env has stepped: record the frame as it happened (no correction), then raise
                    try:
                        self._write_frame(s, step, model_before, info2, reward, terminated, truncated)
                    finally:
                        self._advance_quietly(obs2, info2, ended)
                    raise
                step = self.loop.after_action(step, s, answer)  # lines 21-26
        if self._writer is not None:
            try:
                self._write_frame(s, step, model_before, info2, reward, terminated, truncated)
            except OSError:
                self._advance_quietly(obs2, info2, ended)
                raise
        info = dict(info2)
        info["cba"] = self._cba_info(step)
        try:
            self._advance(obs2, info2, ended)
        except ValueError as e:
            raise ObservationRefused(str(e), (obs2, reward, terminated, truncated, info)) from None
        return obs2, reward, terminated, truncated, info

    def _advance(self, obs2, info2, ended=None):
        self._obs, self._info = obs2, info2
        self._action_complete = bool(info2.get("action_complete", True))
        self._ended = ended
        try:
            self._state = self._flatten_checked(obs2, "step()")
        except ValueError as e:
            self._broken = f"{e}; reset() the env"
            raise

    def _advance_quietly(self, obs2, info2, ended=None):
        """`_advance` on the way out of another error, which stays the one raised (a refused new
        observation still marks the wrapper as needing a reset)."""
        try:
            self._advance(obs2, info2, ended)
        except ValueError:
            pass

    def _ask_now(self):
        """The teacher's answer for the current observation (what `cba.Algorithm2.step` asks)."""
        return self._ask(self._obs, self._info)

    def _ask(self, obs, info):
        if self.teacher is None:
            return None
        answer = self.teacher(obs, info)
        if answer is None:
            return None
        return self._valid_action(answer, "the teacher returned")

    def _wait(self, s, obs, info, step, model_before):
        if self._writer is not None:
            self._write_frame(s, step, model_before, info, 0.0, False, False)
        out = dict(info)
        out["cba"] = self._cba_info(step)
        return copy.deepcopy(obs), 0.0, False, False, out

    @staticmethod
    def _cba_info(step):
        d = step.decision
        if d is None:
            return {"source": step.source, "action": step.action, "confidence": None, "distance": None,
                    "confidence_threshold": None, "distance_threshold": None, "asked": step.asked,
                    "counted_as": step.counted_as, "decision": None}
        conf = None if math.isnan(d.confidence) else d.confidence  # NaN: no model yet
        return {"source": step.source, "action": step.action, "confidence": conf, "distance": d.distance,
                "confidence_threshold": d.confidence_threshold, "distance_threshold": d.distance_threshold,
                "asked": step.asked, "counted_as": step.counted_as, "decision": d}

    # -- recording ------------------------------------------------------------------------------

    def _header(self, seed):
        spec = self.env.spec
        env = {"id": None, "kwargs": {}, "max_episode_steps": None}
        if spec is not None:
            env = {"id": spec.id, "kwargs": {k: v for k, v in (spec.kwargs or {}).items() if k != "render_mode"},
                   "max_episode_steps": spec.max_episode_steps}
        header = {"made_by": "wrappers.ConfidenceBasedAutonomy"}
        header.update(self._record_header)
        state = self.learner.to_dict()
        header.update(seed=seed, mode=self.method.name, learner=state["config"], env=env,
                      initial_demos=self.initial_demos, idle_action=self.idle_action)
        if state["demonstrations"]:  # a learner fitted or restored before the recording began
            header["learner_state"] = state
        header.setdefault("fps", self.method.default_fps)
        return header

    def _write_frame(self, s, step, model_before, info, reward, terminated, truncated):
        if self._writer is None:
            return
        decision = step.decision
        rec = {"type": "frame", "frame": self._frame, "state": s.tolist(),
               "decision": None if decision is None else decision.to_dict(),
               "key": step.key, "counted_as": step.counted_as, "action": step.action, "source": step.source,
               "teacher_call": step.teacher_call, "key_from": step.key_from,
               "reward": None if reward is None else float(reward),
               "terminated": None if terminated is None else bool(terminated),
               "truncated": None if truncated is None else bool(truncated),
               "info": {k: v for k, v in (info or {}).items() if k != "cba" and (v is None or isinstance(v, _SCALARS))}}
        # the model this frame's decision used: the one in force when the step began, unless a
        # retrain in another thread swapped it in between (then the decision's own model)
        model = model_before
        if decision is not None and (0 if model is None else model.trained_on) != decision.trained_on:
            model = self.learner.model
        if self._rec_force or model is not self._rec_model:
            info_m = {"trained_on": 0, "components": None} if model is None else {
                "trained_on": model.trained_on,
                "components": None if model.components is None else {str(k): v for k, v in model.components.items()}}
            rec["model"] = info_m
            self._rec_model = model
        autonomy = self.learner.autonomy
        if self._rec_force or autonomy != self._rec_autonomy:
            rec["autonomy"] = autonomy
            self._rec_autonomy = autonomy
        self._rec_force = False
        self._frame += 1
        self._writer.write(rec)

    def act(self, obs) -> int:
        """The learned policy alone on an observation of the env, never asking: the observation is
        flattened as the learner sees it (a Discrete one one-hot, a Tuple/Dict's parts joined), then
        ``learner.act``. For judging the taught policy after teaching.

        Example:
            >>> import gymnasium as gym
            >>> from wrappers.teachers import FrozenLakeExpert, ScriptedTeacher
            >>> env = ConfidenceBasedAutonomy(gym.make("FrozenLake-v1", is_slippery=False),
            ...                               ScriptedTeacher(FrozenLakeExpert()), seed=0)
            >>> obs, _ = env.reset(seed=0)
            >>> for _ in range(12):
            ...     obs, _, done, _, _ = env.step()
            ...     if done:
            ...         obs, _ = env.reset(seed=0)
            >>> env.act(0) == FrozenLakeExpert()(0)   # square 0, not the flat one-hot state
            True
        """
        return self.learner.act(self._flatten_checked(obs, "act()"))

    def withdraw(self):
        """Take the last demonstration back out of the training set (the teacher pressed a wrong
        key; `cba.Algorithm2.withdraw`: a model trained on it is retrained on the rest at once) and
        record it as a ``withdraw`` record (``frame``: the next frame, ``demonstrations``: T's size
        after it, the withdrawn ``source`` and ``action``), which a replay applies at the same place.

        Returns:
            the withdrawn `cba.Demonstration`, or None when there is none (nothing is recorded).

        Raises:
            OSError: the recording could not be written (the demonstration is withdrawn).

        Example:
            >>> import gymnasium as gym
            >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), initial_demos=3)
            >>> _ = env.reset(seed=0)
            >>> _ = env.step(1)
            >>> env.withdraw().action, len(env.learner.demonstrations), env.in_initial_phase
            (1, 0, True)
        """
        self._idle_run = 0
        return self._withdraw()

    def _relabel(self, count, action):
        """The last ``count`` demonstrations get the label ``action`` (`cba.Algorithm2.relabel`), as a
        ``relabel`` record (``frame``: the next frame, ``count``, ``action``, ``demonstrations``: T's
        size) that a replay applies at the same place."""
        demos = self.loop.relabel(count, action)
        if demos and self._writer is not None:
            self._writer.write({"type": "relabel", "frame": self._frame, "count": len(demos), "action": int(action),
                                "demonstrations": len(self.learner.demonstrations)})
        return demos

    def _withdraw(self, reaction=False):
        demo = self.loop.withdraw()
        if demo is not None and self._writer is not None:
            self._writer.write({"type": "withdraw", "frame": self._frame,
                                "demonstrations": len(self.learner.demonstrations), "source": demo.source,
                                "action": demo.action, **({"reaction": True} if reaction else {})})
        return demo

    def record_event(self, kind, **fields):
        """Append an event record ``{"type": kind, "frame": <next frame>, **fields}`` to the recording
        (e.g. ``record_event("fps", fps=2.0)`` from an app); nothing happens when not recording.
        Replays skip events; they are there for the person reading the file (a withdrawn
        demonstration is not an event: `withdraw` records it)."""
        if kind in RECORD_TYPES:
            raise ValueError(f"record_event: {kind!r} is a record type of its own, not an event")
        if self._writer is not None:
            self._writer.write({"type": str(kind), "frame": self._frame, **fields})

    def continue_recording(self, writer, frames_so_far):
        """Append frames to ``writer`` (a `wrappers.recording.RecordingWriter` with ``append=True``),
        numbered from ``frames_so_far`` on; `wrappers.replay.resume` uses it after the replay."""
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
        c = self.learner.options
        return (f"<ConfidenceBasedAutonomy{self.env} method={c.method!r} policy={c.policy!r} "
                f"demonstrations={len(self.learner.demonstrations)}>")
