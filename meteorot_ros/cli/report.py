"""`meteorot report DIR`: regenerate every output of a campaign from its results.

Reads DIR/campaign.json and DIR/results.parquet/ and rewrites summary.json,
table.md, table.csv, fit.csv, deviations.csv and the figures. Prints the
configurations' deviations from the xi0/beta relation fitted on the
reference study (--reference, or the campaign file's `reference` key; the
campaign's own fit when there is none).
"""

from __future__ import annotations

from pathlib import Path


def register(subparsers):
    parser = subparsers.add_parser(
        "report", help="regenerate a campaign's tables, fits and figures from its results",
        description=__doc__.split("\n\n", 1)[1])
    parser.add_argument("dir", help="campaign folder (holds campaign.json, results.parquet/)")
    parser.add_argument("--reference", default=None, metavar="DIR",
                        help="reference campaign folder whose xi0/beta fit the medians are "
                             "compared with (default: the campaign file's `reference`)")
    parser.set_defaults(func=run)
    return parser


def run(args) -> int:
    from meteorot_ros.population.report import format_deviations, write_report

    out = Path(args.dir)
    summary = write_report(out, reference=args.reference)
    print(f"campaign {summary['campaign']}: {summary['meteoroids']} meteoroids, "
          f"{summary['ejected']} ejected, {len(summary['configurations'])} configurations")
    for interaction, fit in summary["fits"].items():
        if interaction in summary["fit_notes"]:
            print(f"fit {summary['fit_notes'][interaction]}")
            continue
        print(f"fit {interaction}: xi0 = {fit['xi0']:.4g} +- {fit['xi0_err']:.2g}, "
              f"beta = {fit['beta']:.4g} +- {fit['beta_err']:.2g} "
              f"({fit['n_points']} configurations)")
    print(summary["reference"]["note"])
    print(format_deviations(summary["reference"]["deviations"],
                            f"Deviation of median f from the fit of {summary['reference']['source']}"))
    print(f"wrote {', '.join(summary['files'])} and summary.json in {out}")
    return 0
