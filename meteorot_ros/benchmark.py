"""Performance figures of the physics core (what `meteorot bench` prints).

Costs are core-seconds (process CPU time) on this machine, medians over
random attitudes. Every figure also comes as a ratio against a baseline
measured in the same process -- the cost of one million compiled
right-hand-side evaluations of the equations of motion -- so that runs on
machines of different speed, or under different load, can be compared.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from .core import dynamics
from .core.body import Body, body_from_mesh
from .core.comet import ENCKE
from .core.drag import DirectionTable, facet_sum, fibonacci_directions, table_error
from .core.ejection import IntegratorSettings, Release, eject, flight_parameters, random_attitude
from .core.gas import gas_model
from .core.reference_bodies import perturbed_icosphere_mesh

SIZES = (0.001, 0.01, 0.1)
DISTANCES_AU = (0.33, 1.0)
BASELINE_EVALUATIONS = 1_000_000


def _cpu() -> float:
    return time.process_time()


def baseline_cost(body: Body, table: DirectionTable) -> float:
    """Core-seconds of BASELINE_EVALUATIONS compiled rhs evaluations."""
    params = flight_parameters(body, ENCKE, gas_model("M2002-050"), "diffuse", Release(1.0), table)
    y = np.zeros(dynamics.STATE_SIZE)
    y[0], y[6], y[10] = 1.5 * ENCKE.radius, 1.0, 0.3
    dynamics.rhs_benchmark_loop(y, 10, *params.args())                # compile first
    start = _cpu()
    dynamics.rhs_benchmark_loop(y, BASELINE_EVALUATIONS, *params.args())
    return _cpu() - start


def evaluation_costs(body: Body, table: DirectionTable, repeats: int = 200) -> dict:
    """Seconds per force/torque evaluation: direct facet sum (with shadowing) vs table."""
    directions = fibonacci_directions(repeats)
    start = _cpu()
    for d in directions:
        facet_sum(body, d, "diffuse", shadowing=True)
    direct = (_cpu() - start) / repeats
    start = _cpu()
    loops = 50
    for _ in range(loops):
        for d in directions:
            table.evaluate(d, "diffuse", body.size)
    table_python = (_cpu() - start) / (loops * repeats)
    dynamics.table_benchmark_loop(table.values, 6, directions, 1)      # compile first
    start = _cpu()
    dynamics.table_benchmark_loop(table.values, 6, directions, 100)
    table_compiled = (_cpu() - start) / (100 * repeats)
    return {"direct_sum_s": direct, "table_python_s": table_python,
            "table_compiled_s": table_compiled}


def run_benchmark(count: int = 5, sizes=SIZES, distances=DISTANCES_AU, progress=None) -> dict:
    mesh = perturbed_icosphere_mesh()
    body0 = body_from_mesh(mesh, 0.01, name="perturbed_icosphere")
    table = DirectionTable.for_body(body0, shadowing=True)
    errors = table_error(body0, table, "diffuse", fibonacci_directions(500))
    # compile everything before timing
    eject(body0, ENCKE, gas_model("M2002-050"), "diffuse", Release(1.0),
          random_attitude(np.random.default_rng(0)), table=table,
          settings=IntegratorSettings(max_steps=1000))
    baseline = baseline_cost(body0, table)
    result = {
        "facets": body0.facet_count,
        "table_resolution": table.resolution,
        "table_error_diffuse": errors,
        "table_error_specular": table_error(body0, table, "specular", fibonacci_directions(500)),
        "baseline_rhs_1e6_s": baseline,
        "evaluation": evaluation_costs(body0, table),
        "ejections": [],
    }
    result["evaluation"]["direct_over_table"] = (result["evaluation"]["direct_sum_s"]
                                                 / result["evaluation"]["table_compiled_s"])
    gas = gas_model("M2002-050")
    for size in sizes:
        body = body_from_mesh(mesh, size, name="perturbed_icosphere")
        for r_au in distances:
            costs, steps, outcomes = [], [], []
            for seed in range(count):
                attitude = random_attitude(np.random.default_rng(seed))
                start = _cpu()
                state = eject(body, ENCKE, gas, "diffuse", Release(r_au), attitude,
                              table=table)
                costs.append(_cpu() - start)
                steps.append(state.steps)
                outcomes.append(state.outcome)
                if progress:
                    progress(size, r_au, seed, costs[-1])
            median = statistics.median(costs)
            result["ejections"].append({
                "size": size, "r_au": r_au, "count": count,
                "median_core_s": median, "ejections_per_core_s": 1.0 / median,
                "median_over_baseline": median / baseline,
                "median_steps": statistics.median(steps),
                "outcomes": {o: outcomes.count(o) for o in sorted(set(outcomes))},
            })
    return result


def format_benchmark(result: dict) -> str:
    ev = result["evaluation"]
    lines = [
        f"mesh: perturbed icosphere, {result['facets']} facets; table n = "
        f"{result['table_resolution']}",
        f"baseline: 1e6 compiled rhs evaluations = {result['baseline_rhs_1e6_s']:.3f} core-s",
        f"table error (diffuse): torque RMS {100 * result['table_error_diffuse']['torque_rms']:.3f} %"
        f", max {100 * result['table_error_diffuse']['torque_max']:.3f} %; force RMS "
        f"{100 * result['table_error_diffuse']['force_rms']:.3f} %",
        f"table error (specular): torque RMS "
        f"{100 * result['table_error_specular']['torque_rms']:.3f} %",
        f"force/torque evaluation: direct sum {1e6 * ev['direct_sum_s']:.1f} us, table "
        f"(compiled) {1e9 * ev['table_compiled_s']:.0f} ns, table (python) "
        f"{1e6 * ev['table_python_s']:.1f} us; direct/table = {ev['direct_over_table']:.0f}x",
        "",
        f"{'D [m]':>8} {'r [AU]':>7} {'median core-s':>14} {'ejections/core-s':>17} "
        f"{'x baseline':>11} {'median steps':>13}",
    ]
    for row in result["ejections"]:
        lines.append(f"{row['size']:>8g} {row['r_au']:>7g} {row['median_core_s']:>14.3f} "
                     f"{row['ejections_per_core_s']:>17.2f} {row['median_over_baseline']:>11.2f} "
                     f"{row['median_steps']:>13.0f}")
    return "\n".join(lines)
