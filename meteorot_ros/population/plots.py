"""The campaign figures (physics spec section 9), drawn with matplotlib's Agg.

Every function takes the results table (a pandas DataFrame of FinalState
rows), the `ConfigurationSummary`s of `statistics` and writes PNG files; no
screen is needed. Only `ejected` meteoroids are plotted.

* `plot_log_f_histograms`: one figure per size, a panel per (interaction,
  gas model): histogram of log10 f, the median (solid) and the 2 sigma
  bounds (dashed) marked, the median of every shape set as a coloured tick.
* `plot_tumbling_histograms`: tumbling angle, panels (interaction, size),
  one step histogram per gas model, medians dashed, 2 sigma bounds as ticks
  on the x axis.
* `plot_l_flow_histograms`: angle between L and the gas flow, same layout,
  against the isotropic density sin(theta)/2.
* `plot_xi_vs_size`: xi against D (log-log), bootstrap error bars, and the
  fitted xi0 (D / 1 mm)^beta line of each interaction.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .statistics import quantiles  # noqa: E402

GAS_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
SET_COLOURS = {"clay": "tab:brown", "fragments": "tab:gray", "gravel": "tab:olive"}
MARKERS = ("o", "s", "^", "D", "v", "P")
DPI = 120


def size_label(size: float) -> str:
    """'1 mm', '1 cm', '10 cm', '2.5 m' ..."""
    for unit, scale in (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)):
        value = size / scale
        if value < (10.0 if unit == "mm" else 100.0 if unit == "cm" else math.inf):
            return f"{value:g} {unit}"
    return f"{size:g} m"


def size_slug(size: float) -> str:
    return size_label(size).replace(" ", "").replace(".", "p")


def _ejected(frame):
    return frame[frame["outcome"] == "ejected"]


def _ordered(values):
    seen = []
    for v in values:
        if v not in seen:
            seen.append(v)
    return seen


def _axes_grid(rows, cols, width=4.2, height=3.2):
    fig, axes = plt.subplots(len(rows), len(cols), figsize=(width * len(cols) + 0.6,
                                                            height * len(rows) + 0.8),
                             squeeze=False, sharex=True)
    return fig, axes


def _summary_map(summaries):
    return {(s.gas_model, s.interaction, float(s.size)): s for s in summaries}


def plot_log_f_histograms(frame, summaries, out_dir, gas_models=None, interactions=None):
    """One PNG per size: log10 f histograms per (interaction, gas model)."""
    out_dir = Path(out_dir)
    data = _ejected(frame)
    summary = _summary_map(summaries)
    gas_models = gas_models or _ordered(s.gas_model for s in summaries)
    interactions = interactions or _ordered(s.interaction for s in summaries)
    paths = []
    for size in sorted({float(s.size) for s in summaries}):
        sel = data[np.isclose(data["size"].to_numpy(float), size)]
        logf = np.log10(sel["spin_frequency"].to_numpy(float))
        logf = logf[np.isfinite(logf)]
        lo, hi = (np.floor(logf.min() * 4) / 4, np.ceil(logf.max() * 4) / 4) if logf.size \
            else (-1.0, 1.0)
        if hi - lo < 0.5:
            lo, hi = lo - 0.25, hi + 0.25
        bins = np.linspace(lo, hi, 31)
        fig, axes = _axes_grid(interactions, gas_models)
        for i, interaction in enumerate(interactions):
            for j, gas in enumerate(gas_models):
                ax = axes[i][j]
                s = summary.get((gas, interaction, size))
                part = sel[(sel["gas_model"] == gas) & (sel["interaction"] == interaction)]
                values = np.log10(part["spin_frequency"].to_numpy(float))
                values = values[np.isfinite(values)]
                ax.hist(values, bins=bins, color="0.75", edgecolor="0.35", linewidth=0.6)
                ax.set_title(f"{gas}, {interaction}", fontsize=10)
                if s is not None and np.isfinite(s.f_median):
                    ax.axvline(np.log10(s.f_median), color="k", lw=1.6,
                               label=f"median {s.f_median:.3g} Hz")
                    for bound in (s.f_low, s.f_high):
                        if np.isfinite(bound) and bound > 0:
                            ax.axvline(np.log10(bound), color="k", lw=1.1, ls="--")
                    ax.plot([], [], color="k", ls="--", lw=1.1, label="2$\\sigma$ bounds")
                    top = ax.get_ylim()[1]
                    for name, value, _err, _n in s.set_medians:
                        if np.isfinite(value) and value > 0:
                            ax.plot(np.log10(value), top * 0.97, marker="v", ms=8,
                                    color=SET_COLOURS.get(name, "tab:cyan"),
                                    ls="none", label=f"{name} {value:.3g} Hz")
                    ax.set_ylim(0, top * 1.05)
                    ax.text(0.02, 0.97, f"N = {s.n_ejected}", transform=ax.transAxes,
                            va="top", fontsize=8)
                    ax.legend(fontsize=7, loc="upper right", framealpha=0.8)
                else:
                    ax.text(0.5, 0.5, "no ejected meteoroids", transform=ax.transAxes,
                            ha="center", fontsize=9)
                if i == len(interactions) - 1:
                    ax.set_xlabel("log$_{10}$(f / Hz)")
                if j == 0:
                    ax.set_ylabel("meteoroids")
        fig.suptitle(f"Spin frequency, D = {size_label(size)}", fontsize=12)
        fig.tight_layout()
        path = out_dir / f"log_f_{size_slug(size)}.png"
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        paths.append(path)
    return paths


def _angle_grid(frame, summaries, column, summary_attr, path, title, xlabel, xmax,
                isotropic=False):
    data = _ejected(frame)
    summary = _summary_map(summaries)
    gas_models = _ordered(s.gas_model for s in summaries)
    interactions = _ordered(s.interaction for s in summaries)
    sizes = sorted({float(s.size) for s in summaries})
    bins = np.linspace(0.0, xmax, 37)
    fig, axes = _axes_grid(interactions, sizes)
    theta = np.linspace(0.0, 180.0, 361)
    for i, interaction in enumerate(interactions):
        for j, size in enumerate(sizes):
            ax = axes[i][j]
            for k, gas in enumerate(gas_models):
                colour = GAS_COLOURS[k % len(GAS_COLOURS)]
                part = data[(data["gas_model"] == gas) & (data["interaction"] == interaction)
                            & np.isclose(data["size"].to_numpy(float), size)]
                values = part[column].to_numpy(float)
                values = values[np.isfinite(values)]
                if values.size:
                    ax.hist(values, bins=bins, density=True, histtype="step", lw=1.4,
                            color=colour, label=f"{gas} (N={values.size})")
                    low, _, high = quantiles(values)      # 2 sigma bounds: ticks on the axis
                    ax.plot([low, high], [0.0, 0.0], ls="none", marker="|", ms=16, mew=2,
                            color=colour, transform=ax.get_xaxis_transform(), clip_on=False)
                s = summary.get((gas, interaction, size))
                if s is not None and np.isfinite(getattr(s, summary_attr)):
                    ax.axvline(getattr(s, summary_attr), color=colour, ls="--", lw=1.0)
            if isotropic:
                ax.plot(theta, np.sin(np.radians(theta)) * math.pi / 360.0, color="k",
                        lw=1.2, label="isotropic")
            ax.set_xlim(0.0, xmax)
            ax.set_title(f"{interaction}, D = {size_label(size)}", fontsize=10)
            if i == len(interactions) - 1:
                ax.set_xlabel(xlabel)
            if j == 0:
                ax.set_ylabel("probability density [deg$^{-1}$]")
            ax.legend(fontsize=7, loc="upper right", framealpha=0.8)
    fig.suptitle(title + " (dashed: medians; ticks on the axis: 2$\\sigma$ bounds)",
                 fontsize=12)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)


def plot_tumbling_histograms(frame, summaries, path):
    values = _ejected(frame)["tumbling_angle"].to_numpy(float)
    values = values[np.isfinite(values)]
    xmax = 90.0 if not values.size or values.max() <= 90.0 else 180.0
    return _angle_grid(frame, summaries, "tumbling_angle", "tumbling_median", path,
                       "Tumbling angle (mean angle between L and $\\omega$)",
                       "tumbling angle [deg]", xmax)


def plot_l_flow_histograms(frame, summaries, path):
    return _angle_grid(frame, summaries, "l_flow_angle", "l_flow_median", path,
                       "Angle between L and the gas flow", "angle(L, flow) [deg]", 180.0,
                       isotropic=True)


def plot_xi_vs_size(summaries, fits, path):
    """xi against D per configuration, with the fitted law of each interaction."""
    gas_models = _ordered(s.gas_model for s in summaries)
    interactions = _ordered(s.interaction for s in summaries)
    fig, ax = plt.subplots(figsize=(9.0, 4.8))
    offsets = np.linspace(-0.04, 0.04, max(len(gas_models), 1))
    sizes = [float(s.size) for s in summaries]
    for i, interaction in enumerate(interactions):
        colour = GAS_COLOURS[i % len(GAS_COLOURS)]
        for k, gas in enumerate(gas_models):
            rows = [s for s in summaries if s.interaction == interaction and s.gas_model == gas
                    and np.isfinite(s.xi) and s.xi > 0]
            if not rows:
                continue
            d = np.array([s.size for s in rows]) * 10 ** offsets[k]
            xi = np.array([s.xi for s in rows])
            err = np.array([s.xi_err if np.isfinite(s.xi_err) else 0.0 for s in rows])
            ax.errorbar(d * 1e3, xi, yerr=np.minimum(err, 0.999 * xi), fmt=MARKERS[k % 6],
                        color=colour, ms=6, capsize=3, label=f"{interaction}, {gas}")
        fit = fits.get(interaction)
        if fit is not None and np.isfinite(fit.xi0) and sizes:
            grid = np.geomspace(min(sizes) / 1.5, max(sizes) * 1.5, 50)
            ax.plot(grid * 1e3, fit.xi(grid), color=colour, lw=1.2,
                    label=(f"fit {interaction}: $\\xi_0$={fit.xi0:.3g}, "
                           f"$\\beta$={fit.beta:.3f}"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("D [mm]")
    ax.set_ylabel("$\\xi = (\\pi/5)\\, D\\, \\tilde f / \\tilde v_{ej}$")
    ax.set_title("Effective asymmetry parameter against size")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)


def render_all(frame, summaries, fits, out_dir) -> list[Path]:
    """Every figure of a campaign into out_dir; the list of PNG paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = list(plot_log_f_histograms(frame, summaries, out_dir))
    paths.append(plot_tumbling_histograms(frame, summaries, out_dir / "tumbling_angle.png"))
    paths.append(plot_l_flow_histograms(frame, summaries, out_dir / "l_flow_angle.png"))
    paths.append(plot_xi_vs_size(summaries, fits, out_dir / "xi_vs_size.png"))
    return paths
