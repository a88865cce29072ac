"""`cbatui export RECORDING... --to DIR --dataset-id NAMESPACE/NAME-vN`: recordings as a Minari dataset.

The recordings (of one env) are re-run headlessly and written as a Minari dataset in HDF5 format in
DIR (the folder Minari calls ``MINARI_DATASETS_PATH``): one episode per env episode, the env's
observations, the executed actions, rewards, ends and per-step infos (who chose each action and
why; see `wrappers.export` and docs/export.md). Needs minari (``pip install -e '.[minari]'`` in the project's folder).
"""

from __future__ import annotations

__all__ = ["add_arguments", "run"]


def add_arguments(parser):
    parser.add_argument("recordings", nargs="+", metavar="RECORDING", help="recordings of one env (JSON Lines)")
    parser.add_argument("--to", required=True, metavar="DIR", help="the datasets folder (MINARI_DATASETS_PATH)")
    parser.add_argument("--dataset-id", required=True, metavar="ID", help="NAMESPACE/NAME-vN, e.g. cba/highway-cba-v0")
    parser.add_argument("--author", default=None, help="the dataset's author")
    parser.add_argument("--description", default=None, help="the dataset's description")
    parser.add_argument("--overwrite", action="store_true", help="replace a dataset with the same id in DIR")


def run(args) -> int:
    from cbatui.cli import CLIError
    from wrappers.export import MinariMissing, export_minari

    try:
        target = export_minari(args.recordings, args.dataset_id, to=args.to, author=args.author,
                               description=args.description, overwrite=args.overwrite)
    except MinariMissing as e:
        raise CLIError(str(e)) from None
    print(f"cbatui: wrote dataset {args.dataset_id} to {target}")
    from wrappers.recording import read_recording

    for path in args.recordings:
        if read_recording(path).truncated:
            print(f"cbatui: {path}: its last line was cut off (a crash); exported to its last whole frame")
    return 0
