"""`cbatui teach` (the default command): teach the agent by keyboard on the ASCII highway, or on any
registered Gymnasium env with a Discrete action space (``--env CartPole-v1``).

Every session is recorded (``recordings/<date>-<mode>.jsonl`` unless ``--record PATH``);
``--resume FILE`` continues a recorded session where it stopped, appending to the same file.
Textual and the wrappers are imported only when the command runs.
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
from pathlib import Path

from cbatui.cli import (POLICIES, CLIError, count, finite_float, frame_rate, positive_count, recorded_rate,
                        require_terminal, unit_interval)

__all__ = ["add_arguments", "run", "build_app", "MODES", "HIGHWAY_INIT_DEMOS", "json_object"]

MODES = ("tg", "ce_s", "ce_m", "cd", "cba")
#: The highway's non-interactive start (``--init-demos`` default; other envs start with none: the
#: agent asks from the first step, and the env waits for each answer).
HIGHWAY_INIT_DEMOS = 300


def json_object(text):
    """argparse type: a JSON object (``--env-kwargs``)."""
    try:
        value = json.loads(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"expected a JSON object such as '{{\"is_slippery\": false}}', got {text!r} "
                                         f"({e})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object such as '{{\"is_slippery\": false}}', got {text!r}")
    return value


def add_arguments(parser):
    parser.add_argument("--env", metavar="ID", default=None,
                        help="a registered Gymnasium env with a Discrete action space, e.g. CartPole-v1, "
                             "FrozenLake-v1, Taxi-v4 (default: the paper's highway, cba/PaperHighway-v0)")
    parser.add_argument("--env-kwargs", metavar="JSON", type=json_object, default=None,
                        help="keyword arguments of the env as a JSON object, e.g. '{\"is_slippery\": false}'")
    # `wrappers.HIGHWAY_FEATURES`, spelled out: the command line is built before anything is imported
    parser.add_argument("--features", default=None, choices=("nearest", "ahead"),
                        help="the highway's distance features: ahead (the nearest car not wholly behind the agent; "
                             "the app's default) or nearest (the paper's: the car nearest by absolute distance, "
                             "ahead or behind; the same as --env-kwargs '{\"features\": \"nearest\"}')")
    parser.add_argument("--keys", metavar="MAP", default=None,
                        help="which key teaches which action, e.g. left=0,right=1 or a=0,d=1,space=2 (an action "
                             "by number or name; default: arrows for actions named left/right/up/down, else "
                             "digits; with space taken, p pauses)")
    parser.add_argument("--mode", choices=MODES, default="cba",
                        help="demonstration selection (section 6.2): tg, ce_s, ce_m, cd or cba (default)")
    parser.add_argument("--fps", type=frame_rate, default=None,
                        help="frames per second (default 5, 2 for cd); the f key switches between 5 and 2")
    parser.add_argument("--init-demos", type=count, default=None, metavar="N",
                        help="non-interactive start: you drive and each frame is a demonstration, N of them "
                             f"(highway default {HIGHWAY_INIT_DEMOS}, about 60 s at 5 fps; other envs 0: the agent "
                             "asks from the start and waits for each answer)")
    parser.add_argument("--threshold", type=finite_float, default=None,
                        help="the single fixed confidence threshold of ce_s (default 0.9): in [0, 1] for gmm and "
                             "the forests (a probability), >= 0 for the SVMs (a margin)")
    parser.add_argument("--policy", default=None, choices=POLICIES,
                        help="the classifier (default: on the highway extra-trees-hybrid-balanced, the app's; "
                             "elsewhere extra-trees, the library's; gmm is the paper's; "
                             "extra-trees-balanced: the same trees, each drawing every action alike; extra-trees-all: "
                             "the same trees, each grown on every demonstration; extra-trees-hybrid: the action of "
                             "those, the confidence out of bag; extra-trees-hybrid-balanced: the action of the "
                             "balanced trees, the confidence out of bag)")
    parser.add_argument("--retrain-every", type=positive_count, default=None, metavar="N",
                        help="retrain after every N new demonstrations (default 10, the library's; 1 retrains after "
                             "every one, as Algorithm 2 does)")
    parser.add_argument("--autonomy", type=unit_interval, default=0.5,
                        help="initial autonomy knob, 0 (always ask) .. 0.5 (as learned) .. 1 (never ask)")
    parser.add_argument("--view", choices=("sensed", "road"), default=None,
                        help="the highway's view: sensed (what the agent senses: its nearest car ahead in each "
                             "lane, ahead or behind with --features nearest, noise included; the default) "
                             "or road (every car as it is); the v key switches")
    parser.add_argument("--seed", type=int, default=0, help="seed of the learner and of the env's first reset (the highway's traffic; default 0)")
    parser.add_argument("--record", metavar="PATH", default=None,
                        help="where to write the recording (default recordings/<date>-<mode>.jsonl, with --env "
                             "recordings/<date>-<env>-<mode>.jsonl)")
    parser.add_argument("--resume", metavar="FILE", default=None,
                        help="continue a recorded session where it stopped (appends to FILE; the "
                             "method, seed and learner come from its header)")
    parser.add_argument("--allow-mismatch", action="store_true",
                        help="with --resume: continue even when the recording does not replay exactly (made "
                             "with other versions, say); the continued session then differs from the recorded one")
    parser.add_argument("--init-from", metavar="RECORDING", default=None,
                        help="start from the demonstrations of a recording (any version's) instead of the "
                             "non-interactive start; a highway recording's features unless --features is given")
    parser.add_argument("--eval-steps", type=positive_count, default=1000, metavar="N",
                        help="timesteps of each evaluation segment run by the e key (default 1000); other envs: "
                             "the most steps per evaluation episode")
    parser.add_argument("--eval-segments", type=positive_count, default=None, metavar="N",
                        help="the highway: how many fixed road segments the e key drives the policy and the "
                             "teacher (FeatureDriver) on, shown as mean and 95%% interval (default 10: about 4 s for "
                             "the policy and 4 s for the teacher on a 2-core machine, in a worker)")
    parser.add_argument("--eval-episodes", type=positive_count, default=None, metavar="N",
                        help="other envs than the highway: seeded episodes the e key runs the policy alone on "
                             "(default 10)")


def _evaluator(env_id, env_kwargs, episodes=None, segments=None):
    """What ``e`` runs: ``(evaluate, evaluate_batch)``, the highway's set of segments
    (`wrappers.highway.evaluate_segments`, also in step for the learned policy), or the policy alone
    on seeded episodes (no batched form). ``segments`` is the highway's and ``episodes`` any other
    env's (10 when None); giving the other one is an error, as it would not be used."""
    from wrappers import ENV_ID

    if env_id is None or env_id == ENV_ID:
        from functools import partial

        from wrappers.highway import evaluate_segments

        if episodes is not None:
            raise CLIError("--eval-episodes is for other envs; the highway is judged on --eval-segments")
        segments = 10 if segments is None else segments
        config = dict(env_kwargs or {}) or None  # the session's road settings (features, noise, ...)
        return (partial(evaluate_segments, segments=segments, config=config),
                partial(evaluate_segments, segments=segments, config=config, batched=True))
    if segments is not None:
        raise CLIError(f"--eval-segments is for the highway; {env_id} is judged on --eval-episodes")
    episodes = 10 if episodes is None else episodes
    from functools import partial

    from wrappers.envs import evaluate_episodes

    return partial(evaluate_episodes, env_id, env_kwargs=dict(env_kwargs or {}), episodes=episodes), None


def _reference(env_id):
    """The policy ``e`` shows beside the learned one: the highway's teacher (`wrappers.highway.FeatureDriver`,
    the experiment's), else none."""
    from wrappers import ENV_ID

    if env_id is None or env_id == ENV_ID:
        from wrappers.highway import FeatureDriver

        return FeatureDriver()
    return None


def build_app(args, *, ticking=True, before_start=None):
    """The `TeachApp` for parsed ``args`` (a new session, or the resumed one), and where it records.

    ``before_start(path, resumed)``, if given, is called before anything is written: before the
    session's recording at ``path`` (or its folder) is made, or before a resumed one is replayed
    (and its cut-off last line, if any, dropped)."""
    for flag, value in (("--record", args.record), ("--resume", args.resume)):
        if value is not None and not str(value).strip():
            raise CLIError(f"{flag} needs a file name, got an empty one")
    if args.resume is not None and args.record is not None:
        raise CLIError("--resume appends to the recording it continues; --record cannot be combined with it")
    env_id, env_kwargs = getattr(args, "env", None), getattr(args, "env_kwargs", None)
    keys_text, episodes = getattr(args, "keys", None), getattr(args, "eval_episodes", None)
    segments = getattr(args, "eval_segments", None)
    features = getattr(args, "features", None)
    if args.resume is not None and (env_id is not None or env_kwargs is not None or features is not None):
        raise CLIError("--resume continues the recording's own env; --env, --env-kwargs and --features cannot be "
                       "combined with it")
    from cbatui.app import VIEWS, TeachApp
    from cbatui.session import default_record_path, highway_kwargs, history_from_recording, make_session, session_keys
    from wrappers import ENV_ID

    if getattr(args, "view", None) is not None and env_id not in (None, ENV_ID):
        raise CLIError(f"--view is the highway's; {env_id} shows its own view")
    if features is not None:
        if env_id not in (None, ENV_ID):
            raise CLIError(f"--features is the highway's setting; {env_id} has no such option")
        if env_kwargs is not None and "features" in env_kwargs:
            raise CLIError("--features and --env-kwargs both set the features; give one of them")
        env_kwargs = {**(env_kwargs or {}), "features": features}

    if args.resume is not None:
        given = [flag for flag, value, default in (
            ("--mode", args.mode, "cba"), ("--policy", args.policy, None), ("--seed", args.seed, 0),
            ("--init-demos", args.init_demos, None), ("--threshold", args.threshold, None),
            ("--retrain-every", getattr(args, "retrain_every", None), None),
            ("--autonomy", args.autonomy, 0.5)) if value != default]
        if given:
            raise CLIError(f"--resume continues the recording's own settings; {', '.join(given)} cannot be combined "
                           f"with it")
    allow_mismatch = getattr(args, "allow_mismatch", False)
    if getattr(args, "init_from", None) is not None and args.resume is not None:
        raise CLIError("--init-from starts a new session; --resume continues one: give one of them")
    if allow_mismatch and args.resume is None:
        raise CLIError("--allow-mismatch applies to --resume FILE only")
    if args.resume is not None:
        from wrappers.replay import ReplayMismatch, resume

        history = history_from_recording(args.resume)
        _check_resumable(args, history)  # what the file says, before the replay that may cut its last line
        if before_start is not None:
            before_start(args.resume, True)
        try:
            wrapper = resume(args.resume, render_mode="auto", strict=not allow_mismatch)
        except ReplayMismatch as e:
            raise CLIError(f"{e.path}:{e.line}: frame {e.index} does not replay as recorded ({e.reason}); "
                           f"add --allow-mismatch to continue anyway") from None
        obs, info = wrapper.last_obs, wrapper.last_info
        wrapper.learner.auto_retrain = False  # the app retrains in its worker thread, never on the UI thread
        try:  # where the session stood when it stopped: the last frame rate and knob, also if set after the last frame
            if args.fps is not None:
                fps = args.fps
            elif history["fps"] is not None:
                fps = recorded_rate(history["fps"], f"{args.resume}: the last fps event")
            else:
                fps = recorded_rate(wrapper.record_header.get("fps"), f"{args.resume}:1")
            view = getattr(args, "view", None)
            if view is None:
                view = history["view"] if history["view"] is not None else "road"  # no event: the road it had
            knob = history["autonomy"]
            if knob is not None:
                wrapper.learner.autonomy = float(knob)
        except CLIError:
            wrapper.close()
            raise
        header = wrapper.record_header
        recorded_keys = header.get("keys")
        try:
            if keys_text is None and recorded_keys is not None and not isinstance(recorded_keys, str):
                raise ValueError(f"{args.resume}:1: keys must be a string KEY=ACTION,..., got {recorded_keys!r}")
            keys = session_keys(wrapper, keys_text if keys_text is not None else recorded_keys,
                                every_action=keys_text is not None,
                                where="--keys" if keys_text is not None else f"{args.resume}:1: keys")
            env = header.get("env") or {}
            evaluate, evaluate_batch = _evaluator(env.get("id"), env.get("kwargs"), episodes, segments)
            reference = _reference(env.get("id"))
        except BaseException:
            wrapper.close()
            raise
        app = TeachApp(wrapper, fps=fps, obs=obs, info=info, ticking=ticking, evaluate=evaluate,
                       evaluate_steps=args.eval_steps, history=history, keys=keys, reference=reference,
                       reference_name="teacher (FeatureDriver)", evaluate_batch=evaluate_batch, view=view)
        return app, args.resume
    where = args.record or default_record_path(args.mode if env_id is None else
                                               f"{re.sub(r'[^A-Za-z0-9_.-]+', '-', env_id)}-{args.mode}")
    if args.record is not None and Path(where).is_file() and Path(where).stat().st_size > 0:
        raise CLIError(f"{where} already exists; choose another --record path, or continue that session: "
                       f"cbatui teach --resume {where}")
    init_from = getattr(args, "init_from", None)
    demos = None
    if init_from is not None and args.init_demos is not None:
        raise CLIError("--init-from starts from the recording's demonstrations instead of an initial phase; "
                       "--init-demos cannot be combined with it")
    highway = env_id is None or env_id == ENV_ID
    if init_from is not None:
        from wrappers.export import recording_demonstrations
        from wrappers.recording import read_recording

        demos = recording_demonstrations(init_from)
        if not len(demos.actions):
            raise CLIError(f"{init_from}: the recording holds no demonstrations to start from")
        recorded = read_recording(init_from).header.get("env")
        if isinstance(recorded, dict):
            theirs = (recorded.get("id") or ENV_ID, dict(recorded.get("kwargs") or {}))
            if theirs[0] == ENV_ID:  # a highway recording without features had the env's own
                theirs[1].setdefault("features", "nearest")
                if highway and "features" not in (env_kwargs or {}):  # none given: the recording's
                    env_kwargs = {**(env_kwargs or {}), "features": theirs[1]["features"]}
            ours = (env_id or ENV_ID, highway_kwargs(env_kwargs) if highway else dict(env_kwargs or {}))
            if theirs != ours:
                raise CLIError(f"{init_from}: its demonstrations were recorded on {theirs[0]} with "
                               f"{json.dumps(theirs[1])}, this session is {ours[0]} with {json.dumps(ours[1])}: "
                               f"give the same --env, --env-kwargs and --features")

    if highway:  # the app's features where none are given, for the session and for `e`
        env_kwargs = highway_kwargs(env_kwargs)
    init_demos = args.init_demos if args.init_demos is not None else (HIGHWAY_INIT_DEMOS if highway else 0)
    evaluate, evaluate_batch = _evaluator(env_id, env_kwargs, episodes, segments)
    reference = _reference(env_id)
    if before_start is not None:
        before_start(where, False)
    wrapper = make_session(mode=args.mode, seed=args.seed, init_demos=0 if demos is not None else init_demos,
                           threshold=args.threshold, policy=args.policy, autonomy=args.autonomy, fps=args.fps,
                           record=where, made_by="cbatui teach: a person at the keyboard",
                           header=None if init_from is None else {"init_from": str(init_from)},
                           env_id=env_id, env_kwargs=env_kwargs, keys=keys_text,
                           **({} if getattr(args, "retrain_every", None) is None else
                              {"retrain_every": args.retrain_every}))
    if demos is not None:
        try:
            wrapper.learner.fit(demos.states, demos.actions, source=demos.sources)
        except ValueError as e:
            wrapper.close()
            raise CLIError(f"{init_from}: its demonstrations do not fit this session: {e}") from None
    keys = session_keys(wrapper, wrapper.record_header["keys"])
    try:  # the first reset starts the recording: a path another session took a moment ago is a line now
        obs, info = wrapper.reset(seed=args.seed)
    except BaseException:
        wrapper.close()
        raise
    app = TeachApp(wrapper, fps=args.fps, seed=args.seed, obs=obs, info=info, ticking=ticking, evaluate=evaluate,
                   evaluate_steps=args.eval_steps, keys=keys, reference=reference,
                   reference_name="teacher (FeatureDriver)", evaluate_batch=evaluate_batch,
                   view=getattr(args, "view", None))
    return app, where


def _check_resumable(args, history) -> None:
    """The recording's header as a replay checks it (the env made, the learner's policy from our
    table), --view against its env, and the last view and knob it recorded, without replaying a
    frame or touching the file."""
    from cbatui.app import VIEWS
    from wrappers import ENV_ID
    from wrappers.replay import Replay

    replay = Replay(args.resume)
    try:
        recorded_env = (replay.header.get("env") or {}).get("id")
        header_fps = replay.header.get("fps")
    finally:
        replay.wrapper.close()
    if args.fps is None:
        if history["fps"] is not None:
            recorded_rate(history["fps"], f"{args.resume}: the last fps event")
        else:
            recorded_rate(header_fps, f"{args.resume}:1")
    if getattr(args, "view", None) is not None and recorded_env not in (None, ENV_ID):
        raise CLIError(f"--view is the highway's; {args.resume} is a session of {recorded_env}, "
                       f"which shows its own view")
    if getattr(args, "view", None) is None and history["view"] is not None and history["view"] not in VIEWS:
        raise CLIError(f"{args.resume}: the last view must be one of {', '.join(VIEWS)}, got {history['view']!r}")
    knob = history["autonomy"]
    if knob is not None and (isinstance(knob, bool) or not isinstance(knob, (int, float)) or not 0.0 <= knob <= 1.0):
        raise CLIError(f"{args.resume}: the last autonomy must be a number in [0, 1], got {knob!r}")


def run(args) -> int:
    made = {"file": False, "folders": []}  # what this session makes, and may take away again

    def before_start(path, resumed):
        if resumed:  # the replay that resumes it may cut the file's last line: not without a terminal
            require_terminal("cbatui teach", " (bench/teaching.py teaches headless)")
        path = Path(path).resolve()
        made["file"] = not path.exists()
        made["folders"] = [d for d in path.parents if not d.exists()]  # the deepest first

    app, where = build_app(args, before_start=before_start)
    where = Path(where).resolve()
    try:  # after the arguments' own errors (checked when the session is made), before anything is drawn
        require_terminal("cbatui teach", " (bench/teaching.py teaches headless)")
    except CLIError:
        app.close_session()
        _discard_empty(args, where, made)
        raise
    app.run()
    if app.write_error is not None:
        print(f"cbatui: error: {app.write_error}; stopped at frame {app.frame}", file=sys.stderr)
        return 1
    if app.frame == 0 and _discard_empty(args, where, made):  # quit on the start card
        print("cbatui: quit before the first frame; nothing recorded")
        return 0
    arg = shlex.quote(str(where))
    print(f"cbatui: {app.frame} frame{'s' * (app.frame != 1)}; recording in {where}\n"
          f"replay it (--check re-runs it headless): cbatui replay {arg}\n"
          f"go on teaching: cbatui teach --resume {arg}")
    return 0


def _discard_empty(args, where, made) -> bool:
    """Delete a new session's recording that holds no frame, if this session made the file (and the
    folders it made for it, while they are empty); whether it did. A resumed recording, or a file
    that was there before, is never touched."""
    if args.resume is not None or not made["file"] or not _holds_no_frame(where):
        return False
    where.unlink()
    for folder in made["folders"]:
        try:
            folder.rmdir()
        except OSError:
            break
    return True


def _holds_no_frame(path) -> bool:
    """Whether the recording at ``path`` has no frame record (only its header and resets)."""
    from wrappers.recording import RecordingError, read_recording

    try:
        return not any(r.get("type") == "frame" for r in read_recording(path).records)
    except (OSError, RecordingError, ValueError):
        return False
