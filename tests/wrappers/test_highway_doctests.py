"""The docstring examples of wrappers.highway run (the README's pytest does not collect doctests)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "wrappers.highway",
    "wrappers.highway.env",
    "wrappers.highway.driver",
    "wrappers.highway.evaluation",
    "wrappers.highway.geometry",
    "wrappers.highway.render",
    "wrappers.highway.traffic",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0
    assert result.failed == 0
