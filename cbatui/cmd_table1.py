"""`cbatui table1` (being built; see the issue tracker)."""

from cbatui.cli import CLIError


def add_arguments(parser):
    pass


def run(args):
    raise CLIError("'cbatui table1' is not built yet")
