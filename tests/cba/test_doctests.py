"""Every docstring example in `cba` runs (the same as ``pytest --doctest-modules cba``)."""

import doctest
import importlib
import pkgutil

import pytest

import cba

MODULES = ["cba", *(f"cba.{m.name}" for m in pkgutil.iter_modules(cba.__path__))]


def test_every_module_is_listed():
    assert {"cba.classifiers", "cba.learner", "cba.thresholds", "cba.records", "cba.methods"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest examples failed in {name}"
    assert result.attempted > 0, f"{name} has no docstring examples"
