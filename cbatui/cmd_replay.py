"""`cbatui replay FILE`: play a recorded session back; ``--check`` re-runs it headlessly and verifies it.

``--check`` prints one line, ``N frames checked, M mismatches`` (with the first mismatch's frame,
line and reason, ``, floats within X of the recorded ones`` when a float differed within the
replay's tolerance, and ``, truncated at line K`` when the file was cut off mid-line), and exits 0
only when every decision matched; a file made with other versions of cba-teach, numpy,
scikit-learn or Python says so on a line before it. A frame that cannot be replayed (a recorded
key the env does not take) stops the replay and counts as a mismatch, in the player as in
``--check``. A file that is not a recording, has an unknown schema, a corrupted line or a bad
header ends in a one-line error naming the file and the line (exit code 2).
"""

from __future__ import annotations

import shlex

from cbatui.cli import frame_rate, recorded_rate, require_terminal

__all__ = ["add_arguments", "run", "check_line", "versions_line", "player_report"]


def add_arguments(parser):
    parser.add_argument("file", metavar="FILE", help="a recording (JSON Lines) written by cbatui teach")
    parser.add_argument("--check", action="store_true",
                        help="re-run the session headlessly from its header and the teacher's keys, verify every "
                             "decision, print one line and exit 0 only if all match")
    parser.add_argument("--speed", type=frame_rate, default=1.0,
                        help="playback speed, times the recorded frame rate (default 1)")


def check_line(result, path) -> str:
    """The one line ``--check`` prints for a ``wrappers.replay.ReplayResult``.

    Example:
        >>> from types import SimpleNamespace as R
        >>> check_line(R(frames_checked=3, mismatches=0, truncated=False, first_mismatch=None), "x")
        '3 frames checked, 0 mismatches'
    """
    total = getattr(result, "frames_total", None)
    stopped = getattr(result, "stopped", None)
    of = f" of {total}" if stopped and total is not None and total != result.frames_checked else ""
    line = f"{result.frames_checked}{of} frames checked, {result.mismatches} mismatches"
    if result.mismatches and result.first_mismatch is not None:
        where = f"frame {_frame_of(result.first_mismatch)}"
        if getattr(result, "line", None) is not None:
            where += f", line {result.line}"
        detail = getattr(result, "detail", None)
        line += f" (first at {where}" + (f": {' '.join(str(detail).split())}" if detail else "") + ")"
    if stopped and stopped != getattr(result, "detail", None):  # it stopped after the first mismatch
        line += f"; then {' '.join(str(stopped).split())}"
    drift = getattr(result, "max_drift", 0.0)
    if drift:
        line += f", floats within {drift:.1e} of the recorded ones"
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
    n, last = 0, b"\n"
    with open(path, "rb") as f:
        while chunk := f.read(2**20):
            n += chunk.count(b"\n")
            last = chunk[-1:]
    return n + (0 if last == b"\n" else 1)


def versions_line(differences) -> str | None:
    """The line ``--check`` prints first when the file was made with other versions.

    Example:
        >>> versions_line(["numpy 2.3.0 (here 2.4.6)"])
        'made with other versions: numpy 2.3.0 (here 2.4.6); floats may differ in the last digits'
    """
    if not differences:
        return None
    return f"made with other versions: {', '.join(differences)}; floats may differ in the last digits"


def run(args) -> int:
    from wrappers.recording import read_recording

    recording = read_recording(args.file)  # a bad file fails here, before anything heavy starts
    recorded_rate(recording.header.get("fps"), f"{args.file}:1")
    if args.check:
        from wrappers.replay import check_recording

        result = check_recording(args.file)
        first = versions_line(result.version_differences)
        if first:
            print(first)
        print(check_line(result, args.file))
        return 0 if result.mismatches == 0 else 1
    from cbatui.replay_app import ReplayApp
    from wrappers.replay import Replay

    replay = Replay(args.file, render_mode="auto")  # the file's own errors first
    require_terminal("cbatui replay", f" (cbatui replay --check {shlex.quote(str(args.file))} replays it headless)")
    app = ReplayApp(replay, speed=args.speed)
    app.run()
    lines, code = player_report(app)
    print("\n".join(lines))
    return code


def player_report(app) -> tuple[list[str], int]:
    """What ``cbatui replay FILE`` prints after the player closes, and its exit code: 0 only when
    every frame shown matched and none failed to replay (the same verdict as ``--check``)."""
    from cba.saved import version_differences

    lines = []
    first = versions_line(version_differences(app.header.get("versions")))
    if first:
        lines.append(f"cbatui: {first}")
    if app.error is not None:
        lines.append(f"cbatui: replay stopped after {app.frames} frames: {app.error}")
    lines.append(f"cbatui: replayed {app.frames} frames, {app.mismatches} mismatches")
    return lines, 0 if app.mismatches == 0 else 1
