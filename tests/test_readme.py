"""The README's Python examples run as they are printed (a newcomer pastes them)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), flags=re.S | re.M)


def test_the_readmes_python_examples_run_in_order():
    blocks = python_blocks()
    assert len(blocks) == 3
    space: dict = {}

    def run(block):
        exec(compile(block, str(README), "exec"), space)  # noqa: S102 - our own README

    run(blocks[0])  # the wrapper on CartPole
    env = space["env"]
    assert len(env.learner.demonstrations) > 0 and env.action_space.contains(space["action"])
    run(blocks[1])  # the learner alone
    assert space["learner"].demonstration_counts()["initial"] == 30
    assert space["action"] == (space["d"].action if space["d"].autonomous else space["teacher"](space["state"]))
    run(blocks[2])  # Algorithm 2's time step
    assert space["loop"].learner.demonstration_counts()["initial"] == 20 and space["loop"].learner.trained_on >= 20
    assert space["step"].source in ("agent", "demonstration")
