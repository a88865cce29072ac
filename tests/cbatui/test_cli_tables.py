"""The command line keeps its own copies of the library's classifier names, so that `cbatui`
starts without importing numpy (`import cba` takes ~0.3 s); they must not drift apart."""

from cba import CLASSIFIER_NAMES, PAPER_CLASSIFIERS
from cbatui import cmd_experiment, cmd_table1


def test_the_commands_name_the_librarys_classifiers():
    assert cmd_experiment._POLICIES == CLASSIFIER_NAMES
    assert cmd_table1._PAPER_CLASSIFIERS == PAPER_CLASSIFIERS
    assert set(cmd_table1._CLASSIFIERS) == set(CLASSIFIER_NAMES)
