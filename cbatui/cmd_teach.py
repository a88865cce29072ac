"""`cbatui teach` (the default command): teach the agent on the ASCII highway by keyboard.

Every session is recorded (``recordings/<date>-<mode>.jsonl`` unless ``--record PATH``);
``--resume FILE`` continues a recorded session where it stopped, appending to the same file.
Textual and the wrappers are imported only when the command runs.
"""

from __future__ import annotations

import sys
from pathlib import Path

from cbatui.cli import CLIError, count, finite_float, positive_float, unit_interval

__all__ = ["add_arguments", "run", "build_app", "MODES"]

MODES = ("tg", "ce_s", "ce_m", "cd", "cba")


def add_arguments(parser):
    parser.add_argument("--mode", choices=MODES, default="cba",
                        help="demonstration selection (section 6.2): tg, ce_s, ce_m, cd or cba (default)")
    parser.add_argument("--fps", type=positive_float, default=None,
                        help="frames per second (default 5, 2 for cd); the f key switches between 5 and 2")
    parser.add_argument("--init-demos", type=count, default=300, metavar="N",
                        help="non-interactive start: you drive and each frame is a demonstration, N of "
                             "them (default 300, about 60 s at 5 fps; 0 skips it)")
    parser.add_argument("--threshold", type=finite_float, default=None,
                        help="the single fixed confidence threshold of ce_s (default 0.9): in [0, 1] for gmm and "
                             "random-forest (a probability), >= 0 for the SVMs (a margin)")
    parser.add_argument("--policy", default="gmm", help="the classifier (default gmm)")
    parser.add_argument("--autonomy", type=unit_interval, default=0.5,
                        help="initial autonomy knob, 0 (always ask) .. 0.5 (as learned) .. 1 (never ask)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the learner and the traffic (default 0)")
    parser.add_argument("--record", metavar="PATH", default=None,
                        help="where to write the recording (default recordings/<date>-<mode>.jsonl)")
    parser.add_argument("--resume", metavar="FILE", default=None,
                        help="continue a recorded session where it stopped (appends to FILE; the "
                             "method, seed and learner come from its header)")
    parser.add_argument("--allow-mismatch", action="store_true",
                        help="with --resume: continue even when the recording does not replay exactly (made "
                             "with other versions, say); the continued session then differs from the recorded one")
    parser.add_argument("--init-from", metavar="RECORDING", default=None,
                        help="start from the demonstrations of a recording (any version's) instead of the "
                             "non-interactive start")
    parser.add_argument("--eval-steps", type=count, default=1000, metavar="N",
                        help="timesteps of the evaluation segment run by the e key (default 1000)")


def build_app(args, *, ticking=True):
    """The `TeachApp` for parsed ``args`` (a new session, or the resumed one), and where it records."""
    if args.resume is not None and args.record is not None:
        raise CLIError("--resume appends to the recording it continues; --record cannot be combined with it")
    from cbatui.app import TeachApp
    from cbatui.session import default_record_path, history_from_recording, make_session
    from wrappers.highway import evaluate

    allow_mismatch = getattr(args, "allow_mismatch", False)
    if getattr(args, "init_from", None) is not None and args.resume is not None:
        raise CLIError("--init-from starts a new session; --resume continues one: give one of them")
    if allow_mismatch and args.resume is None:
        raise CLIError("--allow-mismatch applies to --resume FILE only")
    if args.resume is not None:
        from wrappers.replay import ReplayMismatch, resume

        history = history_from_recording(args.resume)
        try:
            wrapper = resume(args.resume, render_mode="ansi", strict=not allow_mismatch)
        except ReplayMismatch as e:
            raise CLIError(f"{e.path}:{e.line}: frame {e.index} does not replay as recorded ({e.reason}); "
                           f"add --allow-mismatch to continue anyway") from None
        obs, info = wrapper.last_obs, wrapper.last_info
        wrapper.learner.auto_retrain = False  # the app retrains in its worker thread, never on the UI thread
        fps = args.fps if args.fps is not None else wrapper.record_header.get("fps")
        if fps is not None and (isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps < 1e6):
            wrapper.close()
            raise CLIError(f"{args.resume}:1: fps must be a positive number, got {fps!r}")
        app = TeachApp(wrapper, fps=fps, obs=obs, info=info, ticking=ticking, evaluate=evaluate,
                       evaluate_steps=args.eval_steps, history=history)
        return app, args.resume
    where = args.record or default_record_path(args.mode)
    init_from = getattr(args, "init_from", None)
    demos = None
    if init_from is not None:
        from wrappers.export import recording_demonstrations

        demos = recording_demonstrations(init_from)
        if not len(demos.actions):
            raise CLIError(f"{init_from}: the recording holds no demonstrations to start from")
    wrapper = make_session(mode=args.mode, seed=args.seed, init_demos=0 if demos is not None else args.init_demos,
                           threshold=args.threshold, policy=args.policy, autonomy=args.autonomy, fps=args.fps,
                           record=where, made_by="cbatui teach: a person at the keyboard",
                           header=None if init_from is None else {"init_from": str(init_from)})
    if demos is not None:
        try:
            wrapper.learner.fit(demos.states, demos.actions, source=demos.sources)
        except ValueError as e:
            wrapper.close()
            raise CLIError(f"{init_from}: its demonstrations do not fit this session: {e}") from None
    app = TeachApp(wrapper, fps=args.fps, seed=args.seed, ticking=ticking, evaluate=evaluate,
                   evaluate_steps=args.eval_steps)
    return app, where


def run(args) -> int:
    app, where = build_app(args)
    app.run()
    where = Path(where).resolve()
    if app.write_error is not None:
        print(f"cbatui: error: {app.write_error}; stopped at frame {app.frame}", file=sys.stderr)
        return 1
    print(f"cbatui: {app.frame} frames; recording in {where}")
    return 0
