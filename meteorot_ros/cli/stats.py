"""`meteorot stats BAG`: the population statistics from a bag alone.

Reads the final-state messages of a recorded bag (a rosbag2 folder or a bare
.mcap; one cut short by a killed recorder is refused unless
--allow-incomplete, see `meteorot bag repair`), decodes them with the
same conversions as the live statistics node and computes the same summary
(`population.summaries.summarize`), so the numbers equal
the live ones. No ROS graph is needed.
"""

from __future__ import annotations

import math
from pathlib import Path

from . import CommandError
from .options import check_options


def register(subparsers):
    p = subparsers.add_parser("stats", help="population statistics from a recorded bag",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("bag", metavar="BAG", help="bag folder (or .mcap file)")
    p.add_argument("--json", metavar="FILE", help="write the summary as JSON")
    p.add_argument("--plots", metavar="DIR", help="draw the histograms into DIR")
    p.add_argument("--view", metavar="PNG",
                   help="render a 3-D view of the bag's markers at their poses (matplotlib)")
    p.add_argument("--n-bootstrap", type=int, default=None,
                   help="bootstrap resamples (default: what the recorder used, else 1000)")
    p.add_argument("--bootstrap-seed", type=int, default=0)
    p.add_argument("--allow-incomplete", action="store_true",
                   help="read what an incomplete bag holds (with a warning) instead of "
                        "refusing it")
    p.set_defaults(func=stats_command)


def bag_statistics(bag, *, n_bootstrap=None, seed: int = 0, allow_incomplete: bool = False):
    """(summaries {label: dict}, final states, markers) of a bag.  An
    incomplete bag raises IncompleteBagError unless allow_incomplete."""
    from meteorot_ros.bags.errors import BagError, IncompleteBagError
    from meteorot_ros.population.summaries import summarize
    from meteorot_ros.ros.bag_states import final_states_from_bag, recorded_bootstrap
    path = Path(bag)
    if not path.exists():
        raise CommandError(f"bag {bag}: no such file or folder")
    try:
        states, markers = final_states_from_bag(path, allow_incomplete=allow_incomplete)
    except IncompleteBagError:
        raise
    except BagError as exc:
        raise CommandError(f"bag {bag}: {exc}") from None
    if n_bootstrap is None:
        n_bootstrap = recorded_bootstrap(path, allow_incomplete=allow_incomplete)
    return summarize(states, n_bootstrap=n_bootstrap, seed=seed), states, markers


def _fmt(value, err=None) -> str:
    if isinstance(value, float):
        text = "nan" if math.isnan(value) else f"{value:.4g}"
        if err is not None and isinstance(err, float) and math.isfinite(err):
            text += f" +- {err:.2g}"
        return text
    return str(value)


ROWS = (("released", "n_released", None), ("ejected", "n_ejected", None),
        ("fell back", "n_fell_back", None), ("no lift-off", "n_no_liftoff", None),
        ("failed / limits", None, None),
        ("median f [Hz]", "f_median", "f_median_err"),
        ("f -2 sigma [Hz]", "f_low", "f_low_err"), ("f +2 sigma [Hz]", "f_high", "f_high_err"),
        ("median v_ej [m/s]", "v_median", "v_median_err"), ("xi", "xi", "xi_err"),
        ("Delta_f [%]", "delta_f", "delta_f_err"),
        ("median tumbling [deg]", "tumbling_median", "tumbling_median_err"),
        ("LAM fraction", "lam_fraction", "lam_fraction_err"),
        ("median angle(L, flow) [deg]", "l_flow_median", "l_flow_median_err"),
        ("median E_rot/E_trans", "energy_ratio_median", "energy_ratio_median_err"),
        ("median stress [Pa]", "stress_median", "stress_median_err"))


def format_summaries(summaries: dict) -> str:
    lines = []
    for label, values in summaries.items():
        lines.append(f"  {label}")
        for title, key, err in ROWS:
            if key is None:
                n = sum(int(values.get(k, 0)) for k in ("n_step_limit", "n_time_limit",
                                                        "n_failed"))
                lines.append(f"    {title:<30} {n}")
                continue
            if key in values:
                lines.append(f"    {title:<30} {_fmt(values[key], values.get(err))}")
        sets = sorted(k[len("f_median_"):] for k in values
                      if k.startswith("f_median_") and not k.endswith("_err"))
        for name in sets:
            lines.append(f"    {'median f ' + name + ' [Hz]':<30} "
                         f"{_fmt(values[f'f_median_{name}'], values.get(f'f_median_{name}_err'))}"
                         f"  (N = {values.get(f'n_ejected_{name}', '?')})")
    return "\n".join(lines) if lines else "  (no final states)"


def render_plots(bag, out_dir, *, n_bootstrap=None, seed: int = 0,
                 allow_incomplete: bool = False) -> list:
    """The campaign figures (core.plots) of the population in a bag."""
    import pandas as pd
    from meteorot_ros.population import asymmetry_law, plots
    from meteorot_ros.population import statistics
    from meteorot_ros.ros.bag_states import final_states_from_bag, recorded_bootstrap
    states, _ = final_states_from_bag(bag, allow_incomplete=allow_incomplete)
    if not states:
        return []
    if n_bootstrap is None:
        n_bootstrap = recorded_bootstrap(bag, allow_incomplete=allow_incomplete)
    states = sorted(states, key=lambda s: (s.meteoroid_id, s.seed))
    frame = pd.DataFrame([s.as_row() for s in states])
    summaries = statistics.summarize_all(states, n_bootstrap=n_bootstrap, seed=seed)
    fits = asymmetry_law.fit_asymmetry_law(summaries)
    return plots.render_all(frame, summaries, fits, out_dir)


def _require_markers(bag, view, allow_incomplete: bool) -> None:
    """--view draws the bag's meteorot/marker messages: CommandError if it has none."""
    from meteorot_ros.bags.reader import bag_info
    from meteorot_ros.ros import topics
    info = bag_info(bag, allow_incomplete=allow_incomplete)
    if not any(topics.interface_name(name) == topics.TOPIC_MARKER and t.message_count
               for name, t in info.topics.items()):
        raise CommandError(f"--view {view}: bag {bag} holds no {topics.TOPIC_MARKER} "
                           f"messages to draw")


def stats_command(args) -> int:
    from meteorot_ros.cli.bag import require_bag
    check_options(args, (("--n-bootstrap", "n_bootstrap", "n_bootstrap", "statistics"),
                         ("--bootstrap-seed", "bootstrap_seed", "bootstrap_seed", "statistics")))
    if not Path(args.bag).exists():
        raise CommandError(f"bag {args.bag}: no such file or folder")
    # refused (one line, exit 2) or warned about once; later reads then go on
    allow = not require_bag(args.bag, args.allow_incomplete, "stats").complete
    if args.view:
        _require_markers(args.bag, args.view, allow)
    summaries, states, markers = bag_statistics(args.bag, n_bootstrap=args.n_bootstrap,
                                                seed=args.bootstrap_seed,
                                                allow_incomplete=allow)
    announced = sum(m.count for m in markers.values())
    print(f"{args.bag}: {len(states)} final states"
          f"{f' of {announced} announced by {len(markers)} simulator(s)' if markers else ''}")
    print(format_summaries(summaries))
    if args.json:
        from meteorot_ros.population.summaries import write_summary_file
        write_summary_file(args.json, summaries, meteoroids=len(states))
        print(f"summary: {args.json}")
    if args.plots:
        paths = render_plots(args.bag, args.plots, n_bootstrap=args.n_bootstrap,
                             seed=args.bootstrap_seed, allow_incomplete=allow)
        print(f"plots: {', '.join(str(p) for p in paths) or '(none)'}")
    if args.view:
        from meteorot_ros.ros.bag_view import render_bag_view
        print(f"view: {render_bag_view(args.bag, args.view, allow_incomplete=allow)}")
    return 0
