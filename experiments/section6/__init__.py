"""The paper's experiment (section 6) run headlessly, with simulated teachers built on the scripted driver.

- `ExperimentConfig`: the protocol's numbers (300 initial demonstrations, retrain every 10,
  evaluate every 100 for 1000 timesteps, stopping rules, caps, the CE_S sweep).
- `run_method` (one method and seed), `run_teacher` (the teacher bar), `run_experiment` (every
  method and seed, in parallel processes), `summarize` / `format_summary`.
- `Judge` and the simulated teachers (`experiments.section6.teachers`), the same judgement for
  every method.
- `Domain`: the paper's highway, or the tiny `toy` road the unit tests use.
- `experiments.section6.figures`: Figure 8 and Figure 9 (matplotlib, imported only there).

Example:
    >>> from experiments.section6 import Domain, ExperimentConfig, run_experiment
    >>> cfg = ExperimentConfig(initial_demos=40, eval_every=20, eval_steps=50, max_demos=70, max_steps=200)
    >>> result = run_experiment(["ce_m", "cd"], [0], cfg, domain=Domain("toy"), workers=1)
    >>> sorted(result["summary"]["methods"])
    ['cd', 'ce_m']
"""

from .domain import DOMAINS, DRIVERS, Domain
from .protocol import BASELINES, METHOD_NAMES, PAPER_METHODS, PAPER_RESULTS, ExperimentConfig, parse_methods, parse_seeds
from .runner import SCHEMA, learner_options, run_experiment, run_method, run_teacher, tv_distance
from .summary import format_markdown, format_summary, stats, summarize
from .teachers import MISTAKES, BetaSchedule, Judge, make_teacher

__all__ = [
    "ExperimentConfig",
    "METHOD_NAMES",
    "PAPER_METHODS",
    "BASELINES",
    "PAPER_RESULTS",
    "parse_methods",
    "parse_seeds",
    "Domain",
    "DRIVERS",
    "DOMAINS",
    "run_method",
    "run_teacher",
    "run_experiment",
    "learner_options",
    "tv_distance",
    "SCHEMA",
    "summarize",
    "format_summary",
    "format_markdown",
    "stats",
    "Judge",
    "MISTAKES",
    "BetaSchedule",
    "make_teacher",
]
