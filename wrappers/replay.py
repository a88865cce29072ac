"""The replay engine: re-run a recorded session (`wrappers.recording`) and check it, or resume it.

A recording's header says which env (``env.id``/``kwargs``) and which learner (``learner``)
were used; each frame says which model was in force (``model``), where the autonomy knob stood
(``autonomy``) and which key the teacher gave (``key``). That is enough to rebuild the session
exactly: the learner's retrains depend only on its seed, the demonstrations and the component
counts, so the model of every frame can be rebuilt even when the live session retrained at odd
moments (in a worker thread, or from outside every few steps).

Inside:

- `Replay`: iterate over a recording, one `ReplayStep` per frame;
- `check_recording`: replay a whole file headlessly -> `ReplayResult`;
- `replay_to_end`: replay a whole file unchecked -> the `Replay`, with the learner the session ended with;
- `resume`: replay a file, then keep teaching and appending to it.

It works for any env registered with Gymnasium (CartPole recorded from plain Python, or the
terminal app's ``cba/PaperHighway-v0``).

A recording is data: nothing in it is imported or called by name. The header's env must be an id
already registered (no ``module:Env`` form, which would make gymnasium import the module), with
plain JSON keyword arguments with no "." or ":" in a string or key outside a number (some envs
import what such a string names, e.g. highway-env's ``other_vehicles_type``, whatever comes before
its last "."); the file's ``render_mode`` is dropped (the caller chooses); its learner's policy comes
from the table in `cba.saved`; ``learner_state`` is an inline object, never a path. Every field a
replay uses is checked, and a bad one is a `wrappers.recording.RecordingError` (a ValueError) that
names the file and the line.

Example:
    >>> import gymnasium as gym, os, tempfile
    >>> from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert
    >>> path = os.path.join(tempfile.mkdtemp(), "cartpole.jsonl")
    >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path)
    >>> _ = env.reset(seed=3)
    >>> for _ in range(30):
    ...     _ = env.step()
    >>> env.close()
    >>> check_recording(path)
    ReplayResult(frames_checked=30, mismatches=0, truncated=False, first_mismatch=None, detail=None, line=None,
                 max_drift=0.0, version_differences=(), stopped=None, frames_total=30)
"""

from __future__ import annotations

import bisect
import json
import math
import numbers
import re
import threading
from concurrent.futures import Future
from dataclasses import dataclass, field, replace

import gymnasium as gym

import numpy as np

from cba import CBALearner, CBAMixin, METHODS
from wrappers.recording import RecordingError, RecordingWriter, jsonable, read_recording
from cba.saved import check_model_info, version_differences

from .autonomy import RESERVED_HEADER_FIELDS, ConfidenceBasedAutonomy, ObservationRefused

__all__ = ["Replay", "ReplayStep", "ReplayResult", "ReplayMismatch", "check_recording", "replay_to_end", "resume",
           "check_env_id", "check_env_kwargs", "ENV_PACKAGES"]


@dataclass(frozen=True)
class ReplayStep:
    """One frame of a recording, re-run."""

    index: int
    """Position of the frame among the recording's frames (0-based)."""
    record: dict
    """The frame record as read from the file."""
    decision: object
    """The replayed `cba.Decision` (None when no decision was made)."""
    matches: bool
    """The replayed decision matches the recorded one (its action, boundary, ``autonomous`` and
    ``trained_on`` exactly, its floats within `FLOAT_TOLERANCE`; None == None), and so do the
    state the learner saw (within the tolerance), the executed action and the step's source."""
    obs: object
    """The observation after the replayed step."""
    info: dict
    """The info of the replayed step (with ``info["cba"]``)."""
    reason: str | None = None
    """What differed, when `matches` is False."""
    drift: float = 0.0
    """The largest relative difference of a float (confidence, distance, thresholds, state) from
    the recorded one; up to `FLOAT_TOLERANCE` it counts as a match."""
    obs_before: object = None
    """The observation the frame started from (the env's own, as `obs` is)."""
    episode: int = 0
    """Which env episode of the recording the frame belongs to (0-based: one per reset)."""
    reward: float = 0.0
    """The replayed step's reward (0 while waiting)."""
    terminated: bool = False
    """The replayed step ended the episode."""
    truncated: bool = False
    """The replayed step truncated the episode."""
    events: tuple = ()
    """The records between the previous frame and this one other than resets (``withdraw``, ``fps``,
    ...), in file order."""


@dataclass(frozen=True)
class ReplayResult:
    """What `check_recording` found."""

    frames_checked: int
    """How many frames were replayed."""
    mismatches: int
    """How many of them did not match (see `ReplayStep.matches`)."""
    truncated: bool
    """The file's last line was cut off (a crash); the replay stopped at the last whole frame."""
    first_mismatch: int | None
    """Index (= ``frame`` number in the wrapper's recordings) of the first mismatching frame."""
    detail: str | None = None
    """What differed at the first mismatch (or the error that stopped the replay)."""
    line: int | None = None
    """The file's line number of the first mismatching frame."""
    max_drift: float = 0.0
    """The largest relative float difference seen in frames that matched (see `ReplayStep.drift`)."""
    version_differences: tuple = field(default=())
    """How the versions the file was made with differ from this machine's (``"numpy 2.3.0 (here
    2.4.6)"``, ...); empty when they agree or the file has no ``versions``."""
    stopped: str | None = None
    """Why the replay stopped before the file's end (a frame that could not be replayed), or None;
    the frames after it were not checked (``frames_total`` says how many the file holds)."""
    frames_total: int | None = field(default=None, compare=False)
    """How many frame records the file holds (not compared: it describes the file, not the check)."""


class ReplayMismatch(ValueError):
    """`resume` with ``strict=True`` met a frame that does not replay as recorded."""

    def __init__(self, path, index, line, reason):
        self.path, self.index, self.line, self.reason = path, index, line, reason
        super().__init__(f"{path}:{line}: frame {index} does not replay as recorded ({reason}); "
                         f"resume(strict=False) continues anyway")


class _FrameTeacher:
    """Answers with the current frame's key, for frames whose key came from the teacher object."""

    def __init__(self):
        self.key = None

    def __call__(self, obs, info):
        return self.key

    def correct(self, obs, action_taken, next_obs, info):
        return self.key


class Replay:
    """Re-run a recording frame by frame through a `ConfidenceBasedAutonomy` wrapper.

    The env is made with ``gymnasium.make(header["env"]["id"], **kwargs)`` (``env_overrides``
    update the kwargs; ``render_mode`` is added), the wrapper with the header's learner
    configuration, ``auto_retrain=False``, ``initial_demos`` and ``idle_action`` (and the header's
    ``learner_state`` restored, when the learner had demonstrations before recording). Then the records
    are replayed in order: a ``reset`` record resets with its seed (and options); before each
    frame the model is synchronised to the frame's ``model`` record (else to the recorded
    decision's ``trained_on``) and the autonomy knob to its ``autonomy``; the frame is then
    stepped with its key (a key the teacher object gave is given by the teacher again, so that
    ``correct`` answers are replayed after the step as they happened). A recording without a
    ``reset`` record before its first frame is reset with the header's ``seed`` first.

    Args:
        path: the recording.
        render_mode: for the env (e.g. ``"ansi"``); ``"auto"``: what the terminal replay shows, the
            env's ``ansi`` where it has one, else ``rgb_array`` (`wrappers.envs.view_mode`).
        make_env: optional ``callable() -> env`` instead of ``gymnasium.make`` (for an env that is
            not registered).
        **env_overrides: keyword arguments for ``gymnasium.make`` that replace the recorded ones.

    Raises:
        wrappers.recording.RecordingError: not a readable recording, or a header field that is wrong
            (the env id, its kwargs, the learner, ``learner_state``, ...); while iterating, a frame
            whose fields cannot be replayed. The message is ``"<path>:<line>: ..."``.

    Example:
        See the module docstring; ``for step in Replay(path): assert step.matches``.
    """

    def __init__(self, path, *, render_mode=None, make_env=None, **env_overrides):
        self.recording = read_recording(path)
        h = self.recording.header
        self.header = h
        at = f"{self.recording.path}:1"
        fields = _header_fields(h, at)
        try:
            config = CBAMixin.options_from_config(fields["learner"], at, "learner")
        except ValueError as e:
            raise RecordingError(str(e)) from None
        if fields["mode"] is not None and "method" not in config:
            config["method"] = fields["mode"]
        config["auto_retrain"] = False
        self.auto_retrain = fields["learner"].get("auto_retrain", True) is not False
        """The recorded learner's ``auto_retrain`` (the replay itself retrains only where the file says)."""
        if make_env is not None:
            env = make_env()
        else:
            env_spec = fields["env"]
            if env_spec.get("id") is None:
                raise RecordingError(f"{at}: the header names no env (env.id); pass make_env=")
            kwargs = dict(env_spec.get("kwargs") or {})
            kwargs.pop("render_mode", None)  # how to show the env is the caller's choice, never the file's
            kwargs.update(env_overrides)
            if render_mode == "auto":  # what a terminal shows: ansi where the env has it, else rgb_array
                from wrappers.envs import view_mode

                try:
                    render_mode = view_mode(env_spec["id"], {k: v for k, v in kwargs.items() if k != "render_mode"})
                except Exception as e:  # noqa: BLE001 - the file's env, reported as a bad header
                    raise RecordingError(f"{at}: env {env_spec['id']!r}: {e}") from None
            if render_mode is not None:
                kwargs["render_mode"] = render_mode
            if env_spec.get("max_episode_steps") is not None and "max_episode_steps" not in kwargs:
                kwargs["max_episode_steps"] = env_spec["max_episode_steps"]
            try:
                env = gym.make(env_spec["id"], **kwargs)
            except Exception as e:  # noqa: BLE001 - the file's env settings, reported as a bad header
                raise RecordingError(f"{at}: env {env_spec['id']!r} cannot be made with the recorded "
                                     f"settings: {type(e).__name__}: {e}") from None
        self._teacher = _FrameTeacher()
        try:
            self.wrapper = ConfidenceBasedAutonomy(
                env, self._teacher, initial_demos=fields["initial_demos"], idle_action=fields["idle_action"],
                record_header={k: v for k, v in h.items() if k not in RESERVED_HEADER_FIELDS}, **config)
        except (ValueError, TypeError) as e:
            env.close()
            raise RecordingError(f"{at}: {e}") from None
        if fields["learner_state"]:  # the learner had demonstrations before the recording began
            try:
                self.wrapper.learner.restore(fields["learner_state"], where=f"{at}: learner_state")
            except ValueError as e:
                self.wrapper.close()
                raise RecordingError(str(e)) from None
        self.frames_replayed = 0
        self.mismatches = 0
        self.last_frame = None
        self._started = False
        self._ahead = None  # (model, Future of its fit): what `prefetch` fits for a frame ahead
        self._points = None  # `_change_points`, once computed
        self._ahead_lock = threading.Lock()

    # -- what the terminal replay uses ----------------------------------------------------------

    @property
    def env(self):
        """The wrapper (an env: ``render()``, ``unwrapped``)."""
        return self.wrapper

    @property
    def truncated(self) -> bool:
        """The file's last line was cut off; the replay ends at the last whole frame."""
        return self.recording.truncated

    def render(self):
        """The wrapped env's render (set ``render_mode``)."""
        return self.wrapper.render()

    # -- the replay -----------------------------------------------------------------------------

    def prefetch(self) -> bool:
        """Fit the next model the replay will put in force as soon as the demonstrations it was trained
        on are in; whether it fitted one. A live session trains a model in a worker while frames go on,
        so a model comes into force frames after its last demonstration: a player calls this in a
        worker thread after each frame, and the frame that needs the model takes this fit instead of
        waiting for a fit of its own (it waits for this one if it is not done yet). The replay is the
        same either way: a fitted model is put in force only if it is the very model that frame would
        fit (`cba.learner.FittedModel.fits`), else the frame fits its own.

        It looks past the frames that keep the model in force, and stops at a ``withdraw`` or
        ``relabel`` record (they change the demonstrations), at a model whose demonstrations are not
        all in yet, and at a field that cannot be used (the frame reports that). One model is held
        ahead at a time; asking again for the same one returns False.
        """
        target = self._next_model()
        if target is None:
            return False
        with self._ahead_lock:
            if self._ahead is not None and self._ahead[0] == target:
                return False
            fitted = Future()  # a `cba.learner.FittedModel`, or None if the fit failed
            self._ahead = (target, fitted)
        model = None
        try:
            model = self.wrapper.learner.fit_model(target[0], components=target[1])
        except Exception:  # noqa: BLE001 - a model that cannot be had is the frame's to report, as a replay does
            pass
        finally:
            fitted.set_result(model)  # always: a frame may wait for it
        return model is not None

    def _next_model(self):
        """``(trained_on, components)`` of the next frame ahead that changes the model in force, if
        every demonstration it was trained on is in; else None. It looks at the next frame, then only
        at the records where the recorded model changes (`_change_points`), so a long tail that keeps
        one model costs nothing."""
        records = self.recording.records
        i = getattr(self, "_next_record", None)
        if i is None or self._over:
            return None
        learner = self.wrapper.learner
        n, have = len(learner.demonstrations), _in_force(learner)
        while i < len(records) and records[i].get("type") not in ("frame", "withdraw", "relabel"):
            i += 1
        points = self._change_points()
        # the next frame (the model in force may not be the recorded one there, after a withdraw), then
        # the points after it: between two points every frame wants what the point before it wants
        for j in ([i] if i < len(records) else []) + points[bisect.bisect_right(points, i):]:
            rec = records[j]
            if rec.get("type") in ("withdraw", "relabel"):
                return None
            if isinstance(rec.get("model"), dict) and "trained_on" not in rec["model"]:
                return None  # "all the demonstrations in at that frame": not known yet
            try:
                wanted = self._wanted_model(rec, n)
            except (ValueError, TypeError):
                return None
            if wanted is None or not _changes(have, wanted):
                continue
            return wanted if wanted[0] > 0 else None  # no model: nothing to fit
        return None

    def _change_points(self) -> list:
        """The positions of the records `_next_model` must look at (computed once: a recording does
        not change): every ``withdraw`` and ``relabel``, and every frame whose recorded model (its
        ``model`` record, else its decision's ``trained_on``) is not the one recorded before it."""
        if self._points is None:
            points, last = [], None
            for j, rec in enumerate(self.recording.records):
                kind = rec.get("type")
                if kind in ("withdraw", "relabel"):
                    points.append(j)
                elif kind == "frame":
                    model, decision = rec.get("model"), rec.get("decision")
                    key = ((model.get("trained_on", "all"), model.get("components")) if isinstance(model, dict) else
                           ("model", model) if model is not None else  # not an object: the frame reports it
                           (decision.get("trained_on"), None) if isinstance(decision, dict)
                           and decision.get("trained_on") is not None else None)
                    if key is not None and key != last:
                        points.append(j)
                        last = key
            self._points = points
        return self._points

    def warm_up(self) -> None:
        """Fit the recorded learner's classifier once on a few made-up rows, in a throwaway learner:
        the first model's fit then does not pay the one-time costs (imports, the fast forest's check
        against scikit-learn's own fit). A player calls this in a worker at its start; the replay is
        the same with or without it."""
        opts = self.wrapper.learner.options
        if opts.actions is None or opts.n_features is None:
            import cba.classifiers  # noqa: F401  (scikit-learn, at least)
            return
        rng = np.random.default_rng(0)
        actions = np.repeat(np.asarray(opts.actions), 8)
        states = rng.normal(0.0, 1.0, (len(actions), opts.n_features)) + actions[:, None]
        try:
            CBALearner(opts.replace(auto_retrain=False)).fit(states, actions)
        except Exception:  # noqa: BLE001 - a warm-up only: the replay's own fit reports what is wrong
            pass

    @staticmethod
    def _wanted_model(rec, n):
        """``(trained_on, components)`` the frame record ``rec`` was decided with (its ``model`` record,
        else its decision's ``trained_on``, with the counts the retrain finds), or None: the model in
        force stays. ``n``: the demonstrations in at the frame."""
        model, recorded = rec.get("model"), rec.get("decision")
        if model is not None:
            return check_model_info(model, n)
        if isinstance(recorded, dict) and recorded.get("trained_on") is not None:
            return check_model_info({"trained_on": recorded["trained_on"]}, n, "decision")[0], None
        return None

    def _sync_model(self, rec) -> bool:
        """Put in force the model the frame record ``rec`` was decided with (its ``model`` record,
        else its decision's ``trained_on``); whether the model changed."""
        learner = self.wrapper.learner
        wanted = self._wanted_model(rec, len(learner.demonstrations))
        if wanted is None:
            return False
        before = learner.model
        if not _changes(_in_force(learner), wanted):
            return False
        fitted = None
        with self._ahead_lock:
            ahead = self._ahead
        if ahead is not None and ahead[0] == wanted:
            fitted = ahead[1].result()  # a worker is fitting this very model: take its fit
            with self._ahead_lock:
                if self._ahead is ahead:
                    self._ahead = None
        learner.sync_model(*wanted, fitted=fitted)
        return learner.model is not before

    def __iter__(self):
        if self._started:
            raise RuntimeError("a Replay can be iterated once; make a new one to replay again")
        self._started = True
        w = self.wrapper
        records = self.recording.records
        first = next((r for r in records if r.get("type") in ("frame", "reset")), None)
        episode = -1
        if first is None or first.get("type") == "frame":
            w.reset(seed=self.header.get("seed"))
            episode = 0
        index = 0
        self._over = self._recorded_over = False
        events = []
        for position, (rec, line) in enumerate(zip(records, self.recording.lines)):
            self._next_record = position + 1  # where `prefetch` looks once this record is replayed
            kind = rec.get("type")
            at = f"{self.recording.path}:{line}"
            if kind == "withdraw":
                self._withdraw(rec, at)
                events.append(rec)
            elif kind == "relabel":
                self._relabel(rec, at)
                events.append(rec)
            elif kind == "reset":
                seed, options = rec.get("seed"), rec.get("options")
                if seed is not None and not (_int(seed) and seed >= 0):
                    raise RecordingError(f"{at}: reset seed must be an integer >= 0 or null, got {seed!r}")
                if options is not None and not isinstance(options, dict):
                    raise RecordingError(f"{at}: reset options must be an object or null, got {options!r}")
                try:
                    w.reset(seed=seed, options=options)
                except (ValueError, TypeError) as e:
                    raise RecordingError(f"{at}: reset: {e}") from None
                self._over = self._recorded_over = False
                episode += 1
            elif kind == "frame":
                if self._over and not self._recorded_over:
                    # the replayed episode ended where the recorded one went on: stepping on would be
                    # undefined behaviour of the env
                    step = ReplayStep(index, rec, None, False, None, None,
                                      "the replayed episode ended before the recorded one", episode=episode)
                elif self._over and self._recorded_over:
                    raise RecordingError(f"{at}: frame {index} follows the end of an episode without a reset record")
                else:
                    try:
                        step = self._frame(index, rec, episode)
                    except (ValueError, TypeError) as e:
                        raise RecordingError(f"{at}: frame {index}: {e}") from None
                self._recorded_over = (rec.get("terminated") is True or rec.get("truncated") is True
                                       or _env_error(rec) is not None)  # the env raised: a reset follows
                index += 1
                self.frames_replayed = index
                self.last_frame = rec
                if not step.matches:
                    self.mismatches += 1
                if events:
                    step = replace(step, events=tuple(events))
                    events = []
                yield step
            elif kind is not None:
                events.append(rec)

    def _withdraw(self, rec, at):
        """A ``withdraw`` record: the last demonstration is taken back, as the live session did."""
        n = rec.get("demonstrations")
        if not (_int(n) and n >= 0):
            raise RecordingError(f"{at}: withdraw: demonstrations must be an integer >= 0, got {n!r}")
        demo = self.wrapper.withdraw()
        if demo is None or len(self.wrapper.learner.demonstrations) != n:
            have = len(self.wrapper.learner.demonstrations) + (demo is not None)
            raise RecordingError(f"{at}: withdraw: the replay has {have} demonstrations to take one back from; "
                                 f"the recording says {n + 1}")

    def _relabel(self, rec, at):
        """A ``relabel`` record: the last ``count`` demonstrations get the label ``action``, as the
        live session gave them."""
        n, count, action = rec.get("demonstrations"), rec.get("count"), rec.get("action")
        have = len(self.wrapper.learner.demonstrations)
        if not (_int(n) and n == have):
            raise RecordingError(f"{at}: relabel: the replay has {have} demonstrations; the recording says {n!r}")
        if not (_int(count) and 1 <= count <= have):
            raise RecordingError(f"{at}: relabel: count must be an integer in [1, {have}], got {count!r}")
        try:
            self.wrapper._relabel(count, action)
        except (ValueError, TypeError) as e:
            raise RecordingError(f"{at}: relabel: {e}") from None

    def _frame(self, index, rec, episode=0):
        if rec.get("frame") != index:  # frames are numbered 0, 1, ... in the file: the first sign of a lost one
            raise ValueError(f"the recording numbers this frame {rec.get('frame')!r}, the replay {index}: a frame "
                             f"before it is missing or is no longer a frame record")
        w = self.wrapper
        obs_before = w.last_obs
        recorded = rec.get("decision")
        learner = w.learner
        if recorded is not None and not isinstance(recorded, dict):
            raise ValueError(f"decision must be an object or null, got {recorded!r}")
        self._sync_model(rec)
        if rec.get("autonomy") is not None:
            learner.autonomy = rec["autonomy"]
        key, key_from = rec.get("key"), rec.get("key_from")
        if key_from not in (None, "step", "teacher"):
            raise ValueError(f"key_from must be \"step\", \"teacher\" or null, got {key_from!r}")
        state = w.last_state.tolist() if w.last_state is not None else None
        self._teacher.key = key if key_from == "teacher" else None
        refused = False
        recorded_error = _env_error(rec)
        error = None
        try:
            obs, reward, terminated, truncated, info = w.step(None if key_from == "teacher" else key)
        except ObservationRefused as e:  # as live, where the frame was recorded before the error
            (obs, reward, terminated, truncated, info), refused = e.result, True
        except Exception as e:  # noqa: BLE001 - the env's own step raised: the recording may say so too
            if w._error_step is None:
                raise
            error = f"{type(e).__name__}: {e}"
            obs, reward, terminated, truncated = obs_before, 0.0, False, False
            info, refused = {"error": error, "cba": w._cba_info(w._error_step)}, True
        finally:
            self._teacher.key = None
        self._over = bool(terminated or truncated or refused)  # only a reset can follow
        d = info["cba"]["decision"]
        replayed = None if d is None else _as_json(d.to_dict())
        drift = 0.0
        reason, drift = _compare_decision(replayed, recorded)
        if reason is None and error != recorded_error:
            reason = (f"the env raised {error}; the recording says {recorded_error or 'it did not'}" if error else
                      f"the recording says the env raised {recorded_error}; the replay's env did not")
        if reason is None and rec.get("state") is not None:
            r, dr = _compare_floats(state, rec["state"])
            reason, drift = (f"state {state} != recorded {rec['state']}" if r else None), max(drift, dr)
        if reason is None and info["cba"]["action"] != rec.get("action"):
            reason = f"action {info['cba']['action']} != recorded {rec.get('action')}"
        if reason is None and "source" in rec and info["cba"]["source"] != rec["source"]:
            reason = f"source {info['cba']['source']!r} != recorded {rec['source']!r}"
        return ReplayStep(index, rec, d, reason is None, obs, info, reason, drift, obs_before, episode,
                          float(reward), bool(terminated), bool(truncated))


def _in_force(learner):
    """``(trained_on, components)`` of the learner's model in force."""
    model = learner.model
    return learner.trained_on, None if model is None else model.components


def _changes(have, wanted) -> bool:
    """Whether putting ``wanted`` (``(trained_on, components)``) in force changes the model ``have``
    (as `cba.CBALearner.sync_model` decides: components count only where both sides have them)."""
    (n_have, c_have), (n_want, c_want) = have, wanted
    if n_want == 0:
        return n_have != 0
    return (n_have != n_want or
            (c_want is not None and c_have is not None and {str(k): v for k, v in c_have.items()} != c_want))


def _env_error(rec):
    """What the env raised in a frame's step, as recorded (``info["error"]``), or None."""
    info = rec.get("info")
    return info.get("error") if isinstance(info, dict) else None


def _as_json(value):
    return json.loads(json.dumps(jsonable(value)))


#: Relative tolerance of a float in a replay (a confidence, a distance, a threshold, the state):
#: another CPU or BLAS may differ in the last digits. Discrete fields must match exactly.
FLOAT_TOLERANCE = 1e-9
#: The fields of a decision that must match exactly.
DISCRETE_FIELDS = ("action", "boundary", "autonomous", "trained_on")


def _drift(a, b):
    """``(matches, relative drift)`` of two recorded numbers (``"inf"``/``"nan"`` strings compare exactly)."""
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float)) \
            or not isinstance(b, (int, float)):
        return a == b, 0.0
    try:
        a, b = float(a), float(b)
    except OverflowError:
        return False, 0.0
    if a == b:
        return True, 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return False, 0.0
    scale = max(abs(a), abs(b))
    drift = abs(a - b) / scale
    return drift <= FLOAT_TOLERANCE or abs(a - b) <= 1e-300, drift


def _compare_floats(xs, ys):
    """``(differs, largest relative drift)`` of two lists of numbers."""
    if not isinstance(xs, list) or not isinstance(ys, list) or len(xs) != len(ys):
        return True, 0.0
    worst, differs = 0.0, False
    for x, y in zip(xs, ys):
        ok, drift = _drift(x, y)
        differs |= not ok
        worst = max(worst, drift)
    return differs, worst


def _compare_decision(replayed, recorded):
    """``(reason or None, largest relative drift)``: discrete fields exactly, floats within tolerance."""
    if replayed is None or recorded is None:
        return (None if replayed is recorded else f"decision {replayed} != recorded {recorded}"), 0.0
    worst = 0.0
    for key in sorted(set(replayed) | set(recorded)):
        a, b = replayed.get(key), recorded.get(key)
        if key in DISCRETE_FIELDS:
            ok = a == b and type(a) is type(b) if isinstance(a, bool) or isinstance(b, bool) else a == b
            drift = 0.0
        else:
            ok, drift = _drift(a, b)
        if not ok:
            return f"decision {key} {a!r} != recorded {b!r} (decision {replayed})", drift
        worst = max(worst, drift)
    return None, worst


def _int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


# a string such as "highway_env.vehicle.behavior.IDMVehicle": some envs import what it names. What an env
# imports is whatever comes before its last "." (highway-env: ``path.rsplit(".", 1)``), spaces and
# dashes included, so any "." or ":" is refused, in keys too, except in a number ("0.5", "1e-3")
_NUMBER = re.compile(r"^\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*$")


def _names_code(text: str) -> bool:
    return ("." in text or ":" in text) and not _NUMBER.match(text)


def _no_code_names(value, where, depth=0):
    if depth > 20:
        raise RecordingError(f"{where}: nested too deeply")
    if isinstance(value, str):
        if _names_code(value):
            raise RecordingError(f"{where}: {value!r} could name Python code (a '.' or ':' outside a number); a "
                                 f"recording's env settings may not (some envs import what a string names)")
    elif isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str) or _names_code(k):
                raise RecordingError(f"{where}: key {k!r} must be a string without '.' or ':'")
            _no_code_names(v, f"{where}.{k}", depth + 1)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _no_code_names(v, f"{where}[{i}]", depth + 1)
    elif not (value is None or isinstance(value, (bool, int, float))):
        raise RecordingError(f"{where}: not a JSON value")


#: Packages whose import registers envs a recording may name (a table of our code, never read from
#: a file): highway-env's ``highway-v0``, ``highway-fast-v0``, ...
ENV_PACKAGES = ("highway_env",)


def _register_known_packages():
    import importlib

    for name in ENV_PACKAGES:
        try:
            importlib.import_module(name)
        except ImportError:
            pass


def check_env_id(env_id, where="env id", *, hint="register it first") -> str:
    """``env_id`` when it is an env already registered with Gymnasium (after importing the packages of
    `ENV_PACKAGES`), else a `wrappers.recording.RecordingError` (a ValueError) starting with ``where``.

    The ``module:Env`` form is refused: gymnasium would import the module it names. The terminal
    app checks a ``--env`` with this too, so that every session it records replays.

    Example:
        >>> check_env_id("CartPole-v1")
        'CartPole-v1'
        >>> check_env_id("os:Env-v0")
        Traceback (most recent call last):
        ...
        wrappers.recording.RecordingError: env id 'os:Env-v0' names a module to import (module:Env); a recording may only name an env that is already registered
    """
    if not isinstance(env_id, str):
        raise RecordingError(f"{where} must be a string, got {env_id!r}")
    if ":" in env_id:
        raise RecordingError(f"{where} {env_id!r} names a module to import (module:Env); a recording "
                             f"may only name an env that is already registered")
    if env_id not in gym.registry:
        _register_known_packages()
    if env_id not in gym.registry:
        raise RecordingError(f"{where} {env_id!r} is not a registered env ({hint})")
    return env_id


def check_env_kwargs(kwargs, where="env kwargs") -> dict:
    """``kwargs`` (None: ``{}``) when they are plain JSON keyword arguments that name no code, else a
    `wrappers.recording.RecordingError`. Some envs import what a string names (highway-env imports
    whatever comes before a string's last "."), so no string or key may hold a "." or ":" except in
    a number.

    Example:
        >>> check_env_kwargs({"is_slippery": False, "scale": "0.5"})
        {'is_slippery': False, 'scale': '0.5'}
        >>> check_env_kwargs({"config": {"other_vehicles_type": "this.x "}})
        Traceback (most recent call last):
        ...
        wrappers.recording.RecordingError: env kwargs.config.other_vehicles_type: 'this.x ' could name Python code (a '.' or ':' outside a number); a recording's env settings may not (some envs import what a string names)
    """
    if kwargs is None:
        return {}
    if not isinstance(kwargs, dict):
        raise RecordingError(f"{where} must be an object, got {kwargs!r}")
    _no_code_names(kwargs, where)
    return kwargs


def _header_fields(h, at) -> dict:
    """The header fields a replay uses, checked (see the module docstring); RecordingError otherwise."""
    env = h.get("env")
    if env is None:
        env = {}
    if not isinstance(env, dict):
        raise RecordingError(f"{at}: env must be an object {{id, kwargs, max_episode_steps}}, got {env!r}")
    env_id = env.get("id")
    if env_id is not None:
        check_env_id(env_id, f"{at}: env.id", hint="register it, or pass make_env=")
    kwargs = env.get("kwargs")
    if kwargs is not None and not isinstance(kwargs, dict):
        raise RecordingError(f"{at}: env.kwargs must be an object, got {kwargs!r}")
    _no_code_names(kwargs, f"{at}: env.kwargs")
    mes = env.get("max_episode_steps")
    if mes is not None and not (_int(mes) and mes >= 1):
        raise RecordingError(f"{at}: env.max_episode_steps must be an integer >= 1 or null, got {mes!r}")
    learner = h.get("learner")
    if learner is None:  # the defaults of today need not be the session's: no replay can be exact
        raise RecordingError(f"{at}: the header has no learner settings (learner); a replay needs the "
                             f"session's own")
    if not isinstance(learner, dict):
        raise RecordingError(f"{at}: learner must be an object, got {learner!r}")
    mode = h.get("mode")
    if mode is not None and not (isinstance(mode, str) and mode in METHODS):
        raise RecordingError(f"{at}: mode must be one of {tuple(METHODS)}, got {mode!r}")
    initial = h.get("initial_demos")
    if initial is None:
        initial = 0
    if not (_int(initial) and initial >= 0):
        raise RecordingError(f"{at}: initial_demos must be an integer >= 0, got {initial!r}")
    idle = h.get("idle_action")
    if idle is not None and not _int(idle):
        raise RecordingError(f"{at}: idle_action must be an integer or null, got {idle!r}")
    seed = h.get("seed")
    if seed is not None and not (_int(seed) and seed >= 0):
        raise RecordingError(f"{at}: seed must be an integer >= 0 or null, got {seed!r}")
    state = h.get("learner_state")
    if state is not None and not isinstance(state, dict):
        raise RecordingError(f"{at}: learner_state must be an inline object (a saved learner), got "
                             f"{type(state).__name__}; a recording never names a file to open")
    return {"env": env, "learner": learner, "mode": mode, "initial_demos": int(initial), "idle_action": idle,
            "learner_state": state}


def check_recording(path, **replay_options) -> ReplayResult:
    """Replay a whole recording headlessly and compare every frame.

    An error while replaying (e.g. a recorded key the env does not take) stops the check and
    counts as a mismatch at that frame, with the error as ``detail``.

    Args:
        path: the recording.
        **replay_options: passed to `Replay` (``make_env``, env overrides).

    Example:
        See the module docstring.
    """
    replay = Replay(path, **replay_options)
    checked = mismatches = 0
    first = detail = line = None
    drift = 0.0
    it = iter(replay)
    frame_lines = [n for r, n in zip(replay.recording.records, replay.recording.lines) if r.get("type") == "frame"]
    stopped = None
    while True:
        try:
            step = next(it)
        except StopIteration:
            break
        except Exception as e:  # noqa: BLE001 - reported as the check's result
            stopped = f"replay stopped: {e}" if isinstance(e, RecordingError) else \
                f"replay stopped: {type(e).__name__}: {e}"
            if first is None:
                first, detail = checked, stopped
                line = frame_lines[checked] if checked < len(frame_lines) else None
            mismatches += 1
            break
        checked += 1
        if step.matches:
            drift = max(drift, step.drift)
        if not step.matches:
            mismatches += 1
            if first is None:
                first, detail, line = step.index, step.reason, frame_lines[step.index]
    replay.wrapper.close()
    return ReplayResult(checked, mismatches, replay.truncated, first, detail, line, drift,
                        tuple(version_differences(replay.header.get("versions"))), stopped, len(frame_lines))


def replay_to_end(path, **replay_options) -> Replay:
    """Replay a whole recording without comparing its frames, then close its env: the `Replay`, whose
    ``wrapper.learner`` is the learner the session ended with (its demonstrations, undos applied)
    and whose ``recording`` is the file read.

    Example:
        >>> replay = replay_to_end("recordings/sample-cba.jsonl")
        >>> len(replay.wrapper.learner.demonstrations) > 0, replay.frames_replayed
        (True, 300)
    """
    replay = Replay(path, **replay_options)
    try:
        for _ in replay:
            pass
    finally:
        replay.wrapper.close()
    return replay


def resume(path, *, teacher=None, strict=True, **replay_options) -> ConfidenceBasedAutonomy:
    """Replay a recording to its end, then return the live wrapper, appending to the same file.

    The wrapper has the recorded learner (demonstrations, model, autonomy), the env in the state
    of the last frame (its current observation and info are `ConfidenceBasedAutonomy.last_obs` /
    ``last_info``), the recorded ``auto_retrain`` setting back (with a retrain now if one was due
    at the end, as the live session did it), and writes new frames to ``path``
    (`wrappers.recording.RecordingWriter` with ``append=True``). A last line cut off by a crash is
    removed first (it could not be read; leaving it would make it a bad line in the middle).

    Args:
        path: the recording to continue.
        teacher: the teacher for the continued session.
        strict: raise ValueError when a frame does not replay exactly (the continued session would
            not be the recorded one); False continues anyway.
        **replay_options: passed to `Replay` (``render_mode``, ``make_env``, env overrides).

    Example:
        >>> import gymnasium as gym, os, tempfile
        >>> from wrappers import ConfidenceBasedAutonomy, ScriptedTeacher, cartpole_expert
        >>> path = os.path.join(tempfile.mkdtemp(), "c.jsonl")
        >>> env = ConfidenceBasedAutonomy(gym.make("CartPole-v1"), ScriptedTeacher(cartpole_expert), record=path)
        >>> _ = env.reset(seed=1)
        >>> for _ in range(5):
        ...     _ = env.step()
        >>> env.close()
        >>> env = resume(path, teacher=ScriptedTeacher(cartpole_expert))
        >>> len(env.learner.demonstrations)
        5
        >>> _ = env.step(); env.close()
        >>> check_recording(path).frames_checked
        6
    """
    replay = Replay(path, **replay_options)
    lines = [n for r, n in zip(replay.recording.records, replay.recording.lines) if r.get("type") == "frame"]
    try:
        for step in replay:
            if strict and not step.matches:
                raise ReplayMismatch(path, step.index, lines[step.index], step.reason)
    except BaseException:
        replay.wrapper.close()
        raise
    w = replay.wrapper
    w.teacher = teacher
    w.learner.auto_retrain = replay.auto_retrain
    if replay.auto_retrain and w.retrain_due:
        w.learner.retrain()
    w.continue_recording(RecordingWriter(path, append=True), replay.frames_replayed)
    return w

