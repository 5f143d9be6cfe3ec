"""A population's statistics as plain data: labelled dicts and the summary file.

`summarize` gives {configuration label: flat statistics} of a list of final
states -- what the statistics node publishes live, `meteorot stats BAG`
prints and `write_summary_file` stores as JSON (the run's summary.json).
The statistics themselves are `statistics.summarize_all`.
"""

from __future__ import annotations

import json
from pathlib import Path

from . import statistics


def configuration_label(summary) -> str:
    """'M2002-050/diffuse/0.01': gas model / interaction / size [m]."""
    return f"{summary.gas_model}/{summary.interaction}/{summary.size!r}"


def summarize(final_states, *, n_bootstrap: int = 1000, seed: int = 0) -> dict:
    """{configuration label: flat statistics} of a list of FinalStates.

    The one entry point both the live node and `meteorot stats BAG` use.
    States are ordered by meteoroid id first, so that the result never
    depends on the order in which messages arrived.
    """
    states = sorted(final_states, key=lambda s: (s.meteoroid_id, s.seed))
    if not states:
        return {}
    return {configuration_label(summary): summary.as_dict()
            for summary in statistics.summarize_all(states, n_bootstrap=n_bootstrap,
                                                    seed=seed)}


def write_summary_file(path, summaries, **extra):
    """{"summaries": summaries, **extra} as JSON at `path`, replaced atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"summaries": summaries, **extra}
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True, default=_json_default,
                              allow_nan=True))
    tmp.replace(path)


def _json_default(value):
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)
