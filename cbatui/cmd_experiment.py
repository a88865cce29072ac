"""`cbatui experiment` (being built; see the issue tracker)."""

from cbatui.cli import CLIError


def add_arguments(parser):
    pass


def run(args):
    raise CLIError("'cbatui experiment' is not built yet")
