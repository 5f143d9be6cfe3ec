"""A campaign's outputs, regenerated from its stored results alone.

`write_report(out_dir)` reads `campaign.json` and the Parquet results of a
campaign folder and writes, next to them:

* `summary.json`  -- the campaign, every configuration's statistics
  (`ConfigurationSummary.as_dict`), the xi0/beta fit per interaction, each
  configuration's deviation from its own fit and from the reference fit;
* `table.md`, `table.csv` -- one row per configuration (section 9), each
  median with its bootstrap error; `table.md` also holds the fit and the
  deviations; `fit.csv`, `deviations.csv`;
* the PNG figures of `plots.render_all`.

The reference fit is that of another campaign folder (normally the reference
study, config/table1.yaml): `reference=` or the campaign file's `reference`
key; when neither names an existing folder the campaign's own fit is used
and the summary says so.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from . import asymmetry_law
from . import statistics as st
from .config_file import config_from_dict
from .errors import CampaignError
from .results_store import ResultsStore

SUMMARY_FILE = "summary.json"

TABLE_COLUMNS = (  # (csv name, summary attribute)
    ("gas_model", "gas_model"), ("interaction", "interaction"), ("D_m", "size"),
    ("f_minus_2sigma_Hz", "f_low"), ("f_minus_2sigma_err", "f_low_err"),
    ("f_median_Hz", "f_median"), ("f_median_err", "f_median_err"),
    ("f_plus_2sigma_Hz", "f_high"), ("f_plus_2sigma_err", "f_high_err"),
    ("v_ej_median_m_s", "v_median"), ("v_ej_median_err", "v_median_err"),
    ("xi", "xi"), ("xi_err", "xi_err"),
    ("delta_f_percent", "delta_f"), ("delta_f_err", "delta_f_err"),
    ("tumbling_median_deg", "tumbling_median"), ("tumbling_median_err", "tumbling_median_err"),
    ("lam_fraction", "lam_fraction"), ("lam_fraction_err", "lam_fraction_err"),
    ("l_flow_median_deg", "l_flow_median"), ("l_flow_median_err", "l_flow_median_err"),
    ("energy_ratio_median", "energy_ratio_median"),
    ("energy_ratio_median_err", "energy_ratio_median_err"),
    ("stress_median_Pa", "stress_median"), ("stress_median_err", "stress_median_err"),
    ("n_released", "n_released"), ("n_ejected", "n_ejected"), ("n_fell_back", "n_fell_back"),
    ("n_no_liftoff", "n_no_liftoff"), ("n_step_limit", "n_step_limit"),
    ("n_time_limit", "n_time_limit"), ("n_failed", "n_failed"),
)


def format_value_error(value, error, digits: int = 2) -> str:
    """'12.35 ± 0.12': the value to the decimal place of the error's 2 significant digits.

    Values outside [1e-3, 1e5) are written as '(1.23 ± 0.05)e-07'; no
    finite error: 3 significant digits; no finite value: '-'.
    """
    if value is None or not np.isfinite(value):
        return "-"
    if error is None or not np.isfinite(error) or error <= 1e-9 * abs(value):
        return f"{value:.3g}"               # no (or only round-off) spread
    scale = 0
    if value != 0 and not 1e-3 <= abs(value) < 1e5:
        scale = int(math.floor(math.log10(abs(value))))
        value, error = value / 10 ** scale, error / 10 ** scale
    decimals = max(0, digits - 1 - int(math.floor(math.log10(error))))
    text = f"{value:.{decimals}f} ± {error:.{decimals}f}"
    return f"({text})e{scale:+03d}" if scale else text


def _clean(obj):
    """JSON-safe copy: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def load_campaign(out_dir):
    """(CampaignConfig, manifest, results DataFrame) of a campaign folder.

    Of an unfinished campaign only each configuration's complete prefix is
    returned (`complete_prefix`), with a warning naming what was left out."""
    import warnings
    store = ResultsStore(out_dir)
    manifest = store.read_manifest()
    config = config_from_dict(manifest["config"])
    frame, left_out = complete_prefix(store.read())
    if left_out:
        warnings.warn(
            f"{out_dir}: campaign not finished; per configuration, the meteoroids past "
            "the first missing index are left out (they are those that finished early, "
            "a sample biased towards cheap, slowly spinning flights): "
            + "; ".join(f"configuration {c}: {n} left out, first missing index {i}"
                        for c, (i, n) in sorted(left_out.items()))
            + ". Resume the campaign (the same command) to include them.",
            stacklevel=2)
    return config, manifest, frame


def complete_prefix(frame):
    """(rows with index below each configuration's first missing index,
    {configuration: (first missing index, rows left out)} where any were).

    Batches finish out of order, and the ones still running when a campaign
    stops are the expensive ones, so the rows past a gap are not a fair
    sample; the prefix is (a meteoroid's index does not depend on its cost)."""
    if frame.empty:
        return frame, {}
    index = frame["index"].to_numpy()
    keep = np.ones(len(frame), dtype=bool)
    left_out = {}
    for configuration, rows in frame.groupby("configuration", sort=True).indices.items():
        indices = np.sort(index[rows])
        gaps = np.nonzero(indices != np.arange(len(indices)))[0]
        if len(gaps) == 0:
            continue
        first_missing = int(gaps[0])
        beyond = rows[index[rows] >= first_missing]
        keep[beyond] = False
        left_out[int(configuration)] = (first_missing, int(len(beyond)))
    return frame[keep].reset_index(drop=True), left_out


def campaign_summaries(frame, config) -> list[st.ConfigurationSummary]:
    """Summaries in the campaign's configuration order (only those with results)."""
    stats = st.PopulationStatistics.from_states(frame, n_bootstrap=config.n_bootstrap,
                                                seed=config.bootstrap_seed)
    present = set(stats.keys())
    out = []
    for conf in config.configurations():
        key = st.ConfigurationKey(conf.gas.name, conf.interaction, float(conf.size))
        if key in present:
            out.append(stats.summary(key))
    return out


def reference_fits(reference) -> tuple[dict, str]:
    """The xi0/beta fits stored in a reference campaign folder (or summary.json)."""
    path = Path(reference)
    if path.is_dir():
        path = path / SUMMARY_FILE
    if not path.is_file():
        raise CampaignError(f"reference {reference}: no {SUMMARY_FILE} (run `meteorot report` "
                            f"on the reference campaign first)")
    data = json.loads(path.read_text())
    fits = {}
    for interaction, f in (data.get("fits") or {}).items():
        fits[interaction] = asymmetry_law.AsymmetryFit(
            interaction=interaction,
            **{k: (math.nan if f.get(k) is None else f[k])
               for k in ("xi0", "beta", "xi0_err", "beta_err", "n_points",
                         "rms_log10_residual")})
    return fits, str(path.parent)


def _table_rows(summaries):
    rows = []
    for s in summaries:
        row = {name: getattr(s, attr) for name, attr in TABLE_COLUMNS}
        for name, value, err, count in s.set_medians:
            row[f"f_median_{name}_Hz"] = value
            row[f"f_median_{name}_err"] = err
            row[f"n_ejected_{name}"] = count
        rows.append(row)
    return rows


def markdown_table(summaries) -> str:
    from .plots import size_label
    head = ("| gas model | interaction | D | f(-2σ) [Hz] | median f [Hz] | f(+2σ) [Hz] "
            "| median v_ej [m/s] | ξ | Δf [%] | median tumbling [deg] | LAM fraction "
            "| median L-flow [deg] | median E_rot/E_trans | median stress [Pa] | released | ejected | fell back | no lift-off "
            "| step limit | time limit | failed |")
    lines = [head, "|" + "|".join("---" for _ in range(head.count("|") - 1)) + "|"]
    for s in summaries:
        cells = [s.gas_model, s.interaction, size_label(s.size),
                 format_value_error(s.f_low, s.f_low_err),
                 format_value_error(s.f_median, s.f_median_err),
                 format_value_error(s.f_high, s.f_high_err),
                 format_value_error(s.v_median, s.v_median_err),
                 format_value_error(s.xi, s.xi_err),
                 format_value_error(s.delta_f, s.delta_f_err),
                 format_value_error(s.tumbling_median, s.tumbling_median_err),
                 format_value_error(s.lam_fraction, s.lam_fraction_err),
                 format_value_error(s.l_flow_median, s.l_flow_median_err),
                 format_value_error(s.energy_ratio_median, s.energy_ratio_median_err),
                 format_value_error(s.stress_median, s.stress_median_err),
                 str(s.n_released), str(s.n_ejected), str(s.n_fell_back),
                 str(s.n_no_liftoff), str(s.n_step_limit), str(s.n_time_limit),
                 str(s.n_failed)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _fit_markdown(fits, title, notes=None) -> str:
    """The fits as a table; `notes` (interaction -> why it was not fitted) go below it."""
    lines = [f"### {title}", "",
             "| interaction | ξ0 | β | points | rms log10 residual |", "|---|---|---|---|---|"]
    reasons = []
    for f in fits.values():
        if not f.fitted:
            lines.append(f"| {f.interaction} | not fitted | - | {f.n_points} | - |")
            if notes and f.interaction in notes:
                reasons.append(notes[f.interaction])
            continue
        lines.append(f"| {f.interaction} | {format_value_error(f.xi0, f.xi0_err)} | "
                     f"{format_value_error(f.beta, f.beta_err)} | {f.n_points} | "
                     f"{f.rms_log10_residual:.3g} |")
    if reasons:
        lines += [""] + [f"- {r}." for r in reasons]
    return "\n".join(lines) + "\n"


def format_deviations(rows, title="Deviation of median f from the fitted law") -> str:
    """A plain-text (and Markdown) table of fit_deviations rows."""
    from .plots import size_label
    lines = [f"### {title}", "",
             "| gas model | interaction | D | median f [Hz] | fitted f [Hz] | deviation [%] "
             "| deviation [σ] |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        sigma = r["deviation_sigma"]
        lines.append(
            f"| {r['gas_model']} | {r['interaction']} | {size_label(r['size'])} | "
            f"{format_value_error(r['f_median'], r['f_median_err'])} | "
            f"{r['f_predicted']:.4g} | {r['deviation_percent']:+.1f} | "
            f"{'-' if not np.isfinite(sigma) else f'{sigma:+.1f}'} |")
    return "\n".join(lines) + "\n"


def _resolve_reference(reference, config, out_dir):
    candidates = [reference] if reference is not None else (
        [config.reference] if config.reference else [])
    for c in candidates:
        path = Path(c)
        if (path / SUMMARY_FILE).is_file() or (path.is_file() and path.suffix == ".json"):
            if path.resolve() == Path(out_dir).resolve():
                return None
            return path
        if reference is not None:
            raise CampaignError(f"reference {reference}: no {SUMMARY_FILE} there")
    return None


def write_report(out_dir, reference=None) -> dict:
    """Regenerate every output of a campaign folder; returns the summary dict."""
    import pandas as pd
    from .plots import render_all

    out_dir = Path(out_dir)
    config, manifest, frame = load_campaign(out_dir)
    if frame.empty:
        raise CampaignError(f"{out_dir}: the campaign has no results yet")
    summaries = campaign_summaries(frame, config)
    fits = asymmetry_law.fit_asymmetry_law(summaries)
    fit_notes = {k: asymmetry_law.unfitted_reason(summaries, k)
                 for k, f in fits.items() if not f.fitted}
    deviations = asymmetry_law.fit_deviations(summaries, fits)
    ref_path = _resolve_reference(reference, config, out_dir)
    if ref_path is not None:
        ref_fits, ref_source = reference_fits(ref_path)
        ref_note = f"fits of the reference campaign {ref_source}"
    else:
        ref_fits, ref_source = fits, str(out_dir)
        ref_note = ("no reference campaign found (config key `reference` or --reference): "
                    "deviations from this campaign's own fit")
    ref_deviations = asymmetry_law.fit_deviations(summaries, ref_fits)

    rows = _table_rows(summaries)
    pd.DataFrame(rows).to_csv(out_dir / "table.csv", index=False)
    pd.DataFrame([f.as_dict() for f in fits.values()]).to_csv(out_dir / "fit.csv", index=False)
    pd.DataFrame([{**r, "against": "own fit"} for r in deviations]
                 + [{**r, "against": f"reference {ref_source}"} for r in ref_deviations]
                 ).to_csv(out_dir / "deviations.csv", index=False)
    figures = render_all(frame, summaries, fits, out_dir)

    ejected = int((frame["outcome"] == "ejected").sum())
    md = [f"# Campaign {config.name}", "",
          config.description or "", "",
          f"Comet {config.comet.name} (Rc = {config.comet.radius:g} m, "
          f"Mc = {config.comet.mass:.3g} kg, q = {config.comet.perihelion_au:g} AU, "
          f"a = {config.comet.semi_major_axis_au:g} AU); meteoroid density "
          f"{config.density:g} kg/m³; shadowing {'on' if config.shadowing else 'off'}; "
          f"{len(frame)} meteoroids, {ejected} ejected; seed {config.seed}. "
          f"Errors: bootstrap 1σ over {config.n_bootstrap} resamples.", "",
          "## Configurations", "", markdown_table(summaries),
          "## Fit: median f = (5/π) ξ0 (median v_ej / D) (D / 1 mm)^β", "",
          _fit_markdown(fits, "This campaign", fit_notes)]
    if any(f.fitted for f in fits.values()):
        md.append(format_deviations(deviations, "Deviation from this campaign's fit"))
    if ref_path is not None:
        md += [_fit_markdown(ref_fits, f"Reference ({ref_source})"),
               format_deviations(ref_deviations, f"Deviation from the reference fit "
                                                 f"({ref_source})")]
    md += ["## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures]
    (out_dir / "table.md").write_text("\n".join(md) + "\n")

    summary = {
        "campaign": config.name, "description": config.description,
        "comet": {k: getattr(config.comet, k) for k in ("name", "radius", "mass",
                                                       "perihelion_au", "semi_major_axis_au")},
        "density": config.density, "seed": config.seed,
        "per_config": manifest.get("per_config"),
        "meteoroids": int(len(frame)), "ejected": ejected,
        "outcomes": {o: int((frame["outcome"] == o).sum()) for o in st.OUTCOMES},
        "bootstrap": {"resamples": config.n_bootstrap, "seed": config.bootstrap_seed},
        "configurations": [s.as_dict() for s in summaries],
        "fits": {k: f.as_dict() for k, f in fits.items()},
        "fit_notes": fit_notes,
        "deviations": deviations,
        "reference": {"source": ref_source, "note": ref_note,
                      "fits": {k: f.as_dict() for k, f in ref_fits.items()},
                      "deviations": ref_deviations},
        "files": sorted(["table.md", "table.csv", "fit.csv", "deviations.csv"]
                        + [p.name for p in figures]),
    }
    (out_dir / SUMMARY_FILE).write_text(json.dumps(_clean(summary), indent=2) + "\n")
    return summary
