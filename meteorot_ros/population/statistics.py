"""Population statistics of simulated meteoroids (physics spec section 9).

A *configuration* is one (gas model, interaction, size) triple
(`configuration_key`). For each configuration `summarize` reduces a
population of `FinalState`s -- a list of them, a list of their rows or a
pandas DataFrame of rows -- to a `ConfigurationSummary`:

* counts of every outcome (only `ejected` meteoroids enter the statistics);
* the median spin frequency f and its -2 sigma / +2 sigma bounds, the
  2.275 % and 97.725 % quantiles (`QUANTILES`; numpy's default linear
  interpolation between order statistics);
* the median ejection speed and the effective asymmetry parameter
  xi = (pi / 5) D median(f) / median(v_ej) (`analytic.asymmetry_from_medians`);
* the median f of every shape set and Delta_f = (max / min - 1) x 100 %;
* the median tumbling angle, the LAM fraction (long-axis modes, LAM or
  principal_long, among the ejected meteoroids that rotate), the median
  angle between L and the gas flow, the median ratio of rotational to
  translational energy and the median tensile stress;
* the statistical error of each of them: the standard deviation over
  `n_bootstrap` bootstrap resamples of the ejected meteoroids (rows drawn
  jointly, so a ratio of medians such as xi gets a consistent error), from a
  generator seeded with `seed` -- the same input always gives the same
  errors.

The law across sizes, xi0 and beta, is fitted in `asymmetry_law`.

`PopulationStatistics` is the incremental form for a consumer that receives
final states one at a time (the ROS statistics node): `add(state)`, then
`summary(key)` / `summaries()` / `fits()` whenever it wants numbers.
"""

from __future__ import annotations

import math
import warnings
from collections import namedtuple
from dataclasses import dataclass, field

import numpy as np

from meteorot_ros.physics.final_state import FinalState, Outcome, RotationMode

from .asymmetry_law import AsymmetryFit, fit_asymmetry_law
from .errors import CampaignError

QUANTILES = (0.02275, 0.5, 0.97725)       # -2 sigma, median, +2 sigma
DEFAULT_BOOTSTRAP = 1000
SHAPE_SETS = ("clay", "fragments", "gravel")
LONG_AXIS_MODES = (RotationMode.LAM.value, RotationMode.PRINCIPAL_LONG.value)
NO_ROTATION = RotationMode.NONE.value
OUTCOMES = tuple(o.value for o in Outcome)

# the per-meteoroid columns the statistics read
COLUMNS = ("gas_model", "interaction", "size", "outcome", "shape_set", "spin_frequency",
           "ejection_velocity", "tumbling_angle", "rotation_mode", "l_flow_angle",
           "energy_ratio", "tensile_stress")

ConfigurationKey = namedtuple("ConfigurationKey", ("gas_model", "interaction", "size"))


def _get(record, name):
    if isinstance(record, FinalState):
        return getattr(record, name)
    return record[name]


def configuration_key(state) -> ConfigurationKey:
    """(gas_model, interaction, size) of a FinalState or of a row mapping."""
    return ConfigurationKey(str(_get(state, "gas_model")), str(_get(state, "interaction")),
                            float(_get(state, "size")))


# ---------------------------------------------------------------------------
# elementary statistics (each checked by hand in the tests)
# ---------------------------------------------------------------------------
def quantiles(values) -> tuple[float, float, float]:
    """(2.275 %, 50 %, 97.725 %) quantiles of the finite values; NaNs if none."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    return tuple(float(q) for q in np.quantile(x, QUANTILES))


def median(values) -> float:
    """Median of the finite values (NaN if none)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else math.nan


def delta_f(set_medians) -> float:
    """Delta_f = (max / min of the per-set medians - 1) in percent.

    NaN unless there are at least two sets and every median is finite and
    positive.
    """
    m = np.asarray(list(set_medians), dtype=float)
    if m.size < 2 or not np.all(np.isfinite(m)) or np.any(m <= 0.0):
        return math.nan
    return float((m.max() / m.min() - 1.0) * 100.0)


def long_axis_fraction(modes) -> float:
    """Fraction of long-axis rotation (LAM, principal_long) among rotating states."""
    modes = [str(m) for m in modes if str(m) != NO_ROTATION]
    if not modes:
        return math.nan
    return sum(m in LONG_AXIS_MODES for m in modes) / len(modes)


def asymmetry_parameter(size, median_f, median_v):
    """xi = (pi/5) D median(f) / median(v_ej); the analytic model's definition."""
    from meteorot_ros.physics.analytic import asymmetry_from_medians
    return asymmetry_from_medians(size, median_f, median_v)


def bootstrap_error(values, statistic=np.median, n_resamples: int = DEFAULT_BOOTSTRAP,
                    seed: int = 0) -> float:
    """Standard deviation of `statistic` over bootstrap resamples of `values`.

    `statistic(array, axis=1)` must reduce along axis 1 (np.median, np.mean,
    a quantile via functools.partial(np.quantile, q=...)). NaN for no values.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan
    rng = np.random.default_rng(seed)
    stats = []
    for b in _chunks(n_resamples, x.size):
        idx = rng.integers(0, x.size, size=(b, x.size))
        stats.append(np.asarray(statistic(x[idx], axis=1), dtype=float))
    return float(np.std(np.concatenate(stats), ddof=1)) if n_resamples > 1 else math.nan


def _chunks(n_resamples: int, n: int, budget: int = 2_000_000):
    """Split n_resamples into chunks of at most `budget` drawn elements."""
    per = max(1, budget // max(n, 1))
    left = int(n_resamples)
    while left > 0:
        b = min(per, left)
        yield b
        left -= b


# ---------------------------------------------------------------------------
# one configuration
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ConfigurationSummary:
    """Section-9 statistics of one configuration; every *_err is a bootstrap 1 sigma."""

    gas_model: str
    interaction: str
    size: float                      # D [m]
    n_released: int
    n_ejected: int
    n_fell_back: int
    n_no_liftoff: int
    n_step_limit: int
    n_time_limit: int
    n_failed: int
    f_low: float                     # 2.275 % quantile of f [Hz]
    f_low_err: float
    f_median: float                  # [Hz]
    f_median_err: float
    f_high: float                    # 97.725 % quantile of f [Hz]
    f_high_err: float
    v_median: float                  # median v_ej [m s^-1]
    v_median_err: float
    xi: float                        # (pi/5) D median f / median v_ej
    xi_err: float
    delta_f: float                   # (max/min of the set medians - 1) [%]
    delta_f_err: float
    tumbling_median: float           # [deg]
    tumbling_median_err: float
    lam_fraction: float
    lam_fraction_err: float
    l_flow_median: float             # [deg]
    l_flow_median_err: float
    energy_ratio_median: float
    energy_ratio_median_err: float
    stress_median: float             # [Pa]
    stress_median_err: float
    set_medians: tuple = field(default=())   # ((set, median f, error, count), ...)
    n_bootstrap: int = DEFAULT_BOOTSTRAP

    @property
    def key(self) -> ConfigurationKey:
        return ConfigurationKey(self.gas_model, self.interaction, self.size)

    def set_median(self, shape_set: str) -> float:
        for name, value, _err, _n in self.set_medians:
            if name == shape_set:
                return value
        return math.nan

    def as_dict(self) -> dict:
        """Flat key/value record: every field, the set medians as f_median_<set>."""
        out = {}
        for name in self.__dataclass_fields__:
            if name == "set_medians":
                continue
            out[name] = getattr(self, name)
        for name, value, err, count in self.set_medians:
            out[f"f_median_{name}"] = value
            out[f"f_median_{name}_err"] = err
            out[f"n_ejected_{name}"] = count
        return out


class _Columns:
    """Per-configuration column store (lists), appended to one state at a time."""

    def __init__(self):
        self.data = {name: [] for name in COLUMNS}

    def append(self, record):
        for name in COLUMNS:
            self.data[name].append(_get(record, name))

    def __len__(self):
        return len(self.data["outcome"])


def _records(states):
    """Iterate over row-like records of FinalStates, mappings or a DataFrame."""
    if hasattr(states, "to_dict") and hasattr(states, "columns"):  # pandas DataFrame
        missing = [c for c in COLUMNS if c not in states.columns]
        if missing:
            raise CampaignError(f"results table lacks the columns {', '.join(missing)}")
        return states[list(COLUMNS)].to_dict("records")
    return states


def _median(x):
    """Median along the last axis ignoring NaNs (np.median's fast path when none)."""
    return np.nanmedian(x, axis=-1) if np.isnan(x).any() else np.median(x, axis=-1)


def _quantiles(x, q):
    return np.nanquantile(x, q, axis=-1) if np.isnan(x).any() else np.quantile(x, q, axis=-1)


def _sorted_group_median(values, mask):
    """Median of values[mask] along the last axis, for values sorted along it.

    The members' ranks come from a running count of the mask; NaN where a row
    has no member. Equals np.median of the selected values, row by row.
    """
    one = np.ndim(values) == 1
    values, mask = np.atleast_2d(values), np.atleast_2d(mask)
    count = np.cumsum(mask, axis=-1)
    k = count[:, -1]
    rows = np.arange(values.shape[0])
    lo = np.argmax(count > ((k - 1) // 2)[:, None], axis=-1)
    hi = np.argmax(count > (k // 2)[:, None], axis=-1)
    med = np.where(k > 0, 0.5 * (values[rows, lo] + values[rows, hi]), np.nan)
    return med[0] if one else med


_POINT_NAMES = ("f_low", "f_median", "f_high", "v_median", "xi", "tumbling_median",
                "l_flow_median", "energy_ratio_median", "stress_median", "lam_fraction",
                "delta_f")


def _point_statistics(size, set_names, fv, vv, tv, lv, ev, sv, setv, rot, lam) -> dict:
    """All statistics of one (re)sample; arrays of shape (b, n) -> (b,).

    The rows of fv must be sorted (see `_summarize_columns`): the per-set
    medians are then taken in one pass (`_sorted_group_median`).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        q = _quantiles(fv, QUANTILES)
        vmed = _median(vv)
        out = {
            "f_low": q[0], "f_median": q[1], "f_high": q[2], "v_median": vmed,
            "xi": asymmetry_parameter(size, q[1], vmed),
            "tumbling_median": _median(tv),
            "l_flow_median": _median(lv),
            "energy_ratio_median": _median(ev),
            "stress_median": _median(sv),
        }
        nrot = np.sum(rot, axis=-1)
        out["lam_fraction"] = np.where(nrot > 0, np.sum(lam, axis=-1)
                                       / np.where(nrot > 0, nrot, 1), np.nan)
        finite = np.isfinite(fv)
        per_set = [_sorted_group_median(fv, (setv == s) & finite) for s in set_names]
        if per_set:
            m = np.stack(per_set)
            ok = np.all(np.isfinite(m) & (m > 0), axis=0) & (len(per_set) >= 2)
            with np.errstate(all="ignore"):
                out["delta_f"] = np.where(ok, (np.max(m, axis=0) / np.min(m, axis=0)
                                               - 1.0) * 100.0, np.nan)
        else:
            out["delta_f"] = np.full(np.shape(q[1]), np.nan)
        for s, m in zip(set_names, per_set):
            out[f"set:{s}"] = m
    return out


def _estimates_and_errors(point, arrays, names, n_bootstrap: int, seed: int):
    """(estimate, bootstrap error) of every statistic of `point` over `arrays`.

    The arrays are sorted in f (the first): every row of a sorted index
    resample is then sorted in f as `point` needs.
    """
    n = int(arrays[0].size)
    est = {k: float(np.asarray(val)) for k, val in point(*arrays).items()}
    boot = {k: [] for k in names}
    rng = np.random.default_rng(seed)
    if n_bootstrap > 1:
        for b in _chunks(n_bootstrap, n):
            idx = np.sort(rng.integers(0, n, size=(b, n)), axis=1)
            for k, val in point(*(a[idx] for a in arrays)).items():
                boot[k].append(np.asarray(val, dtype=float))
    err = {}
    for k in names:
        if n_bootstrap > 1 and n > 1:   # one meteoroid: no spread to resample
            s = np.concatenate(boot[k])
            s = s[np.isfinite(s)]
            err[k] = float(np.std(s, ddof=1)) if s.size > 1 else math.nan
        else:
            err[k] = math.nan
    return est, err


def _summarize_columns(key: ConfigurationKey, data: dict, n_bootstrap: int,
                       seed: int) -> ConfigurationSummary:
    outcome = np.asarray(data["outcome"], dtype=object).astype(str)
    counts = {o: int(np.sum(outcome == o)) for o in OUTCOMES}
    ejected = outcome == Outcome.EJECTED.value

    def col(name):
        return np.asarray(data[name], dtype=float)[ejected]

    f = col("spin_frequency")
    sets = np.asarray(data["shape_set"], dtype=object).astype(str)[ejected]
    modes = np.asarray(data["rotation_mode"], dtype=object).astype(str)[ejected]
    rotating = (modes != NO_ROTATION).astype(float)
    long_axis = np.isin(modes, LONG_AXIS_MODES).astype(float)
    set_names = sorted(set(sets.tolist()))      # the shape sets with ejected meteoroids
    names = list(_POINT_NAMES) + [f"set:{s}" for s in set_names]
    if f.size == 0:
        est = {k: math.nan for k in names}
        err = {k: math.nan for k in names}
    else:
        order = np.argsort(f, kind="stable")
        arrays = tuple(a[order] for a in (
            f, col("ejection_velocity"), col("tumbling_angle"), col("l_flow_angle"),
            col("energy_ratio"), col("tensile_stress"), sets, rotating, long_axis))

        def point(*arrays):
            return _point_statistics(key.size, set_names, *arrays)
        est, err = _estimates_and_errors(point, arrays, names, n_bootstrap, seed)
    set_medians = tuple((s, est[f"set:{s}"], err[f"set:{s}"], int(np.sum(sets == s)))
                        for s in set_names)
    return ConfigurationSummary(
        gas_model=key.gas_model, interaction=key.interaction, size=key.size,
        n_released=int(outcome.size), n_ejected=counts["ejected"],
        n_fell_back=counts["fell_back"], n_no_liftoff=counts["no_liftoff"],
        n_step_limit=counts["step_limit"], n_time_limit=counts["time_limit"],
        n_failed=counts["failed"],
        **{k: est[k] for k in _POINT_NAMES},
        **{f"{k}_err": err[k] for k in _POINT_NAMES},
        set_medians=set_medians, n_bootstrap=int(n_bootstrap))


def summarize(states, *, n_bootstrap: int = DEFAULT_BOOTSTRAP,
              seed: int = 0) -> ConfigurationSummary:
    """Statistics of one configuration's population (ValueError if mixed or empty)."""
    stats = PopulationStatistics.from_states(states, n_bootstrap=n_bootstrap, seed=seed)
    keys = stats.keys()
    if len(keys) != 1:
        raise ValueError(f"summarize needs exactly one configuration, got {len(keys)}: "
                         f"{', '.join(map(str, keys[:4]))}")
    return stats.summary(keys[0])


def summarize_all(states, *, n_bootstrap: int = DEFAULT_BOOTSTRAP,
                  seed: int = 0) -> list[ConfigurationSummary]:
    """One summary per configuration, sorted by (gas model, interaction, size)."""
    return PopulationStatistics.from_states(states, n_bootstrap=n_bootstrap,
                                            seed=seed).summaries()


class PopulationStatistics:
    """Incremental aggregator: add final states one at a time, summarize any time.

    >>> stats = PopulationStatistics(n_bootstrap=200, seed=1)
    >>> stats.add(state)                          # FinalState or row mapping
    >>> stats.summary(configuration_key(state))   # -> ConfigurationSummary
    >>> stats.summaries(), stats.fits()
    """

    def __init__(self, *, n_bootstrap: int = DEFAULT_BOOTSTRAP, seed: int = 0):
        if int(n_bootstrap) < 0:
            raise CampaignError(f"n_bootstrap must be >= 0, got {n_bootstrap!r}")
        self.n_bootstrap = int(n_bootstrap)
        self.seed = int(seed)
        self._columns: dict[ConfigurationKey, _Columns] = {}
        self._cache: dict[ConfigurationKey, tuple[int, ConfigurationSummary]] = {}

    @classmethod
    def from_states(cls, states, **kwargs) -> "PopulationStatistics":
        stats = cls(**kwargs)
        stats.extend(states)
        return stats

    def add(self, state) -> ConfigurationKey:
        key = configuration_key(state)
        self._columns.setdefault(key, _Columns()).append(state)
        return key

    def extend(self, states) -> None:
        if hasattr(states, "groupby") and hasattr(states, "columns"):   # a DataFrame
            missing = [c for c in COLUMNS if c not in states.columns]
            if missing:
                raise CampaignError(f"results table lacks the columns {', '.join(missing)}")
            keys = list(zip(states["gas_model"].astype(str), states["interaction"].astype(str),
                            states["size"].astype(float)))
            order = {}
            for row, key in enumerate(keys):
                order.setdefault(ConfigurationKey(*key), []).append(row)
            for key, rows in order.items():
                store = self._columns.setdefault(key, _Columns())
                part = states.iloc[rows]
                for name in COLUMNS:
                    store.data[name].extend(part[name].tolist())
            return
        for record in _records(states):
            self.add(record)

    def __len__(self) -> int:
        return sum(len(c) for c in self._columns.values())

    def keys(self) -> list[ConfigurationKey]:
        return sorted(self._columns)

    def count(self, key) -> int:
        return len(self._columns.get(ConfigurationKey(*key), ()))

    def summary(self, key) -> ConfigurationSummary:
        key = ConfigurationKey(str(key[0]), str(key[1]), float(key[2]))
        if key not in self._columns:
            raise KeyError(f"no final states for configuration {tuple(key)}")
        n = len(self._columns[key])
        cached = self._cache.get(key)
        if cached is None or cached[0] != n:
            cached = (n, _summarize_columns(key, self._columns[key].data,
                                            self.n_bootstrap, self.seed))
            self._cache[key] = cached
        return cached[1]

    def summaries(self) -> list[ConfigurationSummary]:
        return [self.summary(k) for k in self.keys()]

    def fits(self) -> dict[str, AsymmetryFit]:
        return fit_asymmetry_law(self.summaries())
