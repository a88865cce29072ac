"""Every docstring example in `wrappers` runs (the README's pytest does not collect doctests);
`wrappers.highway`'s modules are in test_highway_doctests.py."""

import doctest
import importlib
import pkgutil

import pytest

import wrappers

MODULES = ["wrappers", *(f"wrappers.{m.name}" for m in pkgutil.iter_modules(wrappers.__path__) if m.name != "highway")]


def test_every_module_is_listed():
    assert {"wrappers.autonomy", "wrappers.envs", "wrappers.export", "wrappers.recording", "wrappers.replay",
            "wrappers.teachers"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest examples failed in {name}"
