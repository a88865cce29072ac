"""The ``cbatui`` command line: ``teach`` (the default), ``replay``, ``experiment``, ``table1``, ``export``.

Each subcommand lives in its own module with ``add_arguments(parser)`` and ``run(args) -> int``;
modules are imported only when their subcommand runs, so ``cbatui --help`` stays quick. Bad
input ends in a one-line ``cbatui: error: ...`` message and a non-zero exit code, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys

__all__ = ["main", "SUBCOMMANDS", "CLIError", "require_terminal", "positive_float", "finite_float", "count", "positive_count",
           "unit_interval", "frame_rate", "recorded_rate", "MAX_RATE"]

#: subcommand -> (module, one-line help)
SUBCOMMANDS = {
    "teach": ("cbatui.cmd_teach", "teach the agent by keyboard on the highway, or on any discrete Gymnasium env "
                                  "with --env (the default)"),
    "replay": ("cbatui.cmd_replay", "play a recorded session back, or --check it headlessly"),
    "experiment": ("cbatui.cmd_experiment", "reproduce the paper's experiment with a scripted teacher"),
    "table1": ("cbatui.cmd_table1", "reproduce section 4's classifier comparison (Table 1, Figures 3 and 5)"),
    "export": ("cbatui.cmd_export", "write recordings as a Minari dataset (HDF5)"),
}


class CLIError(Exception):
    """A user error: printed as one line, exit code 2."""


def require_terminal(command, hint="", streams=None) -> None:
    """A one-line `CLIError` unless standard input and output are a terminal: a Textual app run
    without one neither draws nor reads keys, and would run on unseen (``hint``: what to do instead)."""
    streams = (sys.stdin, sys.stdout) if streams is None else streams
    if not all(getattr(stream, "isatty", lambda: False)() for stream in streams):
        raise CLIError(f"{command} needs a terminal: its input or output is not one{hint}")


def _number(text, kind, ok, expected):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if not ok(value):
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return value


def positive_float(text):
    """argparse type: a finite number > 0."""
    return _number(text, float, lambda v: v > 0 and math.isfinite(v), "a positive number")


#: The largest frame rate (and replay speed) the app takes: its timers need an interval it can schedule.
MAX_RATE = 1000.0


def frame_rate(text):
    """argparse type: a number in (0, MAX_RATE] (frames per second, or a replay's speed)."""
    return _number(text, float, lambda v: 0 < v <= MAX_RATE, f"a number in (0, {MAX_RATE:g}]")


def recorded_rate(fps, where):
    """A recording header's ``fps`` (None: not recorded), checked: a one-line CLIError naming ``where``."""
    if fps is not None and (isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps <= MAX_RATE):
        raise CLIError(f"{where}: fps must be a number in (0, {MAX_RATE:g}], got {fps!r}")
    return fps


def positive_count(text):
    """argparse type: an integer >= 1."""
    return _number(text, int, lambda v: v >= 1, "an integer >= 1")


def finite_float(text):
    """argparse type: a finite number."""
    return _number(text, float, math.isfinite, "a finite number")


#: The built-in classifiers' names (`cba.CLASSIFIER_NAMES`), spelled out so that building the
#: parser does not import numpy; a test keeps the two equal.
POLICIES = ("gmm", "random-forest", "extra-trees", "extra-trees-balanced", "extra-trees-all", "extra-trees-hybrid",
            "extra-trees-hybrid-balanced", "svm-quadratic", "svm-rbf")


def count(text):
    """argparse type: an integer >= 0."""
    return _number(text, int, lambda v: v >= 0, "an integer >= 0")


def unit_interval(text):
    """argparse type: a number in [0, 1]."""
    return _number(text, float, lambda v: 0.0 <= v <= 1.0, "a number in [0, 1]")


def _one_line(error) -> str:
    if isinstance(error, OSError) and error.filename is not None and error.strerror:
        return f"{error.filename}: {error.strerror}"
    return " ".join(str(error).split())


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage block): what was wrong, and where the options are."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def unknown(self, extra):
        """The error for arguments this (sub)command does not take, naming a close option if there is one."""
        import difflib

        options = [o for a in self._actions for o in a.option_strings]
        near = [m for x in extra if x.startswith("--")
                for m in difflib.get_close_matches(x.split("=")[0], options, n=1)]
        hint = f"; did you mean {', '.join(near)}?" if near else ""
        self.error(f"unrecognized arguments: {' '.join(extra)}{hint}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="cbatui", description="Confidence-Based Autonomy: teach an agent by keyboard; it asks when unsure.")
    parser.add_argument("--version", action="version", version=f"cbatui (cba-teach) {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="{" + ",".join(SUBCOMMANDS) + "}")
    parser.commands = {}
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        _load(module).add_arguments(p)
        parser.commands[name] = p
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("cba-teach")
    except PackageNotFoundError:  # run from a checkout that is not installed
        return "unknown"


def _load(module):
    return importlib.import_module(module)


def main(argv=None) -> int:
    # pygame (an env's rgb_array frames) would otherwise take SIGINT and SIGTERM for SDL's event
    # queue, which nothing reads: a terminal app drawing CartPole then ignored kill and timeout
    os.environ.setdefault("SDL_NO_SIGNAL_HANDLERS", "1")
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--version")):
        argv = ["teach", *argv]
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:
        (parser.commands.get(args.command) or parser).unknown(extra)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(_load(args._module).run(args) or 0)
    except (CLIError, ValueError, TypeError, OSError) as e:
        print(f"cbatui: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cbatui: interrupted{'' if args.command is None else ' (' + args.command + ')'}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
