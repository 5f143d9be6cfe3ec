"""Performance figures of the physics core (what `meteorot bench` prints).

Costs are core-seconds (process CPU time) on this machine, medians over
random attitudes. Every figure also comes as a ratio against a baseline
measured in the same process, so that runs on machines of different speed,
or under different load, can be compared: the cost of one million
evaluations of a frozen copy of the first release's compiled right-hand side
(`yardstick_rhs`, equi-angular cube-map lookup with two atans). It is kept
unchanged on purpose: were the baseline the current kernel, every speed-up
of that kernel would cancel out of the ratios.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np
from numba import njit

from meteorot_ros.physics import dynamics
from meteorot_ros.physics.body import Body, body_from_mesh, load_body
from meteorot_ros.physics.comet import ENCKE
from meteorot_ros.physics.drag import DirectionTable, facet_sum, fibonacci_directions, table_errors
from meteorot_ros.physics.ejection import IntegratorSettings, Release, eject, flight_parameters, random_attitude
from meteorot_ros.physics.gas import gas_model
from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh
from meteorot_ros.shape_library.sets import shape_sets

SIZES = (0.001, 0.01, 0.1)
LIBRARY_CASES = ((0.01, 1.0), (0.001, 0.33))     # (D, r_au) timed on library shapes
DISTANCES_AU = (0.33, 1.0)
BASELINE_EVALUATIONS = 1_000_000


def _cpu() -> float:
    return time.process_time()


# -- the yardstick: the right-hand side as released in the first version ----
# Frozen; do not optimise (see the module docstring).

@njit(cache=True)
def _yardstick_lookup(table, d0, d1, d2, out):
    n = table.shape[1] - 3
    a0, a1, a2 = abs(d0), abs(d1), abs(d2)
    if a0 >= a1 and a0 >= a2:
        face, major, ca, cb = (0 if d0 > 0.0 else 1), a0, d1, d2
    elif a1 >= a2:
        face, major, ca, cb = (2 if d1 > 0.0 else 3), a1, d2, d0
    else:
        face, major, ca, cb = (4 if d2 > 0.0 else 5), a2, d0, d1
    scale = n / (math.pi / 2.0)
    ga = (math.atan(ca / major) + math.pi / 4.0) * scale
    gb = (math.atan(cb / major) + math.pi / 4.0) * scale
    ia = min(max(int(ga), 0), n - 1)
    ib = min(max(int(gb), 0), n - 1)
    ta, tb = ga - ia, gb - ib
    wa = (0.5 * (-ta ** 3 + 2.0 * ta ** 2 - ta), 0.5 * (3.0 * ta ** 3 - 5.0 * ta ** 2 + 2.0),
          0.5 * (-3.0 * ta ** 3 + 4.0 * ta ** 2 + ta), 0.5 * (ta ** 3 - ta ** 2))
    wb = (0.5 * (-tb ** 3 + 2.0 * tb ** 2 - tb), 0.5 * (3.0 * tb ** 3 - 5.0 * tb ** 2 + 2.0),
          0.5 * (-3.0 * tb ** 3 + 4.0 * tb ** 2 + tb), 0.5 * (tb ** 3 - tb ** 2))
    for c in range(6):
        out[c] = 0.0
    for p in range(4):
        for q in range(4):
            w = wa[p] * wb[q]
            for c in range(6):
                out[c] += w * table[face, ia + p, ib + q, c]


@njit(cache=True)
def yardstick_rhs(y, table, size, mass, inertia, mu, nucleus_radius, production_flux,
                  u_max, speed, log_density, wrench, dy):
    """The first release's equations of motion (13-element state), frozen."""
    rx, ry, rz = y[0], y[1], y[2]
    z2 = rx * rx + ry * ry + rz * rz
    z = math.sqrt(z2)
    ex, ey, ez = rx / z, ry / z, rz / z
    x = z / nucleus_radius
    u_grid = math.sqrt(math.log(x)) if x > 1.0 else 0.0
    n = speed.shape[0] - 1
    g = u_grid / u_max * n
    i = min(int(g), n - 1)
    f = g - i
    vg = speed[i] + f * (speed[i + 1] - speed[i])
    rho = production_flux * math.exp(log_density[i] + f * (log_density[i + 1] - log_density[i]))
    u = vg - (y[3] * ex + y[4] * ey + y[5] * ez)
    pressure = rho * u * u if u > 0.0 else 0.0
    qw, qx, qy, qz = y[6], y[7], y[8], y[9]
    tx, ty, tz = 2.0 * (qy * ez - qz * ey), 2.0 * (qz * ex - qx * ez), 2.0 * (qx * ey - qy * ex)
    _yardstick_lookup(table, ex - qw * tx + (qy * tz - qz * ty),
                      ey - qw * ty + (qz * tx - qx * tz), ez - qw * tz + (qx * ty - qy * tx),
                      wrench)
    for k in range(3):
        wrench[k] *= pressure * size * size
        wrench[k + 3] *= pressure * size ** 3
    fx, fy, fz = wrench[0], wrench[1], wrench[2]
    tx, ty, tz = 2.0 * (qy * fz - qz * fy), 2.0 * (qz * fx - qx * fz), 2.0 * (qx * fy - qy * fx)
    gravity = mu / (z2 * z)
    dy[0], dy[1], dy[2] = y[3], y[4], y[5]
    dy[3] = (fx + qw * tx + (qy * tz - qz * ty)) / mass - gravity * rx
    dy[4] = (fy + qw * ty + (qz * tx - qx * tz)) / mass - gravity * ry
    dy[5] = (fz + qw * tz + (qx * ty - qy * tx)) / mass - gravity * rz
    w1, w2, w3 = y[10], y[11], y[12]
    dy[6] = 0.5 * (-qx * w1 - qy * w2 - qz * w3)
    dy[7] = 0.5 * (qw * w1 + qy * w3 - qz * w2)
    dy[8] = 0.5 * (qw * w2 + qz * w1 - qx * w3)
    dy[9] = 0.5 * (qw * w3 + qx * w2 - qy * w1)
    i1, i2, i3 = inertia[0], inertia[1], inertia[2]
    dy[10] = (wrench[3] - (i3 - i2) * w2 * w3) / i1
    dy[11] = (wrench[4] - (i1 - i3) * w3 * w1) / i2
    dy[12] = (wrench[5] - (i2 - i1) * w1 * w2) / i3


@njit(cache=True)
def yardstick_loop(y, count, table, size, mass, inertia, mu, nucleus_radius, production_flux,
                   u_max, speed, log_density):
    """`count` evaluations of `yardstick_rhs` (the benchmark's baseline)."""
    wrench = np.empty(6)
    dy = np.empty(13)
    total = 0.0
    for i in range(count):
        y[12] = 0.3 + 1e-9 * i
        yardstick_rhs(y, table, size, mass, inertia, mu, nucleus_radius, production_flux,
                      u_max, speed, log_density, wrench, dy)
        total += dy[3]
    return total


def _rhs_loop_cost(loop, args) -> float:
    """Core-seconds of BASELINE_EVALUATIONS calls of a compiled rhs loop(y, count, *args)."""
    y = np.zeros(dynamics.STATE_SIZE)
    y[0], y[6], y[10] = 1.5 * ENCKE.radius, 1.0, 0.3
    loop(y, 10, *args)                                                # compile first
    start = _cpu()
    loop(y, BASELINE_EVALUATIONS, *args)
    return _cpu() - start


def _baseline_parameters(body: Body, table: DirectionTable) -> dynamics.FlightRecord:
    return flight_parameters(body, ENCKE, gas_model("M2002-050"), "diffuse", Release(1.0), table)


def baseline_cost(body: Body, table: DirectionTable) -> float:
    """Core-seconds of BASELINE_EVALUATIONS yardstick right-hand-side evaluations."""
    params = _baseline_parameters(body, table)
    return _rhs_loop_cost(yardstick_loop, (
        params.table, params.size, params.mass, params.inertia, params.mu,
        params.nucleus_radius, params.production_flux, params.u_max,
        params.speed, params.log_density))


def kernel_rhs_cost(body: Body, table: DirectionTable) -> float:
    """Core-seconds of BASELINE_EVALUATIONS evaluations of the current right-hand side."""
    return _rhs_loop_cost(dynamics.rhs_benchmark_loop, (_baseline_parameters(body, table),))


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


def run_benchmark(count: int = 5, sizes=SIZES, distances=DISTANCES_AU, progress=None,
                  library_shapes: int = 1) -> dict:
    mesh = perturbed_icosphere_mesh()
    body0 = body_from_mesh(mesh, 0.01, name="perturbed_icosphere")
    table = DirectionTable.for_body(body0, shadowing=True)
    errors = table_errors(body0, table, fibonacci_directions(500))
    # compile everything before timing
    eject(body0, ENCKE, gas_model("M2002-050"), "diffuse", Release(1.0),
          random_attitude(np.random.default_rng(0)), table=table,
          settings=IntegratorSettings(max_steps=1000))
    baseline = baseline_cost(body0, table)
    result = {
        "facets": body0.facet_count,
        "table_resolution": table.resolution,
        "table_error_diffuse": errors["diffuse"],
        "table_error_specular": errors["specular"],
        "baseline_rhs_1e6_s": baseline,
        "kernel_rhs_1e6_s": kernel_rhs_cost(body0, table),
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
    if library_shapes > 0:
        result["library"] = library_benchmark(count, library_shapes, baseline, progress)
    return result


def library_benchmark(count: int, per_set: int, baseline: float, progress=None) -> dict:
    """The first `per_set` shapes of each library set: table error and ejection cost."""
    gas = gas_model("M2002-050")
    shapes, cases = [], {case: [] for case in LIBRARY_CASES}
    for set_name, paths in shape_sets().items():
        for path in paths[:per_set]:
            body0 = load_body(path, 0.01, shape_set=set_name)
            table = DirectionTable.for_body(body0, shadowing=True)
            errors = table_errors(body0, table, fibonacci_directions(500))
            record = {"shape_set": set_name, "name": body0.name, "facets": body0.facet_count,
                      "table_error_diffuse": errors["diffuse"],
                      "table_error_specular": errors["specular"]}
            for size, r_au in LIBRARY_CASES:
                # the same file at another size: same content hash, same table
                body = load_body(path, size, shape_set=set_name)
                for seed in range(count):
                    attitude = random_attitude(np.random.default_rng(seed))
                    start = _cpu()
                    eject(body, ENCKE, gas, "diffuse", Release(r_au), attitude, table=table)
                    cases[(size, r_au)].append(_cpu() - start)
                    if progress:
                        progress(size, r_au, f"{body0.name}/{seed}", cases[(size, r_au)][-1])
            shapes.append(record)
    rows = [{"size": size, "r_au": r_au, "count": len(costs),
             "median_core_s": statistics.median(costs),
             "median_over_baseline": statistics.median(costs) / baseline}
            for (size, r_au), costs in cases.items()]
    return {"shapes": shapes, "ejections": rows}


def format_benchmark(result: dict) -> str:
    ev = result["evaluation"]
    lines = [
        f"mesh: perturbed icosphere, {result['facets']} facets; table n = "
        f"{result['table_resolution']}",
        f"baseline: 1e6 yardstick rhs evaluations (first release's kernel) = "
        f"{result['baseline_rhs_1e6_s']:.3f} core-s; current rhs: "
        f"{result['kernel_rhs_1e6_s']:.3f} core-s",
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
        lines.append(f"{row['size']:>8g} {row['r_au']:>7g} {row['median_core_s']:>14.4g} "
                     f"{row['ejections_per_core_s']:>17.2f} {row['median_over_baseline']:>11.2f} "
                     f"{row['median_steps']:>13.0f}")
    library = result.get("library")
    if library:
        lines += ["", "library shapes (diffuse table error: torque RMS / max):"]
        for shape in library["shapes"]:
            e = shape["table_error_diffuse"]
            lines.append(f"  {shape['name']:>14} {shape['facets']:>6} facets  "
                         f"{100 * e['torque_rms']:.3f} % / {100 * e['torque_max']:.2f} %  "
                         f"(specular RMS {100 * shape['table_error_specular']['torque_rms']:.3f} %)")
        for row in library["ejections"]:
            lines.append(f"  D={row['size']:g} m r={row['r_au']:g} AU: median "
                         f"{row['median_core_s']:.3f} core-s over {row['count']} ejections, "
                         f"{row['median_over_baseline']:.2f} x baseline")
    return "\n".join(lines)
