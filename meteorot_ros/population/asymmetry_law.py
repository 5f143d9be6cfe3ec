"""The asymmetry law across sizes: xi0 and beta (physics spec section 9).

`fit_asymmetry_law` fits median f = (5/pi) xi0 (median v_ej / D) (D/1 mm)^beta
across sizes, per interaction, i.e. log10 xi = log10 xi0 + beta log10(D/1 mm)
by ordinary least squares over the configurations' summaries, and
`fit_deviations` reports how far each configuration's median lies from such
a fit. The summaries are any objects with the attributes of
`statistics.ConfigurationSummary` (gas_model, interaction, size, xi,
f_median, f_median_err, v_median).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

REFERENCE_SIZE = 1e-3                     # D of the xi0/beta law [m] (1 mm)


@dataclass(frozen=True)
class AsymmetryFit:
    """median f = (5/pi) xi0 (median v_ej / D) (D / 1 mm)^beta, for one interaction."""

    interaction: str
    xi0: float
    beta: float
    xi0_err: float                  # 1 sigma, from the least-squares covariance
    beta_err: float
    n_points: int
    rms_log10_residual: float       # scatter of log10 xi about the fit

    def xi(self, size):
        """xi predicted at size D [m]."""
        return self.xi0 * (np.asarray(size, dtype=float) / REFERENCE_SIZE) ** self.beta

    def predicted_f(self, size, median_v):
        """median f [Hz] predicted from D and median v_ej."""
        size = np.asarray(size, dtype=float)
        return 5.0 / math.pi * self.xi(size) * np.asarray(median_v, dtype=float) / size

    @property
    def fitted(self) -> bool:
        """False where the law could not be fitted (fewer than two sizes, or points)."""
        return math.isfinite(self.xi0) and math.isfinite(self.beta)

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def fit_line(x, y):
    """Least-squares y = c0 + c1 x: (c0, c1, err0, err1, rms residual)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    if n < 2 or np.ptp(x) == 0.0:
        return (math.nan,) * 5
    design = np.column_stack([np.ones(n), x])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    resid = y - design @ coef
    rms = float(np.sqrt(np.mean(resid ** 2)))
    if n > 2:
        s2 = float(resid @ resid) / (n - 2)
        cov = s2 * np.linalg.inv(design.T @ design)
        errs = np.sqrt(np.diag(cov))
    else:
        errs = np.array([math.nan, math.nan])
    return float(coef[0]), float(coef[1]), float(errs[0]), float(errs[1]), rms


def _fittable(summary) -> bool:
    """A configuration enters the fit where its xi is finite and positive."""
    return bool(np.isfinite(summary.xi) and summary.xi > 0.0)


def fit_asymmetry_law(summaries) -> dict[str, AsymmetryFit]:
    """xi0 and beta per interaction, fitted over every configuration with a finite xi."""
    by_interaction: dict[str, list] = {}
    for s in summaries:
        if _fittable(s):
            by_interaction.setdefault(s.interaction, []).append(s)
    fits = {}
    for interaction in sorted(by_interaction):
        rows = by_interaction[interaction]
        x = np.log10([r.size / REFERENCE_SIZE for r in rows])
        y = np.log10([r.xi for r in rows])
        c0, c1, e0, e1, rms = fit_line(x, y)
        xi0 = 10.0 ** c0 if np.isfinite(c0) else math.nan
        fits[interaction] = AsymmetryFit(
            interaction=interaction, xi0=xi0, beta=c1,
            xi0_err=xi0 * math.log(10.0) * e0 if np.isfinite(e0) else math.nan,
            beta_err=e1, n_points=len(rows), rms_log10_residual=rms)
    return fits


def unfitted_reason(summaries, interaction: str) -> str:
    """Why `fit_asymmetry_law` gave no law for `interaction`, in words."""
    rows = [s for s in summaries if s.interaction == interaction and _fittable(s)]
    sizes = sorted({float(s.size) for s in rows})
    if len(rows) < 2:
        return (f"{interaction}: not fitted, {len(rows)} configuration(s) with a finite xi; "
                f"the law needs two or more")
    if len(sizes) == 1:
        return (f"{interaction}: not fitted, all {len(rows)} configurations are at "
                f"D = {sizes[0]:g} m; beta needs two or more sizes (fit this campaign "
                f"together with another, or compare it with a reference fit)")
    return f"{interaction}: not fitted"


def fit_deviations(summaries, fits: dict[str, AsymmetryFit]) -> list[dict]:
    """Each configuration's median f against a fitted law: predicted, % and sigma off."""
    out = []
    for s in summaries:
        fit = fits.get(s.interaction)
        row = {"gas_model": s.gas_model, "interaction": s.interaction, "size": s.size,
               "f_median": s.f_median, "f_median_err": s.f_median_err,
               "f_predicted": math.nan, "deviation_percent": math.nan,
               "deviation_sigma": math.nan}
        if fit is not None and np.isfinite(s.f_median) and np.isfinite(s.v_median):
            pred = float(fit.predicted_f(s.size, s.v_median))
            row["f_predicted"] = pred
            row["deviation_percent"] = (s.f_median / pred - 1.0) * 100.0
            if np.isfinite(s.f_median_err) and s.f_median_err > 1e-9 * abs(s.f_median):
                row["deviation_sigma"] = (s.f_median - pred) / s.f_median_err
        out.append(row)
    return out
