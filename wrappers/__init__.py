from wrappers import highway  # noqa: F401  (registers cba/PaperHighway-v0)
