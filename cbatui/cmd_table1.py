"""`cbatui table1`: section 4's classifier comparison (Table 1) and the failure cases of Figures 3 and 5.

Trains each confidence classifier on synthetic 2-D data shaped like the paper's figures and
prints, per classifier, the share of test points that are correct, misclassified and
unclassified under the learned thresholds (see `experiments.section4` and docs/table1.md).
"""

from __future__ import annotations

from cbatui.cli import count, finite_float

__all__ = ["add_arguments", "run"]

#: The most points --train or --test takes (the SVMs are quadratic in the training set).
MAX_POINTS = 100_000
#: The paper's four (its Table 1), then the library's default policy and its variants.
_PAPER_CLASSIFIERS = ("gmm", "random-forest", "svm-quadratic", "svm-rbf")
_CLASSIFIERS = (*_PAPER_CLASSIFIERS, "extra-trees", "extra-trees-balanced", "extra-trees-all", "extra-trees-hybrid",
                "extra-trees-hybrid-balanced")
_DATASETS = ("table1", "fig3a-separable", "fig3b-overlapping", "fig3c-spreads")


def add_arguments(parser):
    parser.add_argument("--json", action="store_true",
                        help="print a JSON list of rows (dataset, classifier, thresholds_mode, correct, "
                             "misclassified, unclassified, thresholds, ...) instead of tables")
    parser.add_argument("--classifiers", nargs="+", choices=_CLASSIFIERS, default=list(_PAPER_CLASSIFIERS),
                        metavar="NAME", help=f"classifiers to compare, of {', '.join(_CLASSIFIERS)} (default: the "
                                             f"paper's, {', '.join(_PAPER_CLASSIFIERS)})")
    parser.add_argument("--datasets", nargs="+", choices=_DATASETS, default=list(_DATASETS), metavar="NAME",
                        help=f"data sets (default: all of {', '.join(_DATASETS)})")
    parser.add_argument("--train", type=int, default=500, metavar="N", help="training points per data set (500)")
    parser.add_argument("--test", type=int, default=1000, metavar="N", help="test points per data set (1000)")
    parser.add_argument("--seed", type=count, default=0, help="seed of the data and the learners (0)")
    parser.add_argument("--fixed", type=finite_float, default=None, metavar="TAU",
                        help="the single fixed threshold for every classifier (default: 0.9 for the GMM and the "
                             "forests, 1.0 for the SVMs' margins)")
    parser.add_argument("--no-distance", action="store_true",
                        help="count the confidence test alone (default: a point failing the distance test "
                             "is unclassified too, as in Confident Execution)")


def run(args) -> int:
    import json

    from experiments.section4 import format_rows, run as run_table

    from cbatui.cli import CLIError

    if args.train < 8 or args.test < 2:
        raise CLIError(f"--train needs at least 8 points and --test at least 2, got {args.train} and {args.test}")
    if args.train > MAX_POINTS or args.test > MAX_POINTS:
        raise CLIError(f"--train and --test take at most {MAX_POINTS} points, got {args.train} and {args.test}")
    if args.fixed is not None:
        from cba.options import PROBABILITY_POLICIES

        if set(args.datasets) == {"table1"}:
            raise CLIError("--fixed sets the single-threshold rows of the Figure 3 data sets; the table1 data set "
                           "has only multiple thresholds (add a fig3 data set to --datasets)")
        probability = [c for c in args.classifiers if c in PROBABILITY_POLICIES]
        if probability and not 0.0 <= args.fixed <= 1.0:
            raise CLIError(f"--fixed for {', '.join(probability)} is a probability in [0, 1] (their confidence), "
                           f"got {args.fixed:g}")
        if args.fixed < 0:
            raise CLIError(f"--fixed is a margin >= 0 for the SVMs, got {args.fixed:g}")
    rows = run_table(args.classifiers, args.datasets, n_train=args.train, n_test=args.test, seed=args.seed,
                     distance=not args.no_distance, fixed=args.fixed)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(format_rows(rows), end="")
    return 0
