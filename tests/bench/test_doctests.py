"""Every docstring example in the benchmark scripts runs (they are scripts, not a package, so
nothing else collects them)."""

from __future__ import annotations

import doctest
import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench"
SCRIPTS = sorted(p.stem for p in BENCH.glob("*.py"))
#: The scripts whose docstrings hold examples (a script that loses them should say so here).
WITH_EXAMPLES = {"calibration", "core", "labels", "perception", "refit", "requests", "tasks", "teaching_summary", "thresholds", "unseen"}


def test_the_scripts_with_examples_are_there():
    assert WITH_EXAMPLES <= set(SCRIPTS)


@pytest.mark.parametrize("name", SCRIPTS)
def test_doctests(name, monkeypatch):
    monkeypatch.chdir(BENCH.parent)  # the examples read recordings/ relative to the repository
    spec = importlib.util.spec_from_file_location(f"bench_doctest_{name}", BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)  # dataclasses look their module up there
    spec.loader.exec_module(module)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest examples failed in bench/{name}.py"
    assert (result.attempted > 0) == (name in WITH_EXAMPLES), \
        f"bench/{name}.py has {result.attempted} examples; WITH_EXAMPLES says otherwise"
