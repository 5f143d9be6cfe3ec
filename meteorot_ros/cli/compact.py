"""Merge a campaign folder's part files: one per run of contiguous meteoroids.

A campaign checkpoints every batch as its own Parquet part file, so 2,000
meteoroids per configuration leave thousands of small files (about 35 kB
each, most of it the schema). `meteorot compact DIR` merges each
configuration's contiguous parts into one, rows unchanged bit for bit, under
the folder's lock (never beside a running campaign). The folder then reads,
reports and resumes as before: this is how an unfinished study is archived
or carried to another machine.
"""

from __future__ import annotations

from pathlib import Path


def register(subparsers):
    parser = subparsers.add_parser(
        "compact", help="merge a campaign folder's part files (archive, carry over)",
        description=__doc__.split("\n\n", 1)[1])
    parser.add_argument("folder", help="campaign folder (holds campaign.json)")
    parser.set_defaults(func=run)
    return parser


def run(args) -> int:
    from meteorot_ros.population.results_store import ResultsStore

    store = ResultsStore(Path(args.folder))
    store.read_manifest()                      # CampaignError: not a campaign folder
    with store.lock():
        store.clean_temporaries()
        rows = sum(b.size for b in store.batches())
        before, after = store.compact()
    print(f"{args.folder}: {rows} meteoroids, {before} part files -> {after}")
    return 0
