"""`cbatui replay FILE`: play a recorded session back; ``--check`` re-runs it headlessly and verifies it.

``--check`` prints one line, ``N frames checked, M mismatches`` (with ``, truncated at line K``
when the file was cut off mid-line), and exits 0 only when every decision matched. A file that
is not a recording, has an unknown schema or a corrupted line ends in a one-line error naming
the file and the line (exit code 2).
"""

from __future__ import annotations

from cbatui.cli import positive_float

__all__ = ["add_arguments", "run", "check_line"]


def add_arguments(parser):
    parser.add_argument("file", metavar="FILE", help="a recording (JSON Lines) written by cbatui teach")
    parser.add_argument("--check", action="store_true",
                        help="re-run the session headlessly from its header and the teacher's keys, verify every "
                             "decision, print one line and exit 0 only if all match")
    parser.add_argument("--speed", type=positive_float, default=1.0,
                        help="playback speed, times the recorded frame rate (default 1)")


def check_line(result, path) -> str:
    """The one line ``--check`` prints for a ``wrappers.replay.ReplayResult``.

    Example:
        >>> from types import SimpleNamespace as R
        >>> check_line(R(frames_checked=3, mismatches=0, truncated=False, first_mismatch=None), "x")
        '3 frames checked, 0 mismatches'
    """
    line = f"{result.frames_checked} frames checked, {result.mismatches} mismatches"
    if result.mismatches and result.first_mismatch is not None:
        line += f" (first at frame {_frame_of(result.first_mismatch)})"
    truncated = result.truncated
    if truncated:
        k = truncated if isinstance(truncated, int) and not isinstance(truncated, bool) else _last_line(path)
        line += f", truncated at line {k}"
    return line


def _frame_of(mismatch):
    if isinstance(mismatch, int):
        return mismatch
    for name in ("frame", "index"):
        value = mismatch.get(name) if isinstance(mismatch, dict) else getattr(mismatch, name, None)
        if value is not None:
            return value
    return mismatch


def _last_line(path) -> int:
    """The number of the (cut-off) last line of a file."""
    with open(path, "rb") as f:
        data = f.read()
    return data.count(b"\n") + (0 if data.endswith(b"\n") else 1)


def run(args) -> int:
    from cba.recording import read_recording

    read_recording(args.file)  # a bad file fails here, before anything heavy starts
    if args.check:
        from wrappers.replay import check_recording

        result = check_recording(args.file)
        print(check_line(result, args.file))
        return 0 if result.mismatches == 0 else 1
    from cbatui.replay_app import ReplayApp
    from wrappers.replay import Replay

    app = ReplayApp(Replay(args.file, render_mode="ansi"), speed=args.speed)
    app.run()
    print(f"cbatui: replayed {app.frames} frames, {app.mismatches} mismatches")
    return 0 if app.mismatches == 0 else 1
