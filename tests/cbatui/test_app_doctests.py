"""The examples in the docstrings of the terminal app's modules run."""

import doctest
import importlib

import pytest

MODULES = ["cbatui.app", "cbatui.widgets", "cbatui.session", "cbatui.cmd_replay", "cbatui.scripted"]


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
