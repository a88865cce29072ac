"""bench/unseen.py: with the wrapper's discrete features the agent never acts alone on a square it
was never shown; with the paper's distance (familiar_cells=False) it does, and walks into a hole."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("bench_unseen", Path(__file__).parents[2] / "bench" / "unseen.py")
unseen = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(unseen)


def test_the_agent_asks_on_every_square_it_was_not_shown():
    rows = unseen.run(episodes=3)
    assert [r["blind_steps"] for r in rows] == [0, 0, 0]
    assert [r["return"] for r in rows] == [1.0, 1.0, 1.0]
    before = unseen.run(episodes=3, options={"familiar_cells": False})
    assert all(r["blind_steps"] > 0 and r["requests"] == 0 and r["return"] == 0.0 for r in before)


def test_bad_arguments_are_one_line_errors(capsys):
    for argv in (["--episodes", "0"], ["--option", "novalue"], ["--option", "bogus=1"]):
        with pytest.raises(SystemExit) as e:
            unseen.main(argv)
        assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--episodes must be at least 1" in err and "KEY=VALUE" in err and "bogus" in err
