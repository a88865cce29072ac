"""The paper's experiments, reproduced headlessly (not part of the algorithm or the wrappers).

- `experiments.section4`: Table 1 and the failure cases of Figures 3 and 5 (confidence
  classifiers on synthetic 2-D data), run by ``cbatui table1``.
- `experiments.section6`: the driving experiment of section 6 (TG, CE_S, CE_M, CD, CBA, DAgger,
  HG-DAgger) with simulated teachers, run by ``cbatui experiment``.

Example:
    >>> import experiments.section4, experiments.section6
    >>> "cba" in experiments.section6.METHOD_NAMES
    True
"""
